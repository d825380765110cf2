"""The counting pass's per-ray walk totals against an independent host replay of the threaded walk
(hybrid_vk/references/walk.py): the same tree, the rays the float64 mirror rebuilds from the
device's G-buffer, the box tests and triangle tests of every walk summed, and every pixel's blocked
count, and the lane-slots the walks take (walk_slots: the subgroup waits for its slowest lane at
every sample). The replay's slab test runs in float64 without the shader's outward scaling and its
leaves use Moller-Trumbore, so a ray that grazes a box or an edge within float32 rounding may count
differently. Measured: the box tests equal in every case here, the triangle tests equal but for 6
of 136 697 (step 5, sobol); 2 box tests in 22.9 million at step 10, 640x480 (docs/results.md,
"Where the walks' box tests go")."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.references.walk import rendered_rays, replay, threaded_tree, walk_slots
from hybrid_vk.scene import thesis_scene

TOLERANCE = 5e-4  # of the totals: about 10 times the largest difference measured (4.4e-5)


@pytest.mark.parametrize(("step", "sampler", "spp"), [(3, "cone", 3), (5, "cone", 3), (7, "cone", 3), (5, "sobol", 8)])
def test_walk_counts_equal_a_host_replay(renderer: Renderer, step: int, sampler: str, spp: int) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    cfg = frame_config(scene, 96, 72, spp=spp, sampler=sampler, accel="bvh", traversal="ray")
    rays = rendered_rays(renderer, scene, cfg)
    factor = renderer.read_shadow()
    counts = renderer.count_shadow()
    tree = threaded_tree(scene)
    assert renderer.scene_stats().bvh_nodes == tree.nodes

    walk = replay(tree, rays.o[rays.cast], rays.d[rays.cast])
    stopped = walk["boxes_stopped"] >= 0

    assert counts.walk_box_tests == counts.box_tests  # per-ray traversal: every box test is a walk's
    assert counts.walk_box_tests == pytest.approx(int(walk["boxes"].sum()), rel=TOLERANCE)
    assert counts.triangle_tests == pytest.approx(int(walk["triangle_tests"].sum()), rel=TOLERANCE)
    assert 0 < stopped.mean() < 1  # some rays blocked, some not: both kinds of walk are compared
    differ = np.rint(factor[rays.surface] * spp) != rays.blocked_counts(stopped)
    assert differ.sum() <= max(1, int(1e-3 * differ.size)), f"{int(differ.sum())} pixels' blocked counts differ"
    lanes = renderer.device.subgroup_size
    slots = walk_slots(rays.per_ray_image(walk["boxes"]), lanes)
    assert counts.walk_slots == pytest.approx(slots, rel=TOLERANCE)
    assert counts.walk_slots > counts.walk_box_tests  # some lanes idle: the slots are not the tests again
