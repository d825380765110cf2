"""The threaded BVH (native/bvh_thread.cpp) through hvk_bvh_thread, no device: the order-free walk
over its entries (glsl/common/bvh.glsl bvh_thread_walk) reaches exactly the leaves that the pair
walk reaches under any box test that holds for every box containing a box it holds for (box
overlap), each entry carries its node's box bits, and of two children the one nearer the light
comes first."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from support import degenerate_triangles

from hybrid_vk.native import NativeError, build_bvh, thread_bvh
from hybrid_vk.scene import LIGHT_CENTER, thesis_scene

LEAF = 0x80000000
Query = tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]


def overlaps(lo: npt.NDArray[np.float32], hi: npt.NDArray[np.float32], q: Query) -> bool:
    return bool((lo <= q[1]).all() and (hi >= q[0]).all())


def pair_leaves(nodes: npt.NDArray[np.float32], q: Query) -> set[tuple[int, int]]:
    """(first, count) of the leaves the stack walk over the nodes reaches."""
    bits = nodes.view(np.uint32)
    found: set[tuple[int, int]] = set()
    stack = [0]
    while stack:
        n = stack.pop()
        for side in (0, 1):
            lo, hi = nodes[n, 2 * side, :3], nodes[n, 2 * side + 1, :3]
            ref, count = int(bits[n, 2 * side, 3]), int(bits[n, 2 * side + 1, 3])
            if (ref & LEAF and count == 0) or not overlaps(lo, hi, q):
                continue
            if ref & LEAF:
                found.add((ref & ~LEAF, count))
            else:
                stack.append(ref)
    return found


def thread_leaves(base: int, entries: npt.NDArray[np.float32], q: Query) -> tuple[list[tuple[int, int]], int]:
    """The leaves the threaded walk from the root entry reaches, in order, and its step count."""
    bits = entries.view(np.uint32)
    found: list[tuple[int, int]] = []
    t, steps = base, 0
    end = int(bits[0, 0, 3])
    while t < end:
        k = (t - base) // 2
        assert 0 <= k < len(entries) and (t - base) % 2 == 0, f"texel {t} is not an entry"
        steps += 1
        assert steps <= len(entries), "the walk visits an entry twice"
        ref = int(bits[k, 0, 3])
        enter = overlaps(entries[k, 0, :3], entries[k, 1, :3], q)
        if enter and ref & LEAF:
            found.append((ref & ~LEAF, int(bits[k, 1, 3])))
        t = t + 2 if enter or ref & LEAF else ref
    return found, steps


def queries(tris: npt.NDArray[np.float32], count: int, seed: int) -> list[Query]:
    """Boxes around random points of the scene's bounds, from a point to most of the scene, plus
    everything and nothing."""
    rng = np.random.default_rng(seed)
    lo, hi = tris.reshape(-1, 3).min(axis=0), tris.reshape(-1, 3).max(axis=0)
    span = float((hi - lo).max()) or 1.0
    out: list[Query] = [(lo - 1, hi + 1), (hi + span + 1, hi + span + 2)]
    for _ in range(count):
        c = rng.uniform(lo, hi)
        r = span * 10.0 ** rng.uniform(-4, -0.5)
        out.append(((c - r).astype(np.float32), (c + r).astype(np.float32)))
    return out


def check_threading(tris: npt.NDArray[np.float32], light: npt.ArrayLike, seed: int = 1) -> None:
    bvh = build_bvh(tris)
    nodes, entries = thread_bvh(bvh.nodes, light)
    base = 4 * len(nodes)
    leaves = pair_leaves(nodes, (np.full(3, -np.inf, np.float32), np.full(3, np.inf, np.float32)))
    if not leaves:
        assert len(entries) == 0
        return
    ebits, nbits = entries.view(np.uint32), nodes.view(np.uint32)
    # Every child slot but an empty leaf has one entry, and the root one more.
    empty = sum(
        1 for n in range(len(nodes)) for s in (0, 1) if nbits[n, 2 * s, 3] == LEAF and nbits[n, 2 * s + 1, 3] == 0
    )
    assert len(entries) == 1 + 2 * len(nodes) - empty
    for n in range(len(nodes)):
        for side in (0, 1):
            ref, w = int(nbits[n, 2 * side, 3]), int(nbits[n, 2 * side + 1, 3])
            if ref & LEAF:
                continue
            k = (w - base) // 2
            assert w >= base and (w - base) % 2 == 0 and k < len(entries), f"node {n} names entry texel {w}"
            assert (ebits[k, 0, :3] == nbits[n, 2 * side, :3]).all() and (
                ebits[k, 1, :3] == nbits[n, 2 * side + 1, :3]
            ).all()
    # Under box overlap, the walks reach the same leaves, the threaded one each once.
    for q in queries(tris, 40, seed):
        found, steps = thread_leaves(base, entries, q)
        assert len(found) == len(set(found))
        assert set(found) == pair_leaves(nodes, q)
    # Everything entered: every entry once, in order.
    found, steps = thread_leaves(base, entries, queries(tris, 0, seed)[0])
    assert steps == len(entries) and set(found) == leaves
    # Nearer the light first: an interior entry's first child is entry k + 1, its second follows
    # the first's subtree.
    centre = np.asarray(light, dtype=np.float32)

    def distance(k: int) -> float:
        return float(np.sum((0.5 * (entries[k, 0, :3] + entries[k, 1, :3]) - centre) ** 2))

    for k in range(len(entries)):
        ref = int(ebits[k, 0, 3])
        if ref & LEAF or k + 1 >= len(entries):
            continue
        first = k + 1
        first_end = first + 1 if ebits[first, 0, 3] & LEAF else (int(ebits[first, 0, 3]) - base) // 2
        if base + 2 * first_end < ref:  # a second child
            assert distance(first) <= distance(first_end)


@pytest.mark.parametrize("step", [1, 3, 5])
def test_threading_thesis(step: int) -> None:
    check_threading(thesis_scene(step).triangles(), LIGHT_CENTER, seed=step)


def test_threading_follows_the_light() -> None:
    tris = thesis_scene(3).triangles()
    bvh = build_bvh(tris)
    _, near_one = thread_bvh(bvh.nodes, LIGHT_CENTER)
    _, near_other = thread_bvh(bvh.nodes, (-3.5, 0.5, 1.5))
    assert near_one.shape == near_other.shape and not np.array_equal(near_one, near_other)
    check_threading(tris, (-3.5, 0.5, 1.5))


@pytest.mark.sanitize
@pytest.mark.parametrize("name", list(degenerate_triangles()))
def test_threading_degenerate(name: str) -> None:
    check_threading(degenerate_triangles()[name], LIGHT_CENTER)


def test_threading_one_triangle_and_none() -> None:
    one = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=np.float32)
    check_threading(one, LIGHT_CENTER)
    _, entries = thread_bvh(build_bvh(one).nodes, LIGHT_CENTER)
    assert len(entries) == 2  # the root entry and its leaf
    assert len(thread_bvh(build_bvh(np.zeros((0, 3, 3), np.float32)).nodes, LIGHT_CENTER)[1]) == 0


def test_threading_refuses_a_cycle() -> None:
    nodes = build_bvh(thesis_scene(1).triangles()).nodes.copy()
    bits = nodes.view(np.uint32)
    interior = [(n, s) for n in range(len(nodes)) for s in (0, 1) if not bits[n, 2 * s, 3] & LEAF]
    n, side = interior[-1]
    bits[n, 2 * side, 3] = n  # a node that names itself
    with pytest.raises(NativeError, match="names child"):
        thread_bvh(nodes, LIGHT_CENTER)


def test_threading_refuses_a_shared_child_and_a_chain_too_deep() -> None:
    nodes = build_bvh(thesis_scene(3).triangles()).nodes.copy()
    bits = nodes.view(np.uint32)
    interior = [(n, s) for n in range(len(nodes)) for s in (0, 1) if not bits[n, 2 * s, 3] & LEAF]
    (a, sa), (b, sb) = interior[0], interior[1]
    shared = nodes.copy()
    shared.view(np.uint32)[b, 2 * sb, 3] = bits[a, 2 * sa, 3]  # two slots name one node
    with pytest.raises(NativeError, match="not a later node of its own"):
        thread_bvh(shared, LIGHT_CENTER)
    # A chain of 100 nodes, each the left child of the one before: deeper than any walk's stack.
    chain = np.zeros((100, 4, 4), dtype=np.float32)
    cb = chain.view(np.uint32)
    chain[:, 0, :3], chain[:, 1, :3], chain[:, 2, :3], chain[:, 3, :3] = -1, 1, -1, 1
    cb[:, 0, 3] = np.arange(1, 101)
    cb[-1, 0, 3], cb[:, 1, 3] = LEAF, 1  # the last one's left child a leaf of one triangle
    cb[:, 2, 3], cb[:, 3, 3] = LEAF, 0  # every right child an empty leaf
    with pytest.raises(NativeError, match="deeper than"):
        thread_bvh(chain, LIGHT_CENTER)
