"""The raster pass's draw order (hvk_config.draw_order): the objects after the enclosure drawn
nearest first or as the scene lists them. The depth test keeps the nearest fragment whatever the
order, so every G-buffer output is bit-identical wherever no two objects' fragments tie in depth
(at a tie the first drawn stays: the witness below); a wrong order of index ranges (a triangle lost
or drawn twice, the enclosure moved into the culled draw) would show here."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, NativeError, Renderer
from hybrid_vk.scene import WALL_ALBEDO, Scene, room, thesis_scene


def _outputs(r: Renderer, cfg: FrameConfig) -> list[np.ndarray]:
    r.configure(cfg)
    r.render(1)
    return [*r.read_gbuffer(), *r.read_shading()]


def _assert_orders_agree(r: Renderer, scene: Scene, cfg: FrameConfig) -> None:
    upload(r, scene)
    listed = _outputs(r, dataclasses.replace(cfg, draw_order="scene"))
    nearest = _outputs(r, dataclasses.replace(cfg, draw_order="near-first"))
    assert np.any(listed[0][..., 3] > 0), "nothing drawn"
    for k, (a, b) in enumerate(zip(listed, nearest, strict=True)):
        assert np.array_equal(a, b), f"output {k} differs"


@pytest.mark.parametrize("step", [1, 3, 5, 7])
@pytest.mark.parametrize("skips", [("enclosure",), ("enclosure", "backfaces"), ("enclosure", "backfaces", "occluded")])
def test_near_first_gbuffer_bit_identical(renderer: Renderer, step: int, skips: tuple[str, ...]) -> None:
    scene = thesis_scene(step)
    _assert_orders_agree(renderer, scene, frame_config(scene, 160, 120, accel="bvh", skips=skips))


@pytest.mark.parametrize("accel", ["none", "spheres"])
def test_near_first_bit_identical_for_the_thesis_modes(renderer: Renderer, accel: str) -> None:
    scene = thesis_scene(4)
    _assert_orders_agree(renderer, scene, frame_config(scene, 160, 120, accel=accel))


def test_near_first_bit_identical_for_a_user_mesh(renderer: Renderer) -> None:
    # an octahedron of 8 faces, one object besides the room
    corners = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    scene = place_mesh(corners, faces, name="octahedron")
    _assert_orders_agree(renderer, scene, frame_config(scene, 96, 72, accel="bvh"))


def test_unknown_draw_order_refused(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    upload(renderer, scene)
    with pytest.raises(NativeError, match="draw_order"):
        renderer.configure(dataclasses.replace(frame_config(scene, 32, 24, accel="bvh"), draw_order="far-first"))


def test_geometry_made_again_for_another_eye(renderer: Renderer) -> None:
    # The draw geometry is kept in the scene for the next configuration with the same eye, order
    # and skip (native/raster_geometry.hpp): a move of the eye must make it again, and a move back
    # give the first frame's G-buffer again.
    scene = thesis_scene(4)
    upload(renderer, scene)
    first = frame_config(scene, 160, 120, accel="bvh")
    moved = dataclasses.replace(first, eye=(-3.5, 1.2, 1.5))
    a = _outputs(renderer, first)
    b = _outputs(renderer, moved)
    again = _outputs(renderer, first)
    assert not np.array_equal(a[0], b[0])
    for k, (x, y) in enumerate(zip(a, again, strict=True)):
        assert np.array_equal(x, y), f"output {k} differs"
    upload(renderer, scene)  # a new scene: made again from it
    assert np.array_equal(_outputs(renderer, moved)[0], b[0])


def _tied_quads() -> Scene:
    """The room and two objects whose front quads coincide, in the view, at the same depth: red
    listed first, blue second. Blue also holds a small triangle beside the eye, out of view, so
    its bounding sphere comes nearest: the two orders draw them the other way round."""
    room_vertices, room_faces = room()
    quad = np.array([[-0.5, 1.0, -2.0], [0.5, 1.0, -2.0], [0.5, 2.0, -2.0], [-0.5, 2.0, -2.0]])
    beside_eye = np.array([[1.0, 2.6, 1.5], [1.1, 2.6, 1.5], [1.0, 2.7, 1.5]])
    vertices = np.concatenate([room_vertices, quad, quad, beside_eye]).astype(np.float32)
    red, blue = 8 + np.array([[0, 1, 2], [0, 2, 3]]), 12 + np.array([[0, 1, 2], [0, 2, 3]])
    faces = np.concatenate([room_faces, red, blue, [[16, 17, 18]]]).astype(np.int32)
    albedo = np.concatenate([WALL_ALBEDO, [[0.9, 0.1, 0.1]] * 2, [[0.1, 0.1, 0.9]] * 3]).astype(np.float32)
    ranges = np.array([[0, 12], [12, 2], [14, 3]], dtype=np.uint32)
    base = thesis_scene(1)
    return Scene("tied-quads", vertices, faces, albedo, ranges, base.camera, base.light, enclosure_triangles=12)


def test_the_order_drawn_is_the_order_asked(renderer: Renderer) -> None:
    # A witness that each order ran: where two objects' fragments tie in depth, the depth test
    # (LESS) keeps the first drawn, so the tie shows the order. (No thesis scene has such a tie.)
    scene = _tied_quads()
    assert (scene.face_normals()[12:14] @ np.array([0.0, 0.0, 1.0]) > 0).all()  # facing the eye
    upload(renderer, scene)
    cfg = frame_config(scene, 64, 48, accel="bvh", skips=("enclosure",))
    colours = {}
    for order in ("scene", "near-first"):
        phong, _ = _outputs(renderer, dataclasses.replace(cfg, draw_order=order))[2:]
        colours[order] = phong[24, 32, :3]
    assert colours["scene"][0] > colours["scene"][2], colours  # red, listed first, drawn first
    assert colours["near-first"][2] > colours["near-first"][0], colours  # blue, its sphere nearer
