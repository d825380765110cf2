"""Bundle traversal (--accel bvh, traversal="bundle", glsl/common/bundle.glsl): one BVH walk per
bundle of coherent shadow rays lists the leaves its shaft meets, and every ray tests the listed
leaves with its own walk's slab and triangle tests. Every cull is conservative and the tests are
the same functions, so the image must be bit-identical to traversal="ray" in every mode: samplers,
origin and intersection rules, skips, adaptive sampling, both primaries, bundle shapes and
capacities (a capacity of 1 makes most bundles overflow and fall back to per-ray walks), the
thesis steps, a user mesh and the stability suite's extreme scenes."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest
from support import icosphere_scene, stability_rows

from hybrid_vk.constants import value
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import stability as st
from hybrid_vk.native import FrameConfig, NativeError, Renderer
from hybrid_vk.references import mirror as ref
from hybrid_vk.scene import Scene, thesis_scene

F32 = npt.NDArray[np.float32]
WIDTH, HEIGHT = 61, 47  # not multiples of the 8 x 8 workgroup, nor of a bundle's rows


def _shadow(r: Renderer, cfg: FrameConfig) -> F32:
    r.configure(cfg)
    r.render(1)
    return r.read_shadow()


def _both(r: Renderer, cfg: FrameConfig, **bundle: object) -> tuple[F32, F32]:
    """(shadow with per-ray walks, shadow with bundle traversal); the counting pass of each casts
    the same rays and is never cut short, and only the second walks bundles (so an equal image is
    not a traversal field the renderer ignored)."""
    images, counts = [], []
    for traversal in ("ray", "bundle"):
        images.append(_shadow(r, dataclasses.replace(cfg, traversal=traversal, **bundle)))
        counts.append(r.count_shadow())
    assert counts[0].truncated_pixels == counts[1].truncated_pixels == 0
    assert counts[0].walks == 0 and (counts[1].walks > 0 or counts[1].rays_cast == 0)
    assert (counts[0].shadow_rays, counts[0].rays_cast) == (counts[1].shadow_rays, counts[1].rays_cast)
    assert np.isfinite(images[1]).all()
    return images[0], images[1]


def _identical(r: Renderer, cfg: FrameConfig, **bundle: object) -> F32:
    ray, bundled = _both(r, cfg, **bundle)
    differ = int((ray != bundled).sum())
    assert differ == 0, f"{differ} of {ray.size} pixels differ ({bundle})"
    return ray


def _penumbra(shadow: F32) -> int:
    return int(((shadow > 0) & (shadow < 1)).sum())


def _bundles_with_surface(r: Renderer, rows: int) -> int:
    """The bundles of 8 lanes x `rows` pixels (an 8-lane subgroup, 8 x 8 workgroups) in which the
    last frame's G-buffer has a surface: one shaft walk each."""
    position, _ = r.read_gbuffer()
    h, w = position.shape[:2]
    return int((position[..., 3] != 0).reshape(h // rows, rows, w // 8, 8).any(axis=(1, 3)).sum())


@pytest.mark.parametrize("rows", [1, 8])
@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("step", [1, 2, 3, 4, 5])
def test_bit_identical_on_the_thesis_steps(renderer: Renderer, step: int, primary: str, rows: int) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    shadow = _identical(renderer, frame_config(scene, WIDTH, HEIGHT, accel="bvh", primary=primary), bundle_rows=rows)
    assert _penumbra(shadow) > 0 and (shadow == 1).any()


@pytest.mark.parametrize("intersect", ["watertight", "mt"])
@pytest.mark.parametrize("origin", ["ulp", "fixed"])
@pytest.mark.parametrize("sampler", ["volume", "surface", "cone", "thesis", "stratified", "sobol"])
def test_bit_identical_for_every_sampler_origin_and_intersection(
    renderer: Renderer, sampler: str, origin: str, intersect: str
) -> None:
    """Moller-Trumbore's slab test has no conservative scaling: the bundle still gives each ray
    exactly the leaves its own walk enters (the boxes nest in float), so its image is the per-ray
    walk's, knife edges included."""
    scene = thesis_scene(4)
    upload(renderer, scene)
    cfg = frame_config(scene, 48, 36, spp=4, accel="bvh", sampler=sampler, origin=origin, intersect=intersect)
    assert _penumbra(_identical(renderer, cfg, bundle_rows=4)) > 0


@pytest.mark.parametrize(
    "skips", [(), ("enclosure",), ("horizon",), ("lit",), ("enclosure", "horizon"), ("enclosure", "horizon", "lit")]
)
def test_bit_identical_with_every_skip(renderer: Renderer, skips: tuple[str, ...]) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    for rows in (1, 8):
        _identical(renderer, frame_config(scene, WIDTH, HEIGHT, accel="bvh", skips=skips), bundle_rows=rows)


@pytest.mark.parametrize("sampler", ["cone", "stratified", "sobol"])
def test_bit_identical_with_adaptive_sampling(renderer: Renderer, sampler: str) -> None:
    """Rays go four at a time, never across the first round, so the stop decision is the same."""
    scene = thesis_scene(3)
    upload(renderer, scene)
    cfg = frame_config(scene, 40, 30, spp=16, accel="bvh", sampler=sampler, adaptive=4, skips=("enclosure",))
    for rows in (1, 8):
        _identical(renderer, cfg, bundle_rows=rows)
        renderer.configure(dataclasses.replace(cfg, traversal="bundle", bundle_rows=rows))
        renderer.render(1)
        c = renderer.count_tests()
        assert c.rays_cast < c.shadow_rays  # some pixels did stop after the first round


@pytest.mark.parametrize("spp", [1, 2, 5, 9])
def test_bit_identical_for_spp_that_do_not_fill_a_chunk(renderer: Renderer, spp: int) -> None:
    scene = thesis_scene(4)
    upload(renderer, scene)
    _identical(renderer, frame_config(scene, WIDTH, HEIGHT, spp=spp, accel="bvh"), bundle_rows=2)


@pytest.mark.parametrize("capacity", [1, 4, 1024])
def test_bit_identical_whatever_the_capacity(renderer: Renderer, capacity: int) -> None:
    """A capacity of 1 makes most bundles overflow (their rays walk the tree each), 1024 none: the
    fallback, the list and any mix of the two give the same image."""
    scene = thesis_scene(5)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh")
    _identical(renderer, cfg, bundle_capacity=capacity, bundle_rows=8)
    c = renderer.count_shadow()
    if capacity == 1:
        assert c.overflowed_walks > c.walks // 2 and c.fallback_pixels > 0
    if capacity == 1024:
        assert c.overflowed_walks == 0 and c.fallback_pixels == 0


@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("step", [3, 5])
def test_bit_identical_with_the_kdop_bound(renderer: Renderer, step: int, primary: str) -> None:
    """The fixed 14-DOP is looser than the frustum planes (more leaves, more overflow), never wrong."""
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", primary=primary)
    _identical(renderer, cfg, bundle_rows=8, bundle_bound="kdop")


@pytest.fixture(scope="module", name="icosphere_scene")
def icosphere_scene_fixture() -> Scene:
    return icosphere_scene()


@pytest.mark.parametrize("primary", ["raster", "ray"])
def test_bit_identical_on_a_user_mesh(renderer: Renderer, icosphere_scene: Scene, primary: str) -> None:
    upload(renderer, icosphere_scene)
    cfg = frame_config(icosphere_scene, 64, 48, accel="bvh", primary=primary, spp=4)
    for rows in (1, 8):
        assert _penumbra(_identical(renderer, cfg, bundle_rows=rows)) > 0


@pytest.mark.parametrize(("intersect", "origin"), [("watertight", "ulp"), ("mt", "fixed")])
@pytest.mark.parametrize("step", [1, 2, 3])
def test_matches_the_float64_mirror_as_the_per_ray_walk_does(
    renderer: Renderer, step: int, intersect: str, origin: str
) -> None:
    """The float64 mirror of the shader's rays (references/mirror.py) against both traversals: the
    same pixels differ (none, measured, with the robust rules; knife edges at most with the thesis's)."""
    scene = thesis_scene(step, seed=1)
    upload(renderer, scene)
    cfg = frame_config(scene, 64, 48, accel="bvh", intersect=intersect, origin=origin, seed=7)
    differ = []
    for traversal in ("ray", "bundle"):
        renderer.configure(dataclasses.replace(cfg, traversal=traversal, bundle_rows=8))
        renderer.render(1)
        position, normal = renderer.read_gbuffer()
        shadow = renderer.read_shadow()
        surface, origins, targets, behind = ref.frame_segments(
            cfg, position, normal, max_coordinate=scene.max_coordinate()
        )
        blockers = ref.shadow_first_blockers(scene.triangles(), origins, targets, behind)
        factor = np.zeros(surface.shape)
        factor[surface] = (blockers != ref.UNBLOCKED).mean(axis=1)
        want = np.rint(factor * cfg.spp).astype(np.float32) / np.float32(cfg.spp)
        differ.append(int((shadow != want).sum()))
    print(f"step {step} {intersect}/{origin}: {differ[0]} (ray) and {differ[1]} (bundle) of 3072 pixels differ")
    assert differ[1] == differ[0] <= 3
    if intersect == "watertight":
        assert differ[1] == 0


def test_counts_describe_the_bundles(renderer: Renderer) -> None:
    """The counting pass's bundle totals agree with each other and with the image: one walk per
    bundle with rays, the histogram over the walks that did not overflow, fallback pixels only in
    overflowed bundles; on an 8-lane device with 8 x 8 workgroups a bundle is 8 pixels x rows."""
    scene = thesis_scene(5)
    upload(renderer, scene)
    rows, spp = 4, 3
    cfg = dataclasses.replace(frame_config(scene, 64, 48, accel="bvh", spp=spp), traversal="bundle", bundle_rows=rows)
    renderer.configure(cfg)
    renderer.render(1)
    c = renderer.count_shadow()
    plain = renderer.count_tests()
    assert (c.triangle_tests, c.shadow_rays, c.rays_cast, c.truncated_pixels) == (
        plain.triangle_tests, plain.shadow_rays, plain.rays_cast, plain.truncated_pixels)  # fmt: skip
    assert c.bundle_pixels * spp == c.rays_cast  # no skip but the enclosure: every surface pixel casts
    assert sum(c.candidate_histogram) == c.walks - c.overflowed_walks > 0
    assert c.candidates >= sum(2 ** (k - 1) * n for k, n in enumerate(c.candidate_histogram) if k > 0)
    assert (c.fallback_pixels > 0) == (c.overflowed_walks > 0)
    assert c.shaft_box_tests >= 2 * c.walks and c.box_tests > 0
    if renderer.device.subgroup_size == 8:
        assert c.walks == _bundles_with_surface(renderer, rows)
    renderer.configure(dataclasses.replace(cfg, traversal="ray"))
    renderer.render(1)
    ray = renderer.count_shadow()
    assert ray.walks == ray.bundle_pixels == ray.shaft_box_tests == ray.candidates == 0 and ray.box_tests > 0


@pytest.mark.parametrize("spp", [value("HVK_BUNDLE_MANY_SPP") - 1, value("HVK_BUNDLE_MANY_SPP")])
def test_default_rows_follow_the_rays_per_pixel(renderer: Renderer, spp: int) -> None:
    """bundle_rows = 0 is 8 rows below spp 8 and 4 from spp 8 on (hvk_constants.h): the walks
    counted are those of bundles of that many rows, and the image is the explicit setting's."""
    if renderer.device.subgroup_size != 8:
        pytest.skip("a bundle's pixels follow from an 8-lane subgroup here")
    rows = value("HVK_BUNDLE_ROWS_MANY_SPP") if spp >= value("HVK_BUNDLE_MANY_SPP") else value("HVK_BUNDLE_ROWS")
    scene = thesis_scene(3)
    upload(renderer, scene)
    cfg = dataclasses.replace(frame_config(scene, 64, 48, accel="bvh", spp=spp), traversal="bundle")
    default = _shadow(renderer, cfg)
    assert renderer.count_shadow().walks == _bundles_with_surface(renderer, rows)
    assert np.array_equal(default, _shadow(renderer, dataclasses.replace(cfg, bundle_rows=rows)))


def test_refused_where_it_cannot_run(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    upload(renderer, scene)
    cfg = frame_config(scene, 16, 12, accel="bvh", traversal="bundle")
    for bad, message in (
        ({"accel": "spheres"}, "bundle traversal walks the BVH"),
        ({"accel": "none"}, "bundle traversal walks the BVH"),
        ({"sample_lanes": True}, "bundle traversal and sample lanes do not combine"),
        ({"bundle_capacity": 1025}, "bundle capacity 1025 exceeds 1024"),
        ({"bundle_rows": 33}, "bundle rows 33 exceed 32"),
    ):
        with pytest.raises(NativeError, match=message):
            renderer.configure(dataclasses.replace(cfg, **bad))  # type: ignore[arg-type]
    with pytest.raises(NativeError, match="unknown traversal 'beam'"):
        renderer.configure(dataclasses.replace(cfg, traversal="beam"))


# ---- the stability suite's extreme scenes, with the same rows ----------------------------------


# The stability cases' rows that shadow rays measure (their shadow-map rows trace none).
@pytest.mark.parametrize("case", ["contact", "scale", "certainly-lit"])
def test_stability_cases_unchanged(renderer: Renderer, case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Contact shadows down to 1e-6 gaps, scales 1e-4..1e5 and shifts to 1e6, grazing light: the
    same measured rows, pixel counts included, with bundles as with per-ray walks."""
    ray = stability_rows(renderer, case, monkeypatch, lambda c: dataclasses.replace(c, traversal="ray", bundle_rows=4))
    bundle = stability_rows(
        renderer, case, monkeypatch, lambda c: dataclasses.replace(c, traversal="bundle", bundle_rows=4)
    )
    for a, b in zip(ray, bundle, strict=True):
        print(st.format_row(b))
        assert (a.parameters, a.measured, a.passed) == (b.parameters, b.measured, b.passed)


def test_stability_leak_grid_shadow_identical(renderer: Renderer) -> None:
    """The leak grid (every ray through a shared corner, edge or diagonal) lit from inside the box:
    its shadow rays graze the same edges, and the bundle gives the per-ray walk's image."""
    scene, _ = st.leak_scene(64)
    upload(renderer, scene)
    for intersect in ("watertight", "mt"):
        cfg = frame_config(scene, 64, 64, spp=4, accel="bvh", intersect=intersect, origin="ulp")
        _identical(renderer, cfg, bundle_rows=8)
