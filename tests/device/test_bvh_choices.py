"""Three choices about the BVH that must not change an any-hit answer, only its cost. The any-hit
rays' walk (glsl/common/bvh.glsl, any_hit_walk): the threaded walk (skip pointers, children nearer
the light first; native/bvh_thread.hpp) and the stack walk (the nearer child first) test the same
leaves with the same slab and triangle tests, in another order. The builder's measure (bvh_sah:
surface area, or the light's solid angle; native/bvh.cpp) makes another tree over the same
triangles: every box holds its triangles and the slab test keeps every box a hit triangle lies in,
so each ray still tests every triangle it could hit. The light-backface skip (native/light_backfaces.hpp)
leaves out faces of closed meshes that a shadow segment can only enter by, never leave by: every
segment that crosses one crosses a face kept. So the images must be bit-identical under
either choice: per-ray walks and the bundle fallback from its entry node, every sampler, origin and
intersection rule, both primaries, a moved light (the tree threaded, or built, again), a user mesh
and the stability suite's extreme scenes."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest
from support import icosphere_scene, stability_rows, with_light_backfaces

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import stability as st
from hybrid_vk.native import FrameConfig, NativeError, Renderer
from hybrid_vk.scene import thesis_scene

F32 = npt.NDArray[np.float32]
WIDTH, HEIGHT = 61, 47
Choice = tuple[str, tuple[str, str]]  # a FrameConfig field (or "lightbackfaces") and the two values compared
CHOICES: dict[str, Choice] = {
    "walk": ("any_hit_walk", ("stack", "threaded")),
    "sah": ("bvh_sah", ("surface", "light")),
    "lightbackfaces": ("lightbackfaces", ("off", "on")),  # the skip taken out of or added to cfg.skips
}


def _set(cfg: FrameConfig, field: str, value: str) -> FrameConfig:
    if field != "lightbackfaces":
        return dataclasses.replace(cfg, **{field: value})  # type: ignore[arg-type]
    return with_light_backfaces(cfg, value == "on")


@pytest.fixture(params=list(CHOICES))
def choice(request: pytest.FixtureRequest) -> Choice:
    return CHOICES[request.param]


def _shadow(r: Renderer, cfg: FrameConfig) -> F32:
    r.configure(cfg)
    r.render(1)
    return r.read_shadow()


def _identical(r: Renderer, cfg: FrameConfig, choice: Choice) -> F32:
    field, values = choice
    images = []
    for value in values:
        images.append(_shadow(r, _set(cfg, field, value)))
        assert r.count_tests().truncated_pixels == 0
    differ = int((images[0] != images[1]).sum())
    assert differ == 0, f"{differ} of {images[0].size} pixels differ"
    assert np.isfinite(images[1]).all()
    return images[1]


def _penumbra(shadow: F32) -> int:
    return int(((shadow > 0) & (shadow < 1)).sum())


@pytest.mark.parametrize("traversal", ["ray", "bundle"])
@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("step", [1, 3, 5])
def test_bit_identical_on_the_thesis_steps(
    renderer: Renderer, step: int, primary: str, traversal: str, choice: Choice
) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", primary=primary, traversal=traversal)
    shadow = _identical(renderer, cfg, choice)
    assert _penumbra(shadow) > 0 and (shadow == 1).any()


@pytest.mark.parametrize(("intersect", "origin"), [("watertight", "ulp"), ("mt", "fixed")])
@pytest.mark.parametrize("sampler", ["volume", "surface", "cone", "thesis", "stratified", "sobol"])
def test_bit_identical_for_every_sampler(
    renderer: Renderer, sampler: str, origin: str, intersect: str, choice: Choice
) -> None:
    scene = thesis_scene(4)
    upload(renderer, scene)
    cfg = frame_config(scene, 48, 36, spp=4, accel="bvh", sampler=sampler, origin=origin, intersect=intersect)
    assert _penumbra(_identical(renderer, cfg, choice)) > 0


@pytest.mark.parametrize("traversal", ["ray", "bundle"])
def test_each_choice_changes_the_walks(renderer: Renderer, traversal: str, choice: Choice) -> None:
    """The witness for every test here: the two values reach the walks (the per-ray walks, and an
    overflowed bundle's from its entry), which test other boxes, so an equal image is a result and
    not a field the renderer ignored."""
    scene = thesis_scene(5)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", traversal=traversal)
    if traversal == "bundle":
        cfg = dataclasses.replace(cfg, bundle_capacity=1, bundle_rows=8)
    field, values = choice
    counts = []
    for value in values:
        _shadow(renderer, _set(cfg, field, value))
        counts.append(renderer.count_shadow())
    assert counts[0].walk_box_tests > 0
    assert counts[0].walk_box_tests != counts[1].walk_box_tests


def test_bit_identical_in_the_bundle_fallback(renderer: Renderer, choice: Choice) -> None:
    """A capacity of 1 makes most bundles overflow: their rays walk from the bundle's entry node,
    the threaded walk from that node's entry."""
    scene = thesis_scene(5)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", traversal="bundle")
    cfg = dataclasses.replace(cfg, bundle_capacity=1, bundle_rows=8)
    _identical(renderer, cfg, choice)
    assert renderer.count_shadow().fallback_pixels > 0


def test_bit_identical_with_skips_and_adaptive_sampling(renderer: Renderer, choice: Choice) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    skips = ("enclosure", "horizon", "lit")
    _identical(renderer, frame_config(scene, WIDTH, HEIGHT, accel="bvh", skips=skips), choice)
    _identical(renderer, frame_config(scene, 40, 30, spp=16, accel="bvh", adaptive=4, skips=("enclosure",)), choice)


def test_a_moved_light_makes_the_tree_again(renderer: Renderer, choice: Choice) -> None:
    """The threaded order and the light's tree follow the light: after a frame lit from elsewhere,
    the walk's box tests are those of a tree made afresh for this light (threaded again, and with
    bvh_sah light built again or taken from the cache), and the image is the other choice's."""
    scene = thesis_scene(4)
    here = frame_config(scene, WIDTH, HEIGHT, accel="bvh")
    elsewhere = dataclasses.replace(here, light_center=(-3.0, 1.0, 1.0))
    upload(renderer, scene)  # a fresh scene: its tree threaded for the first light it is configured with
    _shadow(renderer, here)
    fresh = renderer.count_shadow()
    _shadow(renderer, elsewhere)
    moved = renderer.count_shadow()
    _shadow(renderer, here)
    back = renderer.count_shadow()
    assert (back.box_tests, back.triangle_tests) == (fresh.box_tests, fresh.triangle_tests)
    assert moved.box_tests != fresh.box_tests
    _identical(renderer, elsewhere, choice)


def test_bit_identical_on_a_user_mesh(renderer: Renderer, choice: Choice) -> None:
    scene = icosphere_scene()
    upload(renderer, scene)
    for traversal in ("ray", "bundle"):
        assert (
            _penumbra(
                _identical(renderer, frame_config(scene, 64, 48, accel="bvh", spp=4, traversal=traversal), choice)
            )
            > 0
        )


def test_refuses_an_unknown_walk_or_measure(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    upload(renderer, scene)
    with pytest.raises(NativeError, match="unknown any_hit_walk 'queue'"):
        renderer.configure(dataclasses.replace(frame_config(scene, 16, 12, accel="bvh"), any_hit_walk="queue"))
    with pytest.raises(NativeError, match="unknown bvh_sah 'volume'"):
        renderer.configure(dataclasses.replace(frame_config(scene, 16, 12, accel="bvh"), bvh_sah="volume"))


@pytest.mark.parametrize("case", ["contact", "scale", "certainly-lit"])
def test_stability_cases_unchanged(
    renderer: Renderer, case: str, monkeypatch: pytest.MonkeyPatch, choice: Choice
) -> None:
    """Contact gaps down to 1e-6, scales 1e-4..1e5 and shifts to 1e6, grazing light: the same rows."""
    field, (first, second) = choice
    one = stability_rows(renderer, case, monkeypatch, lambda c: _set(c, field, first))
    other = stability_rows(renderer, case, monkeypatch, lambda c: _set(c, field, second))
    for a, b in zip(one, other, strict=True):
        assert (a.parameters, a.measured, a.passed) == (b.parameters, b.measured, b.passed)


def test_stability_leak_grid_shadow_identical(renderer: Renderer, choice: Choice) -> None:
    scene, _ = st.leak_scene(64)
    upload(renderer, scene)
    for intersect in ("watertight", "mt"):
        cfg = frame_config(scene, 64, 64, spp=4, accel="bvh", intersect=intersect, origin="ulp")
        _identical(renderer, cfg, choice)
