"""A float64 replay of the threaded any-hit walk (glsl/common/bvh.glsl bvh_thread_walk) over the
threaded entries a configuration makes (build_bvh, thread_bvh): for each ray, the box tests to its
first blocker and to the end of the tree, its triangle tests, the blockers it meets, and the fewest
boxes any walk must test to reach a blocking leaf. The slab test is the shader's, in float64 and
without its outward scaling of the far distances; the leaves use a plain Moller-Trumbore test in
place of the watertight one. So a ray that grazes a box or an edge may be counted differently from
the device; the counting pass's box and triangle tests have agreed with it to 5e-5 in every run
measured (tests/device/test_walk_replay.py, scripts/walk_profile.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..constants import value
from ..native import FrameConfig, Renderer, build_bvh, thread_bvh
from ..scene import Scene
from .mirror import frame_segments, mt_distance

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Tree:
    """The threaded entries as the device reads them, with each entry's depth and the triangles."""

    entries: npt.NDArray[np.float32]  # (E, 2, 4), layouts.hpp BvhThreadEntry
    bits: npt.NDArray[np.uint32]
    nodes: int
    base: int  # texel of entry 0
    end: int  # the texel past the root's subtree
    depth: I64  # (E,) boxes from the root's entry to this one, the root's 1
    triangles: F64  # (T, 3, 3) in the leaves' order


PLANE_MARGIN = 1e-4  # native/light_backfaces.cpp kPlaneMargin, of the coordinates' magnitude


def light_facing(triangles: npt.NDArray[np.float32], center: tuple[float, float, float], radius: float) -> Bool:
    """(T,): the triangles the light-backface skip keeps (native/light_backfaces.cpp
    light_facing_triangles, restated): all but the faces whose plane the light ball lies wholly
    behind, by the same margin; a degenerate triangle is kept."""
    t = triangles.astype(np.float64)
    c = np.asarray(center, dtype=np.float64)
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    length = np.linalg.norm(n, axis=1)
    margin = PLANE_MARGIN * (radius + np.abs(c).max() + np.abs(t[:, 0]).max(axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        side = ((c - t[:, 0]) * n).sum(axis=1) / length
    kept: Bool = ~((length > 0) & (side < -(radius + margin)))
    return kept


def threaded_tree(scene: Scene, light_backfaces: bool = True) -> Tree:
    """The tree a configuration of `scene` walks with the default choices (bvh_sah = light, and
    with `light_backfaces` the light-backface skip, which the caller knows to apply: closed meshes,
    the light clear of them, the watertight test and the raster pass)."""
    light = scene.light
    tris = scene.triangles()[scene.enclosure_triangles :]
    if light_backfaces:
        tris = tris[light_facing(tris, light.center, light.radius)]
    bvh = build_bvh(tris, sah="light", light=(*light.center, light.radius))
    return tree_of_nodes(bvh.nodes, tris[bvh.order].astype(np.float64), light.center)


def tree_of_nodes(nodes: npt.NDArray[np.float32], triangles: F64, light: tuple[float, float, float]) -> Tree:
    """The Tree of built nodes (N, 4, 4) in the BvhNode layout, threaded for the light as a
    configuration threads them; `triangles` (T, 3, 3) in the leaves' order."""
    leaf_bit = value("HVK_BVH_LEAF_BIT")
    threaded, entries = thread_bvh(nodes, light)
    bits = entries.view(np.uint32)
    base = 4 * len(threaded)
    # Depth of each entry in depth-first order: an interior entry's subtree runs to its skip texel.
    depth = np.zeros(len(entries), dtype=np.int64)
    open_ends: list[int] = []
    for k in range(len(entries)):
        t = base + 2 * k
        while open_ends and t >= open_ends[-1]:
            open_ends.pop()
        depth[k] = len(open_ends) + 1
        if not bits[k, 0, 3] & leaf_bit:
            open_ends.append(int(bits[k, 0, 3]))
    end = int(bits[0, 0, 3]) if not bits[0, 0, 3] & leaf_bit else base + 2
    return Tree(entries, bits, len(threaded), base, end, depth, triangles)


@dataclass(frozen=True)
class FrameRays:
    """A device frame's shadow segments o + t d, 0 < t < 1, one row per surface pixel and sample,
    rebuilt by the float64 mirror from the frame's G-buffer (frame_segments)."""

    surface: Bool  # (H, W)
    origins: F64  # (P, 3)
    targets: F64  # (P, S, 3)
    o: F64  # (P S, 3)
    d: F64  # (P S, 3)
    cast: Bool  # (P S,): walked; a light point behind its receiver is blocked without a walk

    def blocked_counts(self, stopped: Bool) -> I64:
        """(P,) each pixel's blocked rays, as the device counts them, from whether each cast ray's
        walk stopped at a blocker."""
        blocked = np.ones(len(self.o), dtype=bool)
        blocked[self.cast] = stopped
        counts: I64 = blocked.reshape(len(self.origins), -1).sum(axis=1)
        return counts

    def per_ray_image(self, per_cast: I64) -> I64:
        """(H, W, S) a value of each cast ray (per_cast, in the order of o[cast]) at its pixel and
        sample, 0 for the rays not cast and the pixels without a surface."""
        per_ray = np.zeros(len(self.o), np.int64)
        per_ray[self.cast] = per_cast
        image = np.zeros((*self.surface.shape, len(self.o) // len(self.origins)), np.int64)
        image[self.surface] = per_ray.reshape(len(self.origins), -1)
        return image


def dispatch_order(image: I64) -> I64:
    """(N, S) the pixels of an (H, W, S) image in the shadow pass's invocation order: its workgroups
    are tiles of HVK_LOCAL_SIZE squared pixels, x fastest within a tile, so a subgroup of n lanes
    takes n consecutive pixels of this order. The image is padded to whole tiles with pixels that
    cast nothing; the order of the tiles themselves is left as it is in the image."""
    tile = value("HVK_LOCAL_SIZE")
    h, w, spp = image.shape
    padded = np.pad(image, ((0, -h % tile), (0, -w % tile), (0, 0)))
    tiles = padded.reshape(padded.shape[0] // tile, tile, padded.shape[1] // tile, tile, spp).transpose(0, 2, 1, 3, 4)
    ordered: I64 = tiles.reshape(-1, spp)
    return ordered


def dealt(items: I64, lanes: int) -> I64:
    """items (N, ...) dealt to subgroups in order: (ceil(N / lanes), lanes, ...), the last one
    padded with lanes that walk nothing."""
    pad = np.zeros((-len(items) % lanes, *items.shape[1:]), np.int64)
    groups: I64 = np.concatenate([items, pad]).reshape(-1, lanes, *items.shape[1:])
    return groups


def lane_slots(items: I64, lanes: int) -> int:
    """The lane-slots walks take with items dealt to subgroups in order: pixels (N, S), a walk a
    sample, or rays (N,), a walk each; each walk a subgroup runs lasts as long as its slowest lane's.
    items: box tests, 0 where nothing walks."""
    return lanes * int(dealt(items, lanes).max(axis=1).sum())


def walk_slots(boxes: I64, lanes: int) -> int:
    """The lane-slots the shadow pass's per-ray walks take (the counting pass's walk_slots): each
    lane casts its pixel's samples in turn, and at each sample the subgroup walks until its slowest
    lane is done. boxes: (H, W, S) each ray's box tests, 0 where a ray does not walk."""
    return lane_slots(dispatch_order(boxes), lanes)


def frame_rays(cfg: FrameConfig, scene: Scene, position: npt.ArrayLike, normal: npt.ArrayLike) -> FrameRays:
    surface, origins, targets, behind = frame_segments(cfg, position, normal, max_coordinate=scene.max_coordinate())
    o = np.repeat(origins, cfg.spp, axis=0)
    d = (targets - origins[:, None, :]).reshape(-1, 3)
    return FrameRays(surface, origins, targets, o, d, ~behind.reshape(-1))


def rendered_rays(renderer: Renderer, scene: Scene, cfg: FrameConfig) -> FrameRays:
    """One frame of cfg on the renderer (the scene uploaded), and the frame's shadow segments
    rebuilt from its G-buffer. The renderer stays configured, so the frame's shadow factor and its
    counting pass can be read after."""
    renderer.configure(cfg)
    renderer.render(1)
    position, normal = renderer.read_gbuffer()
    return frame_rays(cfg, scene, position, normal)


def slab_inverse(d: F64) -> F64:
    """1 / d, a zero component replaced by a tiny one of its sign (bvh.glsl slab_inverse)."""
    return 1.0 / np.where(np.abs(d) < 1e-30, np.copysign(1e-30, d), d)


def enters(lo: F64, hi: F64, o: F64, inv_d: F64) -> Bool:
    """Per row: does the segment o + t d, t in [0, 1], meet the box [lo, hi] (bvh.glsl box_entry,
    in float64, without its outward scaling of the far distances)? xyz on the last axis; the other
    axes broadcast (rays (R, 1, 3) against boxes (K, 3) give (R, K))."""
    t0, t1 = (lo - o) * inv_d, (hi - o) * inv_d
    near = np.maximum(np.minimum(t0, t1).max(axis=-1), 0.0)
    entered: Bool = near <= np.minimum(np.maximum(t0, t1).min(axis=-1), 1.0)
    return entered


def segment_hits(o: F64, d: F64, tri: F64) -> npt.NDArray[np.bool_]:
    """Moller-Trumbore, per row: does o + t d, 0 < t < 1, cross triangle tri (R, 3, 3)?"""
    return np.isfinite(segment_t(o, d, tri))


def segment_t(o: F64, d: F64, tri: F64) -> F64:
    """Moller-Trumbore, per row (the mirror's test, mt_distance): the t in (0, 1) where o + t d
    crosses triangle tri, else inf."""
    t = mt_distance(o, d, tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    with np.errstate(invalid="ignore"):
        crosses = (t > 0) & (t < 1)  # NaN (rejected) compares false
    return np.where(crosses, t, np.inf)


def replay(tree: Tree, o: F64, d: F64) -> dict[str, I64]:
    """Every ray's threaded walk to the end of the tree, recording where its first blocker stopped it.
    Rays o + t d, 0 < t < 1 (a shadow segment); per ray: boxes (box tests of the walk, which stops
    at the first blocker), boxes_unstopped (box tests to the end),
    boxes_stopped (to the first blocker, -1 if none), triangle_tests (to the first blocker), lower
    (the depth of the shallowest blocking leaf it enters, -1 if none), blocker (the triangle that
    stopped it) and nearest (the blocker nearest its origin), triangles in the leaves' order."""
    leaf_bit = value("HVK_BVH_LEAF_BIT")
    n = len(o)
    inv = slab_inverse(d)
    t = np.full(n, tree.base, dtype=np.int64)
    boxes, boxes_stopped = np.zeros(n, np.int64), np.full(n, -1, np.int64)
    tri_tests = np.zeros(n, np.int64)
    lower = np.full(n, -1, np.int64)
    blocker = np.full(n, -1, np.int64)  # the triangle that stopped the walk
    nearest, nearest_t = np.full(n, -1, np.int64), np.full(n, np.inf)  # the blocker nearest the origin
    live = np.arange(n)
    while live.size:
        k = (t[live] - tree.base) // 2
        lo, hi = tree.entries[k, 0, :3].astype(np.float64), tree.entries[k, 1, :3].astype(np.float64)
        enter = enters(lo, hi, o[live], inv[live])
        refs = tree.bits[k, 0, 3].astype(np.int64)
        leaf = (refs & leaf_bit) != 0
        boxes[live] += 1
        at = np.flatnonzero(enter & leaf)
        if at.size:
            rays, first = live[at], refs[at] & ~leaf_bit
            count = tree.bits[k[at], 1, 3].astype(np.int64)
            unstopped = boxes_stopped[rays] < 0
            hit = np.zeros(at.size, dtype=bool)
            hit_tri = np.full(at.size, -1, np.int64)
            for j in range(int(count.max())):
                idx = np.flatnonzero(j < count)
                t_hit = segment_t(o[rays[idx]], d[rays[idx]], tree.triangles[first[idx] + j])
                closer = t_hit < nearest_t[rays[idx]]
                nearest_t[rays[idx[closer]]] = t_hit[closer]
                nearest[rays[idx[closer]]] = first[idx[closer]] + j
                h = np.isfinite(t_hit) & ~hit[idx]
                hit[idx[h]] = True
                hit_tri[idx[h]] = first[idx[h]] + j
            # The device's leaf loop stops at its first hit: the triangles up to it are tested.
            tested = np.where(hit, hit_tri - first + 1, count)
            tri_tests[rays[unstopped]] += tested[unstopped]
            hit_rays = rays[hit]
            new_stop = boxes_stopped[hit_rays] < 0
            first_stop = hit_rays[new_stop]
            boxes_stopped[first_stop] = boxes[first_stop]
            blocker[first_stop] = hit_tri[hit][new_stop]
            depth = tree.depth[k[at]][hit]
            lower[hit_rays] = np.where(lower[hit_rays] < 0, depth, np.minimum(lower[hit_rays], depth))
        t[live] = np.where(enter | leaf, t[live] + 2, refs)
        live = live[t[live] < tree.end]
    return {
        "boxes": np.where(boxes_stopped >= 0, boxes_stopped, boxes),  # the walk's, as the device runs it
        "boxes_unstopped": boxes,
        "boxes_stopped": boxes_stopped,
        "triangle_tests": tri_tests,
        "lower": lower,
        "blocker": blocker,
        "nearest": nearest,
    }
