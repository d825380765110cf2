"""The back-face skip (--skips backfaces, native/backfaces.cpp): the raster pass culls the back
faces of closed, outward-facing meshes seen from outside. It applies only where that is proven, and
where it applies it changes no pixel's surface except at a depth-buffer tie: a back face that
rounds to the same depth as the front face before it, at a silhouette, where the pass without the
skip keeps whichever was drawn first."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.geometry import CUBE_CORNERS, CUBE_FACES
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, Renderer
from hybrid_vk.scene import Scene, thesis_scene

F32 = npt.NDArray[np.float32]
DEPTH_ULPS = 8  # a tie: both surfaces within this many steps of the depth buffer (D32, 2^-24 near 1)


def _gbuffers(r: Renderer, cfg: FrameConfig) -> dict[str, tuple[F32, F32, F32, F32, int]]:
    out = {}
    for name, skips in (("drawn", ("enclosure",)), ("culled", ("enclosure", "backfaces"))):
        r.configure(dataclasses.replace(cfg, skips=skips))
        r.render(1)
        position, normal = r.read_gbuffer()
        phong, ambient = r.read_shading()
        out[name] = (position, normal, phong, ambient, r.scene_stats().backface_skip_applied)
    return out


def _depth_ties(scene: Scene, cfg: FrameConfig, a: F32, b: F32) -> tuple[int, int]:
    """(pixels whose surface differs, of those the ones that are not a depth-buffer tie)."""
    differ = np.any(a != b, axis=-1)
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    da = np.linalg.norm(a[differ][:, :3].astype(np.float64) - eye, axis=-1)
    db = np.linalg.norm(b[differ][:, :3].astype(np.float64) - eye, axis=-1)
    # d(depth)/d(distance) = n / d^2 for the perspective depth (n: z_near): one depth step is
    # d^2 / n * 2^-24 of distance.
    step = np.maximum(da, db) ** 2 / cfg.z_near * 2.0**-24
    return int(differ.sum()), int((np.abs(da - db) > DEPTH_ULPS * step).sum())


@pytest.mark.parametrize("step", [1, 2, 3, 4, 5])
def test_culled_gbuffer_equals_drawn_but_for_depth_ties(renderer: Renderer, step: int) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, 160, 120, accel="bvh")
    g = _gbuffers(renderer, cfg)
    assert g["drawn"][4] == 0 and g["culled"][4] == 1
    differ, not_ties = _depth_ties(scene, cfg, g["drawn"][0], g["culled"][0])
    assert not_ties == 0
    assert differ <= 1e-3 * cfg.width * cfg.height
    same = ~np.any(g["drawn"][0] != g["culled"][0], axis=-1)
    for k in range(1, 4):  # where the surface is the same point, so is everything shaded from it
        assert np.array_equal(g["drawn"][k][same], g["culled"][k][same])


def _cube_scene(flip: bool = False, drop: int = 0) -> Scene:
    faces = CUBE_FACES[:, ::-1] if flip else CUBE_FACES
    return place_mesh(CUBE_CORNERS, faces[drop:], name="cube")


@pytest.mark.parametrize(
    ("label", "scene", "applies"),
    [
        ("closed cube", _cube_scene(), True),
        ("inside-out cube", _cube_scene(flip=True), False),
        ("open cube", _cube_scene(drop=2), False),
    ],
)
def test_skip_applies_only_to_closed_outward_meshes(
    renderer: Renderer, label: str, scene: Scene, applies: bool
) -> None:
    upload(renderer, scene)
    cfg = frame_config(scene, 64, 48, accel="bvh")
    g = _gbuffers(renderer, cfg)
    assert g["culled"][4] == int(applies), label
    for k in range(4):  # a single convex cube has no silhouette ties: identical either way
        assert np.array_equal(g["drawn"][k], g["culled"][k]), label


@pytest.mark.parametrize("lift", [0.0, 1e-7, -1e-7, 1e-5, -1e-5, 1e-3, -1e-3])
def test_skip_exact_where_a_face_is_seen_edge_on(renderer: Renderer, lift: float) -> None:
    # The eye in (or just off) the plane of the cube's top face, where the host's facing test
    # (native/raster_geometry.cpp clearly_back_facing) and the device's are closest to disagreeing.
    scene = _cube_scene()
    box = scene.vertices[np.unique(scene.faces[scene.enclosure_triangles :])].astype(np.float64)  # the cube's corners
    top, centre = box[:, 1].max(), box.mean(axis=0)
    size = float(np.ptp(box[:, 0]))
    eye = (float(centre[0] + 2.0 * size), float(top + lift * size), float(centre[2] + 2.5 * size))
    upload(renderer, scene)
    cfg = dataclasses.replace(frame_config(scene, 64, 48, accel="bvh"), eye=eye, target=tuple(float(c) for c in centre))
    g = _gbuffers(renderer, cfg)
    assert g["culled"][4] == 1
    assert np.any(g["drawn"][0][..., 3] > 0)
    for k in range(4):  # one convex cube: no depth ties, so identical
        assert np.array_equal(g["drawn"][k], g["culled"][k]), k


def test_skip_refused_when_the_near_plane_cuts_a_mesh_or_rays_draw_primaries(renderer: Renderer) -> None:
    scene = thesis_scene(2)
    upload(renderer, scene)
    cfg = frame_config(scene, 64, 48, accel="bvh")
    centre = scene.vertices[scene.enclosure_triangles :].mean(axis=0)
    inside = dataclasses.replace(cfg, eye=tuple(float(c) for c in centre))  # among the boxes
    for label, c in (("eye among the meshes", inside), ("primary rays", dataclasses.replace(cfg, primary="ray"))):
        renderer.configure(dataclasses.replace(c, skips=("enclosure", "backfaces")))
        renderer.render(1)
        assert renderer.scene_stats().backface_skip_applied == 0, label


def test_default_skips_cull_for_bvh_and_rayquery_only() -> None:
    scene = thesis_scene(1)
    for accel, expected in (("none", False), ("spheres", False), ("bvh", True), ("rayquery", True)):
        assert ("backfaces" in frame_config(scene, 8, 8, accel=accel).skips) == expected
