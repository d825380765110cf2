"""Work skips: each leaves the shadow image bit-identical (enclosure, horizon, certainly lit), is
refused where it is not provably exact, and cuts work where it applies. The certainly-lit skip
(--skips lit, glsl/common/cone.glsl) answers 0 without rays for a pixel whose cone to the light ball
meets no triangle: it must never change the image, in either mode that has bounds to test, with
every sampler and origin rule and with the other per-pixel shortcuts."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest
from support import icosphere_scene, shadow_and_position, with_light_backfaces

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure.stability import TILT, _lit_scene, _transform
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, NativeError, Renderer
from hybrid_vk.references.walk import light_facing, threaded_tree
from hybrid_vk.scene import Light, thesis_scene

F32 = npt.NDArray[np.float32]


def _with_and_without(r: Renderer, cfg: FrameConfig) -> tuple[F32, F32, int]:
    """(shadow without the skip, shadow with it, pixels the skip answered without rays)."""
    r.configure(dataclasses.replace(cfg, skips=("enclosure",)))
    r.render(1)
    off = r.read_shadow()
    r.configure(dataclasses.replace(cfg, skips=("enclosure", "lit")))
    r.render(1)
    on = r.read_shadow()
    c = r.count_tests()
    assert c.truncated_pixels == 0
    return off, on, (c.shadow_rays - c.rays_cast) // cfg.spp


@pytest.mark.parametrize("accel", ["spheres", "bvh"])
@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("step", [1, 3, 5])
def test_lit_skip_is_bit_identical(renderer: Renderer, accel: str, primary: str, step: int) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    off, on, answered = _with_and_without(renderer, frame_config(scene, 64, 48, accel=accel, primary=primary))
    assert np.array_equal(on, off)
    assert answered > 0.2 * 64 * 48  # most of the floor is certainly lit at these steps
    assert answered <= int((off == 0).sum())  # it only ever answers pixels whose factor is 0


@pytest.mark.parametrize("sampler", ["volume", "surface", "thesis", "stratified", "sobol"])
@pytest.mark.parametrize("origin", ["ulp", "fixed"])
def test_lit_skip_is_bit_identical_for_every_sampler_and_origin(renderer: Renderer, sampler: str, origin: str) -> None:
    """The samplers end their rays at different points of the light ball; the cone holds them all."""
    scene = thesis_scene(4)
    upload(renderer, scene)
    cfg = frame_config(scene, 48, 36, spp=4, accel="bvh", sampler=sampler, origin=origin, intersect="mt")
    off, on, answered = _with_and_without(renderer, cfg)
    assert np.array_equal(on, off) and answered > 0


def test_lit_skip_with_adaptive_sampling_and_sample_lanes(renderer: Renderer) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    for extra in ({"adaptive": 4}, {"sample_lanes": True, "traversal": "ray"}):  # lanes: per-ray walks only
        cfg = dataclasses.replace(frame_config(scene, 40, 30, spp=16, accel="bvh"), **extra)
        off, on, answered = _with_and_without(renderer, cfg)
        assert np.array_equal(on, off) and answered > 0, extra


def test_spheres_and_bvh_answer_the_same_pixels(renderer: Renderer) -> None:
    """Both modes end in the same per-triangle cone test (object spheres and BVH boxes only prune),
    so they skip the same pixels: a cross-check of the two traversals."""
    scene = thesis_scene(5)
    upload(renderer, scene)
    answered = {}
    for accel in ("spheres", "bvh"):
        _, _, answered[accel] = _with_and_without(renderer, frame_config(scene, 64, 48, accel=accel))
    assert answered["spheres"] == answered["bvh"] > 0


@pytest.mark.parametrize("elevation", [10.0, 1.0, 0.1])
@pytest.mark.parametrize(("scale", "shift"), [(1.0, 0.0), (1e-3, 0.0), (1e4, 0.0), (1.0, 1e4)])
def test_lit_skip_is_exact_at_grazing_light_and_extreme_scales(
    renderer: Renderer, elevation: float, scale: float, shift: float
) -> None:
    """A tilted floor with a box above it, the light down to 0.1 degrees above the horizon, the
    whole scene scaled or moved far from the origin: the margins in cone.glsl must hold."""
    scene = _transform(_lit_scene(elevation), TILT, scale, shift)
    upload(renderer, scene)
    for origin in ("ulp", "fixed"):
        off, on, answered = _with_and_without(renderer, frame_config(scene, 48, 36, spp=4, accel="bvh", origin=origin))
        assert np.array_equal(on, off), (origin, int((on != off).sum()))
        if shift == 0.0:  # shifted by 1e4, the fixed rule's acne leaves few pixels to skip
            assert answered > 0, origin


def test_lit_skip_refused_without_bounds(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    upload(renderer, scene)
    with pytest.raises(NativeError, match="certainly-lit skip needs bounds"):
        renderer.configure(frame_config(scene, 16, 12, accel="none", skips=("enclosure", "lit")))


@pytest.mark.parametrize("accel", ["none", "spheres", "bvh"])
@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("skip", ["enclosure", "horizon"])
def test_each_skip_is_bit_identical(renderer: Renderer, accel: str, primary: str, skip: str) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    off, _ = shadow_and_position(renderer, scene, accel, primary, skips=())
    cast_off = renderer.count_tests().rays_cast
    on, _ = shadow_and_position(renderer, scene, accel, primary, skips=(skip,))
    if skip == "enclosure":
        assert renderer.scene_stats().enclosure_skip_applied == 1
    assert np.array_equal(on, off)
    if skip == "horizon":  # it answers pixels without rays
        assert renderer.count_tests().rays_cast < cast_off


@pytest.mark.parametrize("origin", ["ulp", "fixed"])
def test_horizon_skip_is_bit_identical_on_many_small_boxes(renderer: Renderer, origin: str) -> None:
    """Step 7's small boxes put many receivers near an edge with the light grazing their face: the
    case where rays traced from the lifted origin used to leak round the edge (165 of 19 200
    pixels differed at 160x120, spp 8, before the behind-the-receiver rule)."""
    scene = thesis_scene(7)
    upload(renderer, scene)
    cfg = frame_config(scene, 160, 120, spp=8, accel="bvh", seed=3, origin=origin)
    shadows = []
    for skips in (("enclosure",), ("enclosure", "horizon")):
        renderer.configure(dataclasses.replace(cfg, skips=skips))
        renderer.render(1)
        shadows.append(renderer.read_shadow())
    assert np.array_equal(shadows[0], shadows[1])


def test_skips_together_cut_work(renderer: Renderer) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    counts = {}
    for skips in ((), ("enclosure", "horizon")):
        renderer.configure(frame_config(scene, 64, 48, accel="bvh", skips=skips))
        renderer.render(1)
        counts[skips] = renderer.count_tests().triangle_tests
    assert counts[("enclosure", "horizon")] < counts[()]


def test_enclosure_skip_refused_when_light_outside(renderer: Renderer) -> None:
    scene = thesis_scene(2)
    outside = dataclasses.replace(scene, light=Light((0.0, 7.0, -2.0), 0.35))  # above the ceiling
    upload(renderer, outside)
    brute, _ = shadow_and_position(renderer, outside, "none", skips=())
    skipped, _ = shadow_and_position(renderer, outside, "bvh", skips=("enclosure",))
    assert renderer.scene_stats().enclosure_skip_applied == 0
    assert np.array_equal(skipped, brute)
    assert float(brute.mean()) > 0.9  # the ceiling really shadows everything


def test_enclosure_skip_refused_when_geometry_touches_a_wall(renderer: Renderer) -> None:
    # A box resting on the floor: an offset point on its base could cross the floor's plane.
    tri = np.array([[[-1.0, 0.0, -3.0], [1.0, 0.0, -3.0], [0.0, 0.0, -2.0]]])  # flat on the floor
    scene = place_mesh(tri.reshape(-1, 3), np.arange(3).reshape(1, 3))
    mesh_vertex = np.arange(len(scene.vertices))[:, None] >= 8  # after the room's 8 corners
    on_floor = np.where(mesh_vertex, scene.vertices * [1, 0, 1], scene.vertices).astype(np.float32)
    lowered = dataclasses.replace(scene, vertices=on_floor)
    upload(renderer, lowered)
    shadow_and_position(renderer, lowered, "bvh", skips=("enclosure",), res=(16, 12))
    assert renderer.scene_stats().enclosure_skip_applied == 0


def test_horizon_skip_is_exact_for_open_meshes_too(renderer: Renderer) -> None:
    """A light point behind the receiver counts as blocked in every pass, so the skip is exact
    for an open mesh as for a closed one (the defaults do not depend on it): here a single quad."""
    quad = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, 0.8], [0.0, -0.8, 0.6]])  # faces the camera, its back to the light
    open_scene = place_mesh(quad @ tilt.T, np.array([[0, 1, 2], [0, 2, 3]]))
    assert not open_scene.closed and thesis_scene(1).closed
    assert frame_config(open_scene, 8, 8, accel="bvh").skips == frame_config(thesis_scene(1), 8, 8, accel="bvh").skips
    upload(renderer, open_scene)
    on, _ = shadow_and_position(renderer, open_scene, "bvh", skips=("enclosure", "horizon"))
    answered = renderer.count_tests()
    off, _ = shadow_and_position(renderer, open_scene, "bvh", skips=("enclosure",))
    assert answered.rays_cast < renderer.count_tests().rays_cast, "the skip should answer some pixels here"
    assert np.array_equal(on, off)


def test_rays_cast_leave_out_the_horizon_skip(renderer: Renderer) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    for skips, fewer in (((), False), (("horizon",), True)):
        renderer.configure(frame_config(scene, 64, 48, accel="bvh", skips=skips))
        renderer.render(1)
        c = renderer.count_tests()
        assert c.shadow_rays == 64 * 48 * 3
        assert (c.rays_cast < c.shadow_rays) == fewer and c.rays_cast % 3 == 0


def _light_backfaces(r: Renderer, cfg: FrameConfig) -> tuple[int, int]:
    """(whether the light-backface skip applied, the faces it left out) for `cfg`."""
    r.configure(cfg)
    stats = r.scene_stats()
    return stats.light_backface_skip_applied, stats.bvh_light_backfaces


@pytest.mark.parametrize("step", [1, 3, 5])
def test_light_backface_skip_leaves_out_the_faces_the_host_rule_names(renderer: Renderer, step: int) -> None:
    """The native cull and its restatement in walk.light_facing agree face for face in number, and
    the tree is the one built over the kept faces alone."""
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, 32, 24, accel="bvh")
    assert "lightbackfaces" in cfg.skips
    tris = scene.triangles()[scene.enclosure_triangles :]
    kept = light_facing(tris, scene.light.center, scene.light.radius)
    assert _light_backfaces(renderer, cfg) == (1, int((~kept).sum()))
    assert 0.3 < (~kept).mean() < 0.6  # a box shows the light three or four of its six faces
    assert renderer.scene_stats().bvh_nodes == threaded_tree(scene).nodes


def test_light_backface_skip_applied_only_where_exact(renderer: Renderer) -> None:
    """Not with Moller-Trumbore (a crossing through an edge can slip between its triangles), not
    with closest-hit camera rays, not with the light ball touching the meshes' bounds (a segment
    could end inside a mesh), not for an open mesh; and the image is the same either way."""
    scene = thesis_scene(3)
    upload(renderer, scene)
    base = frame_config(scene, 48, 36, accel="bvh")
    assert _light_backfaces(renderer, base)[0] == 1
    among = dataclasses.replace(base, light_center=(0.0, 1.2, -3.0), light_radius=0.05)  # between the boxes
    for cfg in (dataclasses.replace(base, intersect="mt"), dataclasses.replace(base, primary="ray"), among):
        assert _light_backfaces(renderer, cfg) == (0, 0), cfg
        renderer.render(1)
        with_skip = renderer.read_shadow()
        renderer.configure(with_light_backfaces(cfg, False))
        renderer.render(1)
        assert np.array_equal(with_skip, renderer.read_shadow())
    quad = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]])
    open_scene = place_mesh(quad, np.array([[0, 1, 2], [0, 2, 3]]))
    upload(renderer, open_scene)
    assert _light_backfaces(renderer, frame_config(open_scene, 16, 12, accel="bvh")) == (0, 0)


def test_light_backface_skip_on_a_user_mesh_near_grazing_light(renderer: Renderer) -> None:
    """A closed user mesh lit nearly edge-on: many faces within a hair of the light's horizon, where
    the cull's margin decides; the images with and without it are the same."""
    scene = icosphere_scene()
    assert scene.closed
    upload(renderer, scene)
    for light in ((0.8, 4.2, -2.0), (3.6, 0.9, -3.0)):
        cfg = dataclasses.replace(frame_config(scene, 64, 48, accel="bvh", spp=8), light_center=light)
        applied, left_out = _light_backfaces(renderer, cfg)
        assert applied == 1 and left_out > 0
        renderer.render(1)
        on = renderer.read_shadow()
        renderer.configure(with_light_backfaces(cfg, False))
        renderer.render(1)
        off = renderer.read_shadow()
        assert np.array_equal(on, off) and ((off > 0) & (off < 1)).any()
