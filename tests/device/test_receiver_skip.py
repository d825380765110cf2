"""The receiver skip (--accel grid; native/receiver_faces.hpp, shadow.comp receiver_clear): a shadow
ray leaves out its receiver's own object where the receiver's triangle is a supporting plane of that
object seen from its free side. The raster pass's G-buffer names that object in normal.w (k + 1), 0
where the proof fails (primary rays name none); the answers stay the BVH's per-ray walk's
(test_grid.py checks every mode), here also where an object shadows itself."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.scene import Scene, thesis_scene

WIDTH, HEIGHT = 96, 72
Mask = npt.NDArray[np.bool_]


def _receivers(r: Renderer, scene: Scene, primary: str) -> tuple[Mask, npt.NDArray[np.float32], npt.NDArray[np.int64]]:
    """(surface mask, the object number in normal.w, the box each surface pixel lies on: k + 1, 0 for
    the room, whose walls alone have axis-aligned normals: the boxes are randomly rotated)."""
    upload(r, scene)
    r.configure(frame_config(scene, WIDTH, HEIGHT, accel="grid", primary=primary))
    r.render(1)
    position, normal = r.read_gbuffer()
    surface = position[..., 3] != 0
    spheres = scene.object_spheres().astype(np.float64)
    p = position[..., :3].astype(np.float64)
    dist = np.linalg.norm(p[..., None, :] - spheres[None, None, 1:, :3], axis=-1)  # the room (object 0) apart
    inside = dist <= spheres[None, None, 1:, 3] * (1 + 1e-5)
    wall = (np.abs(normal[..., :3]) == 1.0).any(axis=-1)
    box = np.where(inside.any(axis=-1) & ~wall, inside.argmax(axis=-1) + 2, 0)  # k + 1 of the box, k >= 1
    return surface, normal[..., 3], box


def test_gbuffer_names_each_convex_receivers_object(renderer: Renderer) -> None:
    """Every box is convex and seen from outside: each box pixel names its own box; the room, seen
    from inside, names nothing (its other walls lie in front of every wall)."""
    surface, named, box = _receivers(renderer, thesis_scene(3), "raster")
    on_box = surface & (box > 0)
    assert on_box.sum() > 100 and (surface & (box == 0)).sum() > 100
    assert (named[on_box] == box[on_box]).all()
    assert (named[surface & (box == 0)] == 0).all()
    assert (named[~surface] == 0).all()


def test_primary_rays_name_no_receiver(renderer: Renderer) -> None:
    """The skip's premise (the G-buffer position within a fraction of the origin push of its
    triangle) was measured on the raster pass: primary rays' G-buffer names nothing."""
    surface, named, _ = _receivers(renderer, thesis_scene(3), "ray")
    assert surface.sum() > 100 and (named == 0).all()


def _stacked_object_scene() -> Scene:
    """The thesis's step-1 room with its two boxes made one object, the second moved between the
    first and the light: it shadows the first, a shadow the object casts on itself."""
    scene = thesis_scene(1)
    v = scene.vertices.copy()
    lower = v[8:16].astype(np.float64)
    toward = np.asarray(scene.light.center) - lower.mean(axis=0)
    v[16:24] = (lower + 0.45 * toward).astype(np.float32)
    ranges = np.array([[0, 12], [12, 24]], dtype=np.uint32)
    return dataclasses.replace(scene, name="stacked-object", vertices=v, object_ranges=ranges)


@pytest.mark.parametrize("primary", ["raster", "ray"])
def test_an_object_shadowing_itself_keeps_its_shadow(renderer: Renderer, primary: str) -> None:
    """Where one part of an object lies in front of a face, that face names nothing, and the shadow
    that part casts on it is the BVH's per-ray walk's, bit for bit."""
    scene = _stacked_object_scene()
    upload(renderer, scene)
    shadows = {}
    for accel in ("bvh", "grid"):
        renderer.configure(frame_config(scene, WIDTH, HEIGHT, accel=accel, traversal="ray", primary=primary))
        renderer.render(1)
        shadows[accel] = renderer.read_shadow()
        position, normal = renderer.read_gbuffer()
    assert int((shadows["bvh"] != shadows["grid"]).sum()) == 0
    # the lower box's pixels (within its own sphere) that the upper box shadows
    lower = scene.vertices[8:16].astype(np.float64)
    centre = 0.5 * (lower.min(axis=0) + lower.max(axis=0))
    radius = np.linalg.norm(lower - centre, axis=1).max()
    on_lower = (position[..., 3] != 0) & (np.linalg.norm(position[..., :3] - centre, axis=-1) <= radius * 1.0001)
    # faces with the whole light in front, so a blocked ray is the upper box's, not the face's own
    to_light = np.asarray(scene.light.center) - position[..., :3]
    facing = (normal[..., :3] * to_light).sum(axis=-1) > scene.light.radius
    shadowed = on_lower & facing & (shadows["grid"] > 0)
    assert shadowed.sum() > 10  # the self-shadow is in view
    assert (normal[..., 3][shadowed] == 0).all()  # no face the upper box shadows names its object
