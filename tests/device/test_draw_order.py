"""The raster pass's draw order (hvk_config.draw_order): the objects after the enclosure drawn
nearest first or as the scene lists them. The depth test keeps the nearest fragment whatever the
order, so every G-buffer output is bit-identical; a wrong order of index ranges (a triangle lost or
drawn twice, the enclosure moved into the culled draw) would show here."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, NativeError, Renderer
from hybrid_vk.scene import Scene, thesis_scene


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
