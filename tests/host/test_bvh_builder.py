"""The BVH builder (native/bvh.cpp) through hvk_bvh_build, no device: its invariants (every distinct
triangle in exactly one leaf, each box holding its children, the depth bound) on thesis scenes and
degenerate inputs, for both of the SAH's measures (surface area, the light's solid angle), and that
each measure's tree is the cheaper one by its own measure."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest
from support import degenerate_triangles

from hybrid_vk.native import BvhArrays, NativeError, build_bvh
from hybrid_vk.scene import LIGHT_CENTER, LIGHT_RADIUS, thesis_scene

LEAF = np.uint32(0x80000000)
THESIS_LIGHT = (*LIGHT_CENTER, LIGHT_RADIUS)
# (sah, light): the thesis light; a point light at the origin, inside the degenerate inputs' boxes
MEASURES = [("surface", None), ("light", THESIS_LIGHT), ("light", (0.0, 0.0, 0.0, 0.0))]


def leaves_and_boxes(bvh: BvhArrays) -> tuple[list[tuple[int, int, npt.NDArray[np.float32]]], list[str]]:
    """Walks the tree from the root: returns leaves (first, count, box) and any containment errors."""
    leaves: list[tuple[int, int, npt.NDArray[np.float32]]] = []
    errors: list[str] = []
    stack: list[tuple[int, npt.NDArray[np.float32] | None, int]] = [(0, None, 1)]
    while stack:
        node, parent_box, depth = stack.pop()
        if depth > bvh.max_depth:
            errors.append(f"node {node} at depth {depth}")
        for side in (0, 1):
            lo, hi = bvh.nodes[node, 2 * side, :3], bvh.nodes[node, 2 * side + 1, :3]
            ref, count = int(bvh.node_bits[node, 2 * side, 3]), int(bvh.node_bits[node, 2 * side + 1, 3])
            box = np.stack([lo, hi])
            if (
                parent_box is not None
                and ref != int(LEAF)
                and not ((lo >= parent_box[0]).all() and (hi <= parent_box[1]).all())
            ):
                errors.append(f"child box of node {node} leaves its parent box")
            if ref & int(LEAF):
                if count:
                    leaves.append((ref & ~int(LEAF), count, box))
            else:
                stack.append((ref, box, depth + 1))
    return leaves, errors


def check_invariants(triangles: npt.NDArray[np.float32], bvh: BvhArrays) -> None:
    m = len(triangles)
    # Every triangle is in exactly one leaf, except exact duplicates of a lower-numbered one, which
    # the builder leaves out: that one stands for them.
    records = np.ascontiguousarray(triangles, dtype=np.float32).reshape(m, 9)
    _, first_copy = np.unique(records.view(np.dtype((np.void, 36))).ravel(), return_index=True)
    assert np.array_equal(np.sort(bvh.order), np.sort(first_copy)), "the leaf order: each distinct triangle once"
    leaves, errors = leaves_and_boxes(bvh)
    assert not errors, errors[:5]
    covered = np.zeros(len(bvh.order), dtype=np.int64)
    for first, count, box in leaves:
        covered[first : first + count] += 1
        corners = triangles[bvh.order[first : first + count]].reshape(-1, 3)
        assert (corners >= box[0]).all() and (corners <= box[1]).all(), "a leaf box must contain its triangles"
    assert (covered == 1).all(), "every distinct triangle in exactly one leaf"
    assert bvh.depth <= bvh.max_depth
    assert len(leaves) == bvh.leaf_count or (m == 0)


@pytest.mark.parametrize(("sah", "light"), MEASURES)
@pytest.mark.parametrize("step", [1, 3, 5])
def test_invariants_thesis(step: int, sah: str, light: tuple[float, float, float, float] | None) -> None:
    tris = thesis_scene(step).triangles()
    bvh = build_bvh(tris, sah, light)
    check_invariants(tris, bvh)


@pytest.mark.sanitize
@pytest.mark.parametrize(("sah", "light"), MEASURES)
@pytest.mark.parametrize("name", list(degenerate_triangles()))
def test_invariants_degenerate(name: str, sah: str, light: tuple[float, float, float, float] | None) -> None:
    tris = degenerate_triangles()[name]
    check_invariants(tris, build_bvh(tris, sah, light))


def surface_weight(box: npt.NDArray[np.float64]) -> float:
    e = box[1] - box[0]
    return float(e[0] * e[1] + e[1] * e[2] + e[2] * e[0])


def solid_angle_weight(box: npt.NDArray[np.float64], light: tuple[float, float, float, float]) -> float:
    """A box's solid angle seen from the light's centre, small-box limit (as native/bvh.cpp)."""
    e = box[1] - box[0]
    d = 0.5 * (box[0] + box[1]) - np.asarray(light[:3])
    dist = float(np.linalg.norm(d))
    u = np.abs(d) / dist
    return float(u[0] * e[1] * e[2] + u[1] * e[2] * e[0] + u[2] * e[0] * e[1]) / dist**2


def expected_tests(bvh: BvhArrays, weight: Callable[[npt.NDArray[np.float64]], float]) -> float:
    """The SAH's estimate of a ray's box and triangle tests: each box is entered with the chance
    weight(box) / weight(root's children's box), both children of an entered node are tested, and
    an entered leaf's triangles are."""
    boxes: list[tuple[npt.NDArray[np.float64], float]] = []
    stack = [0]
    while stack:
        node = stack.pop()
        for side in (0, 1):
            box = bvh.nodes[node, 2 * side : 2 * side + 2, :3].astype(np.float64)
            ref, count = int(bvh.node_bits[node, 2 * side, 3]), int(bvh.node_bits[node, 2 * side + 1, 3])
            if ref & int(LEAF):
                boxes.append((box, float(count)))
            else:
                boxes.append((box, 2.0))
                stack.append(ref)
    lo = np.min([b[0] for b, _ in boxes], axis=0)
    hi = np.max([b[1] for b, _ in boxes], axis=0)
    root = weight(np.stack([lo, hi]))
    return 2.0 + sum(weight(b) / root * tests for b, tests in boxes)


def test_each_measure_builds_the_cheaper_tree_by_its_own_measure() -> None:
    """The light's tree costs fewer expected tests for rays to the light, the surface tree for rays
    of every direction: the builder weighs boxes by the measure it is given (at this step 28.5
    against 32.1 by the light's measure, 48.0 against 50.7 by surface area)."""
    tris = thesis_scene(6).triangles()[12:]  # the boxes; the room stays out of the tree (accel_bvh.glsl)
    surface, light = build_bvh(tris), build_bvh(tris, "light", THESIS_LIGHT)

    def to_light(b: npt.NDArray[np.float64]) -> float:
        return solid_angle_weight(b, THESIS_LIGHT)

    assert expected_tests(light, to_light) < 0.95 * expected_tests(surface, to_light)
    assert expected_tests(surface, surface_weight) < 0.99 * expected_tests(light, surface_weight)


def test_refuses_a_light_without_the_light_measure() -> None:
    tris = thesis_scene(1).triangles()
    with pytest.raises(NativeError, match="goes with bvh_sah 'light' only"):
        build_bvh(tris, "light")
    with pytest.raises(NativeError, match="goes with bvh_sah 'light' only"):
        build_bvh(tris, "surface", THESIS_LIGHT)
    with pytest.raises(NativeError, match="unknown bvh_sah 'volume'"):
        build_bvh(tris, "volume")


def test_a_million_identical_triangles_build() -> None:
    tri = np.array([[0.0, 0.0, 0.0], [1e-2, 0.0, 0.0], [0.0, 1e-2, 0.0]], dtype=np.float32)
    tris = np.broadcast_to(tri, (1_000_000, 3, 3))
    bvh = build_bvh(tris)
    # Exact copies cannot change a hit: the first stands for all, in a single leaf.
    assert bvh.order.tolist() == [0]
    leaves, errors = leaves_and_boxes(bvh)
    assert not errors and [c for _, c, _ in leaves] == [1]


def test_many_triangles_around_one_point_build() -> None:
    """Distinct triangles sharing one centroid: no split separates them, so halving by index must
    keep the depth logarithmic."""
    rng = np.random.default_rng(8)
    offsets = rng.normal(size=(200_000, 1, 3)).astype(np.float32)
    tris = np.concatenate([offsets, -offsets, np.zeros_like(offsets)], axis=1)  # centroid (box centre) 0
    bvh = build_bvh(tris)
    assert bvh.depth <= 20 < bvh.max_depth
    check_invariants(tris, bvh)
