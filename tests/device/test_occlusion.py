"""The occlusion skip (--skips occluded, native/occlusion.cpp): the raster pass leaves out the
objects the host proves hidden from the eye. The depth test keeps the nearest fragment, and a
left-out object has none in front of what is drawn, so every output is bit-identical to the pass
that draws everything; each test also checks that something was left out (or, where nothing may
be, that nothing was), so a skip that never applies cannot pass."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.geometry import CUBE_CORNERS, CUBE_FACES
from hybrid_vk.native import FrameConfig, Renderer
from hybrid_vk.scene import Scene, thesis_scene

OTHER_EYE = (-3.5, 1.2, 1.5)  # a view the skip was not tuned on (as the draw-order runs)


def _outputs(r: Renderer, cfg: FrameConfig) -> tuple[list[np.ndarray], int]:
    r.configure(cfg)
    r.render(1)
    stats = r.scene_stats()
    assert stats.occluded_skip_applied == int("occluded" in cfg.skips and cfg.primary == "raster")
    return [*r.read_gbuffer(), *r.read_shading(), r.read_shadow(), r.read_final()], stats.occluded_objects


def _with_and_without(r: Renderer, cfg: FrameConfig) -> int:
    """Asserts every output equal with and without the skip; returns the objects it left out."""
    without = tuple(s for s in cfg.skips if s != "occluded")
    drawn, none_left = _outputs(r, dataclasses.replace(cfg, skips=without))
    skipped, left_out = _outputs(r, dataclasses.replace(cfg, skips=(*without, "occluded")))
    assert none_left == 0
    assert np.any(drawn[0][..., 3] > 0), "nothing drawn"
    for k, (a, b) in enumerate(zip(drawn, skipped, strict=True)):
        assert np.array_equal(a, b), f"output {k} differs with {left_out} objects left out"
    return left_out


# The fewest objects each view must leave out at 320x240: the counts measured on 1f660ca (0 and 1,
# 2 and 6, 181 and 244, 5 796 and 6 581), the larger ones with a sixth of slack. At step 3 the
# thesis eye sees past every box, so there the skip must run and leave nothing out.
LEAST_LEFT_OUT = {
    (3, "thesis-eye"): 0, (3, "other-eye"): 1, (5, "thesis-eye"): 2, (5, "other-eye"): 6,
    (7, "thesis-eye"): 150, (7, "other-eye"): 200, (9, "thesis-eye"): 4800, (9, "other-eye"): 5500,
}  # fmt: skip


@pytest.mark.parametrize("eye", ["thesis-eye", "other-eye"])
@pytest.mark.parametrize("skips", [("enclosure",), ("enclosure", "backfaces")], ids=["drawn", "culled"])
@pytest.mark.parametrize("step", [3, 5, 7, 9])
def test_thesis_outputs_bit_identical(renderer: Renderer, step: int, skips: tuple[str, ...], eye: str) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, 320, 240, accel="bvh", skips=skips)
    if eye == "other-eye":
        cfg = dataclasses.replace(cfg, eye=OTHER_EYE)
    least = LEAST_LEFT_OUT[(step, eye)]
    left_out = _with_and_without(renderer, cfg)
    assert left_out >= least if least > 0 else left_out == 0


def _cubes(centres_halves: list[tuple[tuple[float, float, float], float]]) -> Scene:
    """The thesis room with one cube object per (centre, half size)."""
    room = thesis_scene(1)
    n = room.enclosure_triangles
    vertices, faces = [room.vertices[:8]], [room.faces[:n]]
    for k, (centre, half) in enumerate(centres_halves):
        vertices.append(np.asarray(centre) + half * (2.0 * CUBE_CORNERS - 1.0))
        faces.append(CUBE_FACES + 8 * (k + 1))
    m = len(centres_halves)
    ranges = [[0, n]] + [[n + 12 * k, 12] for k in range(m)]
    albedo = np.concatenate([room.albedo[:n], np.tile([[0.5, 0.6, 0.7]], (12 * m, 1))])
    return dataclasses.replace(
        room, name="cubes", vertices=np.concatenate(vertices).astype(np.float32),
        faces=np.concatenate(faces).astype(np.int32), albedo=albedo.astype(np.float32),
        object_ranges=np.array(ranges, dtype=np.uint32), closed=True,
    )  # fmt: skip


@pytest.mark.sanitize  # the host's cull (native/occlusion.cpp) under ASan/UBSan too
def test_a_cube_behind_a_larger_one_is_left_out(renderer: Renderer) -> None:
    # Seen along -z: the large cube hides the small one behind it, not the one beside it.
    scene = _cubes([((0.0, 1.0, -2.0), 0.5), ((0.0, 1.0, -4.0), 0.1), ((1.2, 1.0, -4.0), 0.1)])
    upload(renderer, scene)
    cfg = dataclasses.replace(frame_config(scene, 160, 120, accel="bvh"), eye=(0.0, 1.0, 1.0), target=(0.0, 1.0, -3.0))
    assert _with_and_without(renderer, cfg) == 1
    # Moved sideways until the small cube shows past the large one's edge: it must be drawn.
    side = dataclasses.replace(cfg, eye=(2.0, 1.0, 1.0), target=(0.6, 1.0, -3.0))
    assert _with_and_without(renderer, side) == 0
    position = renderer.read_gbuffer()[0]
    seen = position[position[..., 3] > 0][:, :3]
    assert np.any(np.all(np.abs(seen - (0.0, 1.0, -4.0)) <= 0.1 + 1e-6, axis=-1)), "the small cube is not seen"


def test_exact_with_the_eye_among_the_boxes_and_off_with_primary_rays(renderer: Renderer) -> None:
    # Among the boxes the near plane cuts some: those are neither left out nor count as hiding others.
    scene = thesis_scene(6)
    upload(renderer, scene)
    cfg = frame_config(scene, 160, 120, accel="bvh", skips=("enclosure", "occluded"))
    centre = scene.vertices[8:].mean(axis=0)
    inside = dataclasses.replace(cfg, eye=tuple(float(c) for c in centre), skips=("enclosure",))  # among the boxes
    assert _with_and_without(renderer, inside) > 0  # bit-identical, and the boxes behind the nearest are left out
    _, left_out = _outputs(renderer, dataclasses.replace(cfg, primary="ray"))
    assert left_out == 0


@pytest.mark.sanitize
def test_geometry_made_again_for_another_view_from_the_same_eye(renderer: Renderer) -> None:
    # With the skip, what is hidden depends on the whole view and the resolution, not the eye alone
    # (native/raster_geometry.hpp): a turn of the camera or a new resolution makes it again.
    scene = thesis_scene(8)
    upload(renderer, scene)
    cfg = frame_config(scene, 160, 120, accel="bvh", skips=("enclosure", "backfaces", "occluded"))
    turned = dataclasses.replace(cfg, target=(1.5, 0.6, -2.0))
    wider = dataclasses.replace(cfg, width=320, height=240)
    first, left_first = _outputs(renderer, cfg)
    for other in (turned, wider):
        seen, _ = _outputs(renderer, other)
        plain, _ = _outputs(renderer, dataclasses.replace(other, skips=("enclosure", "backfaces")))
        for k, (a, b) in enumerate(zip(seen, plain, strict=True)):
            assert np.array_equal(a, b), f"output {k} differs"
    again, left_again = _outputs(renderer, cfg)
    assert left_first > 0 and left_again == left_first
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a, b)
