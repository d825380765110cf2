"""The counting pass's record of the per-ray walks' SIMD use (glsl/shadow.comp count_walk): each
walk's slab tests, and per walk a subgroup ran, its size times its most slab tests in any lane
(a vector steps until its slowest lane is done). Checked on a scene where every walk takes one
step (the SIMD use is exactly 1), against the totals of the same pass, across traversals and with
a pixel's samples in neighbouring lanes."""

from __future__ import annotations

import dataclasses

import numpy as np

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.scene import Scene, thesis_scene

WIDTH, HEIGHT = 64, 48  # whole 8 x 8 workgroups: no lane without a pixel


def _boxes_outside(scene: Scene) -> Scene:
    """The thesis room with its boxes moved far outside it: the camera sees only the room's walls,
    and no segment from a wall to the light meets the tree's root box."""
    vertices = scene.vertices.copy()
    vertices[8:] += np.float32(100.0)  # the room's 8 corners come first (scene.room)
    return dataclasses.replace(scene, vertices=vertices)


def test_every_walk_one_step_uses_every_lane(renderer: Renderer) -> None:
    scene = _boxes_outside(thesis_scene(2))
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", traversal="ray", skips=())
    renderer.configure(cfg)
    renderer.render(1)
    c = renderer.count_shadow()
    assert c.rays_cast == c.shadow_rays == WIDTH * HEIGHT * cfg.spp  # walls everywhere, all in front of the light
    assert c.walk_box_tests == c.box_tests == c.rays_cast  # one test a walk: the root's entry, missed
    assert c.walk_slots == c.walk_box_tests and c.walk_lane_use == 1.0


def test_divergent_walks_use_part_of_the_lanes(renderer: Renderer) -> None:
    scene = thesis_scene(5)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", traversal="ray")
    renderer.configure(cfg)
    renderer.render(1)
    c = renderer.count_shadow()
    size = renderer.device.subgroup_size
    assert c.truncated_pixels == 0 and c.walk_box_tests == c.box_tests > 0
    assert c.walk_slots % size == 0 and c.walk_box_tests < c.walk_slots
    assert 0.0 < c.walk_lane_use < 1.0


def test_bundles_count_only_their_rays_own_walks(renderer: Renderer) -> None:
    """A bundle's rays tested against its list walk nothing; an overflowed bundle's rays walk from
    its entry node, so their walks hold part of the slab tests."""
    scene = thesis_scene(5)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", traversal="bundle")
    for capacity, overflows in ((1024, False), (16, True)):
        renderer.configure(dataclasses.replace(cfg, bundle_capacity=capacity, bundle_rows=8))
        renderer.render(1)
        c = renderer.count_shadow()
        assert (c.overflowed_walks > 0) == overflows
        if overflows:  # some bundles listed leaves, some walked per ray
            assert c.candidates > 0 and 0 < c.walk_box_tests < c.box_tests and c.walk_box_tests <= c.walk_slots
        else:
            assert c.walk_box_tests == c.walk_slots == 0 and c.box_tests > 0


def test_sample_lanes_count_every_lane(renderer: Renderer) -> None:
    """With a pixel's samples in neighbouring lanes the same rays walk the same boxes: the pixel's
    first lane sums its other lanes' slab tests into the pixel's count."""
    scene = thesis_scene(4)
    upload(renderer, scene)
    cfg = frame_config(scene, WIDTH, HEIGHT, accel="bvh", traversal="ray", spp=4)
    counts = []
    for lanes in (0, 1):
        renderer.configure(dataclasses.replace(cfg, sample_lanes=lanes))
        renderer.render(1)
        counts.append(renderer.count_shadow())
    assert counts[0].box_tests == counts[1].box_tests == counts[1].walk_box_tests > 0
    assert counts[0].triangle_tests == counts[1].triangle_tests
    assert counts[0].walk_slots != counts[1].walk_slots  # the lanes hold other rays: the layout did change
