"""--accel grid (native/grid.hpp, glsl/common/accel_grid.glsl): a uniform grid of the objects'
bounding spheres, walked cell by cell. Each cell lists every object whose sphere's box meets it,
each listed sphere is tested as --accel spheres tests it and then its triangle run with the same
functions, so shadow rays find a blocker exactly where the BVH's per-ray walk finds one, and
camera rays (--primary ray) the same nearest triangle: the image must be bit-identical to --accel
bvh in every mode, the light-backface skip included (the grid's runs keep the tree's faces)."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest
from support import icosphere_scene, stability_rows

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import stability as st
from hybrid_vk.native import FrameConfig, NativeError, Renderer
from hybrid_vk.references import mirror as ref
from hybrid_vk.scene import Scene, thesis_scene

F32 = npt.NDArray[np.float32]
WIDTH, HEIGHT = 61, 47  # not multiples of the 8 x 8 workgroup


def _frame(r: Renderer, cfg: FrameConfig) -> tuple[F32, F32, F32]:
    """(shadow, G-buffer position, normal) of one frame; the counting pass is never cut short."""
    r.configure(cfg)
    r.render(1)
    shadow = r.read_shadow()
    position, normal = r.read_gbuffer()
    assert r.count_tests().truncated_pixels == 0
    return shadow, position, normal


def _identical(r: Renderer, cfg: FrameConfig) -> F32:
    """The grid's frame against the BVH's per-ray walk, same configuration: shadow and G-buffer
    bit for bit, the same rays cast (the certainly-lit skip apart); returns the shadow."""
    bvh = _frame(r, dataclasses.replace(cfg, accel="bvh", traversal="ray"))
    bvh_counts = r.count_tests()
    grid = _frame(r, dataclasses.replace(cfg, accel="grid", traversal="ray"))
    grid_counts = r.count_tests()
    assert bvh_counts.shadow_rays == grid_counts.shadow_rays
    if "lit" not in cfg.skips:  # the certainly-lit skip tests each mode's own bounds: its rays may differ
        assert bvh_counts.rays_cast == grid_counts.rays_cast
    for name, a, b in zip(("shadow", "position", "normal"), bvh, grid, strict=True):
        differ = int((a != b).any(axis=-1).sum()) if a.ndim == 3 else int((a != b).sum())
        assert differ == 0, f"{name}: {differ} pixels differ"
    assert np.isfinite(grid[0]).all()
    return grid[0]


def _penumbra(shadow: F32) -> int:
    return int(((shadow > 0) & (shadow < 1)).sum())


@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("step", [1, 2, 3, 4, 5])
def test_bit_identical_on_the_thesis_steps(renderer: Renderer, step: int, primary: str) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    shadow = _identical(renderer, frame_config(scene, WIDTH, HEIGHT, accel="grid", primary=primary))
    assert _penumbra(shadow) > 0 and (shadow == 1).any()
    applied = renderer.scene_stats()
    assert applied.light_backface_skip_applied == (primary == "raster")  # raster + watertight: the skip is exact
    if primary == "raster":
        assert applied.grid_light_backfaces > 0


@pytest.mark.parametrize("intersect", ["watertight", "mt"])
@pytest.mark.parametrize("origin", ["ulp", "fixed"])
@pytest.mark.parametrize("sampler", ["volume", "surface", "cone", "thesis", "stratified", "sobol"])
def test_bit_identical_for_every_sampler_origin_and_intersection(
    renderer: Renderer, sampler: str, origin: str, intersect: str
) -> None:
    scene = thesis_scene(4)
    upload(renderer, scene)
    cfg = frame_config(scene, 48, 36, spp=4, accel="grid", sampler=sampler, origin=origin, intersect=intersect)
    assert _penumbra(_identical(renderer, cfg)) > 0


@pytest.mark.parametrize(
    "skips",
    [
        (),
        ("enclosure",),
        ("horizon",),
        ("lit",),
        ("lightbackfaces",),
        ("enclosure", "horizon", "lit", "lightbackfaces"),
    ],
)
def test_bit_identical_with_every_skip(renderer: Renderer, skips: tuple[str, ...]) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    _identical(renderer, frame_config(scene, WIDTH, HEIGHT, accel="grid", skips=skips))


@pytest.mark.parametrize("sampler", ["cone", "sobol"])
def test_bit_identical_with_adaptive_sampling(renderer: Renderer, sampler: str) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    cfg = frame_config(scene, 40, 30, spp=16, accel="grid", sampler=sampler, adaptive=4)
    _identical(renderer, cfg)
    c = renderer.count_tests()
    assert c.rays_cast < c.shadow_rays  # some pixels did stop after the first round


@pytest.fixture(scope="module", name="icosphere_scene")
def icosphere_scene_fixture() -> Scene:
    return icosphere_scene()


@pytest.mark.parametrize("primary", ["raster", "ray"])
def test_bit_identical_on_a_user_mesh(renderer: Renderer, icosphere_scene: Scene, primary: str) -> None:
    upload(renderer, icosphere_scene)
    cfg = frame_config(icosphere_scene, 64, 48, accel="grid", primary=primary, spp=4)
    assert _penumbra(_identical(renderer, cfg)) > 0


@pytest.mark.parametrize("primary", ["raster", "ray"])
def test_bit_identical_without_a_declared_enclosure(renderer: Renderer, primary: str) -> None:
    """With no enclosure declared the room is an object like the boxes: the grid lists its sphere,
    which holds the whole scene, in every cell."""
    scene = dataclasses.replace(thesis_scene(3), enclosure_triangles=0)
    upload(renderer, scene)
    _identical(renderer, frame_config(scene, WIDTH, HEIGHT, accel="grid", primary=primary))
    stats = renderer.scene_stats()
    assert stats.grid_references >= stats.grid_cells + len(scene.object_ranges) - 1


@pytest.mark.parametrize(("intersect", "origin"), [("watertight", "ulp"), ("mt", "fixed")])
@pytest.mark.parametrize("step", [1, 2, 3])
def test_matches_the_float64_mirror(renderer: Renderer, step: int, intersect: str, origin: str) -> None:
    """The float64 mirror of the shader's rays (references/mirror.py): no pixel differs with the
    robust rules, knife edges at most with the thesis's, as with the BVH."""
    scene = thesis_scene(step, seed=1)
    upload(renderer, scene)
    cfg = frame_config(scene, 64, 48, accel="grid", intersect=intersect, origin=origin, seed=7)
    renderer.configure(cfg)
    renderer.render(1)
    position, normal = renderer.read_gbuffer()
    shadow = renderer.read_shadow()
    surface, origins, targets, behind = ref.frame_segments(cfg, position, normal, max_coordinate=scene.max_coordinate())
    blockers = ref.shadow_first_blockers(scene.triangles(), origins, targets, behind)
    factor = np.zeros(surface.shape)
    factor[surface] = (blockers != ref.UNBLOCKED).mean(axis=1)
    want = np.rint(factor * cfg.spp).astype(np.float32) / np.float32(cfg.spp)
    differ = int((shadow != want).sum())
    print(f"step {step} {intersect}/{origin}: {differ} of 3072 pixels differ")
    assert differ <= 3
    if intersect == "watertight":
        assert differ == 0


@pytest.mark.parametrize("step", [5, 7])
def test_grid_has_about_one_cell_per_object(renderer: Renderer, step: int) -> None:
    """Cells about one per object (native/grid.hpp); every object listed at least once; the rays
    test fewer spheres than --accel spheres' loop over every object."""
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, 64, 48, accel="grid")
    renderer.configure(cfg)
    renderer.render(1)
    stats = renderer.scene_stats()
    objects = len(scene.object_ranges) - 1  # the room stays outside the grid
    assert 0.5 * objects <= stats.grid_cells <= 2.0 * objects
    assert objects <= stats.grid_references <= 27 * objects
    assert stats.grid_bytes > 0 and stats.grid_build_ms > 0
    grid = renderer.count_shadow()
    renderer.configure(
        dataclasses.replace(cfg, accel="spheres", skips=tuple(s for s in cfg.skips if s != "lightbackfaces"))
    )
    renderer.render(1)
    spheres = renderer.count_shadow()
    assert grid.box_tests < 0.2 * spheres.box_tests


def test_rebuilt_for_a_moved_light(renderer: Renderer) -> None:
    """The light-backface skip's faces follow the light: a new light position rebuilds the grid's
    runs, and the image is still the BVH's."""
    scene = thesis_scene(3)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="grid")
    _identical(renderer, cfg)
    first = renderer.scene_stats().grid_light_backfaces
    moved = dataclasses.replace(cfg, light_center=(-2.5, 3.0, 0.5))
    _identical(renderer, moved)
    assert renderer.scene_stats().grid_light_backfaces > 0
    assert first > 0


@pytest.mark.parametrize("case", ["contact", "scale", "certainly-lit"])
def test_stability_cases_unchanged(renderer: Renderer, case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Contact shadows down to 1e-6 gaps, scales 1e-4..1e5 and shifts to 1e6, grazing light: the
    grid's rows are the BVH's per-ray walk's, pixel counts included."""
    bvh = stability_rows(renderer, case, monkeypatch, lambda c: dataclasses.replace(c, traversal="ray"))
    grid = stability_rows(renderer, case, monkeypatch, lambda c: dataclasses.replace(c, accel="grid", traversal="ray"))
    for a, b in zip(bvh, grid, strict=True):
        print(st.format_row(b))
        assert (a.parameters, a.measured, a.passed) == (b.parameters, b.measured, b.passed)


def test_stability_leak_grid_shadow_identical(renderer: Renderer) -> None:
    """The leak grid (every ray through a shared corner, edge or diagonal) lit from inside the box:
    shadow rays graze the same edges through the grid as through the tree."""
    scene, _ = st.leak_scene(64)
    upload(renderer, scene)
    for intersect in ("watertight", "mt"):
        _identical(renderer, frame_config(scene, 64, 64, spp=4, accel="grid", intersect=intersect, origin="ulp"))


def test_refused_where_it_cannot_run(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    upload(renderer, scene)
    with pytest.raises(NativeError, match="bundle traversal walks the BVH"):
        renderer.configure(frame_config(scene, 16, 12, accel="grid", traversal="bundle"))
