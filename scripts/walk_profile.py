"""Where the per-ray walks' box tests go: a host replay of the threaded any-hit walk
(glsl/common/bvh.glsl bvh_thread_walk) over the tree the device gets, for the device frame's own
shadow rays, split by the ray's outcome and its pixel's class.

The device counts only totals (Renderer.count_shadow). This replay walks every ray in float64 over
the same threaded entries (build_bvh and thread_bvh: the builder and threading the configuration
uses), with the rays the float64 mirror rebuilds from the device's G-buffer (frame_segments), and
a plain Moller-Trumbore test at the leaves in place of the watertight one, so a ray's outcome can
differ from the device's on the rare ray that grazes an edge: the totals are checked against the
device's count (walk box tests per ray) and printed side by side. For each ray it records
  - the box tests and triangle tests of its walk, which stops at its first blocker;
  - the box tests the same walk would take with no blocker (to the end of the tree);
  - for a blocked ray, the fewest boxes any walk must test to reach a blocking leaf (the boxes on
    the path from the root to the shallowest blocking leaf the ray enters);
and writes, per pixel class (lit: no ray blocked; penumbra; shadowed: every ray blocked) and
outcome, the share of rays and of box tests and the means. An unblocked ray's walk tests every box
whose parent it enters, in any order and with any early exit, so only another tree or cheaper
tests can make its walk cheaper.

    .venv/bin/python scripts/walk_profile.py --step 10 --res 640x480 --spp 3 --out results/walk-profile-step10.csv
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hybrid_vk.cli import resolution
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer, build_bvh, thread_bvh
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.references import mirror as ref
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import Scene, thesis_scene

LEAF = 0x80000000
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "pixel_class", "outcome", "rays",
           "ray_share", "box_test_share", "box_tests_per_ray", "triangle_tests_per_ray",
           "box_tests_unstopped_per_ray", "box_tests_lower_bound_per_ray", "device_walk_box_tests_per_ray",
           "replay_walk_box_tests_per_ray", "commit", "date"]  # fmt: skip


@dataclass(frozen=True)
class Tree:
    entries: npt.NDArray[np.float32]  # (E, 2, 4), layouts.hpp BvhThreadEntry
    bits: npt.NDArray[np.uint32]
    nodes: int
    base: int  # texel of entry 0
    end: int  # the texel past the root's subtree
    depth: I64  # (E,) boxes from the root's entry to this one, the root's 1
    triangles: F64  # (T, 3, 3) in the leaves' order


def threaded_tree(scene: Scene) -> Tree:
    light = scene.light
    tris = scene.triangles()[scene.enclosure_triangles :]
    bvh = build_bvh(tris, sah="light", light=(*light.center, light.radius))
    nodes, entries = thread_bvh(bvh.nodes, light.center)
    bits = entries.view(np.uint32)
    base = 4 * len(nodes)
    # Depth of each entry in depth-first order: an interior entry's subtree runs to its skip texel.
    depth = np.zeros(len(entries), dtype=np.int64)
    open_ends: list[int] = []
    for k in range(len(entries)):
        t = base + 2 * k
        while open_ends and t >= open_ends[-1]:
            open_ends.pop()
        depth[k] = len(open_ends) + 1
        if not bits[k, 0, 3] & LEAF:
            open_ends.append(int(bits[k, 0, 3]))
    end = int(bits[0, 0, 3]) if not bits[0, 0, 3] & LEAF else base + 2
    return Tree(entries, bits, len(nodes), base, end, depth, tris[bvh.order].astype(np.float64))


def segment_hits(o: F64, d: F64, tri: F64) -> npt.NDArray[np.bool_]:
    """Moller-Trumbore, per row: does o + t d, 0 < t < 1, cross triangle tri (R, 3, 3)?"""
    return np.isfinite(segment_t(o, d, tri))


def segment_t(o: F64, d: F64, tri: F64) -> F64:
    """Moller-Trumbore, per row: the t in (0, 1) where o + t d crosses triangle tri, else inf."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - tri[:, 0]
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("ij,ij->i", d, q) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
    crosses = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)
    return np.where(crosses, t, np.inf)


def replay(tree: Tree, o: F64, d: F64) -> dict[str, I64]:
    """Every ray's threaded walk to the end of the tree, recording where its first blocker stopped it."""
    n = len(o)
    with np.errstate(divide="ignore"):
        inv = 1.0 / np.where(np.abs(d) < 1e-30, np.copysign(1e-30, d), d)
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
        ol, il = o[live], inv[live]
        t0, t1 = (lo - ol) * il, (hi - ol) * il
        near = np.maximum(np.minimum(t0, t1).max(axis=1), 0.0)
        far = np.minimum(np.maximum(t0, t1).min(axis=1), 1.0)
        enter = near <= far
        refs = tree.bits[k, 0, 3].astype(np.int64)
        leaf = (refs & LEAF) != 0
        boxes[live] += 1
        at = np.flatnonzero(enter & leaf)
        if at.size:
            rays, first = live[at], refs[at] & ~LEAF
            count = tree.bits[k[at], 1, 3].astype(np.int64)
            unstopped = boxes_stopped[rays] < 0
            tri_tests[rays[unstopped]] += count[unstopped]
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
        "boxes_unstopped": boxes,
        "boxes_stopped": boxes_stopped,
        "triangle_tests": tri_tests,
        "lower": lower,
        "blocker": blocker,
        "nearest": nearest,
    }


CACHE_COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "cache", "blocker",
                 "candidates_per_ray_at_most", "blocked_rays_resolved", "box_tests_saved", "commit",
                 "date"]  # fmt: skip

# Occluder caches (Haines & Greenberg 1986): triangles tried before a ray walks, each a blocker another
# ray found. (dx, dy) neighbours whose blockers a ray may try, and whether their same or later samples
# count (known only where those rays ran first: the 3x3 case bounds what any order could give).
CACHES: dict[str, tuple[list[tuple[int, int]], bool]] = {
    "the pixel's earlier samples": ([(0, 0)], False),
    "the pixel's and its row neighbours' earlier samples": ([(0, 0), (-1, 0), (1, 0)], False),
    "every other ray of the 3x3 pixels": ([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], True),
}


def cache_rows(
    tree: Tree,
    *,
    surface: npt.NDArray[np.bool_],
    origins: F64,
    targets: F64,
    walked: npt.NDArray[np.bool_],
    boxes: I64,
    blockers: dict[str, I64],
) -> list[dict[str, object]]:
    """Per cache and kind of blocker: the share of blocked, walked rays that some candidate blocks
    and the share of all walk box tests those rays took. boxes, blockers: (P, spp), -1 for none."""
    height, width = surface.shape
    pix = np.flatnonzero(surface.reshape(-1))
    grid = np.full(height * width, -1, np.int64)
    grid[pix] = np.arange(len(pix))
    x, y = pix % width, pix // width
    spp = boxes.shape[1]
    total = boxes[walked].sum()
    rows: list[dict[str, object]] = []
    for kind, blk in blockers.items():
        blocked = walked & (blk >= 0)
        for name, (offsets, every_sample) in CACHES.items():
            resolved = np.zeros(blk.shape, dtype=bool)
            for sample in range(spp):
                d = targets[:, sample] - origins
                for dx, dy in offsets:
                    xx, yy = x + dx, y + dy
                    inside = (xx >= 0) & (xx < width) & (yy >= 0) & (yy < height)
                    g = np.where(inside, grid[np.clip(yy, 0, height - 1) * width + np.clip(xx, 0, width - 1)], -1)
                    for other in range(spp):
                        if ((dx, dy) == (0, 0) and other == sample) or (not every_sample and other >= sample):
                            continue
                        tri = np.where(g >= 0, blk[np.maximum(g, 0), other], -1)
                        todo = np.flatnonzero((tri >= 0) & blocked[:, sample] & ~resolved[:, sample])
                        hits = segment_hits(origins[todo], d[todo], tree.triangles[tri[todo]])
                        resolved[todo[hits], sample] = True
            tries = len(offsets) * spp - 1 if every_sample else len(offsets) * (spp - 1)
            rows.append({"cache": name, "blocker": kind, "candidates_per_ray_at_most": tries,
                         "blocked_rays_resolved": float(resolved.sum() / max(blocked.sum(), 1)),
                         "box_tests_saved": float(boxes[resolved].sum() / total)})  # fmt: skip
    return rows


ORDER_COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "rays", "swapped_nodes",
                 "interior_nodes", "box_tests_current_order_train", "box_tests_best_order_train",
                 "box_tests_current_order_held_out", "box_tests_best_order_held_out", "commit",
                 "date"]  # fmt: skip


class FixedOrder:
    """The best fixed child order of the threaded walk for a set of rays, exact for them. A walk's
    box tests below an entry k that a ray tests are W(k) = 1 where the ray misses k or k is a leaf,
    else 1 + W(first) + W(second) unless the first child blocked it. Whether a subtree blocks a ray
    does not depend on any order, and a node's order changes no W below it, so choosing at each node
    the order with the fewer tests in total, bottom-up, gives the fewest for the whole tree."""

    def __init__(self, tree: Tree, o: F64, d: F64) -> None:
        self.tree, self.o, self.d = tree, o, d
        self.inv = 1.0 / np.where(np.abs(d) < 1e-30, np.copysign(1e-30, d), d)
        self.lo = tree.entries[:, 0, :3].astype(np.float64)
        self.hi = tree.entries[:, 1, :3].astype(np.float64)
        self.swapped: dict[int, bool] = {}

    def children(self, k: int) -> tuple[int, int]:
        first = k + 1
        ref1 = int(self.tree.bits[first, 0, 3])
        second = self.tree.base + 2 * (first + 1) if ref1 & LEAF else ref1
        return first, (second - self.tree.base) // 2

    def walk(self, k: int, rays: I64, mode: str) -> tuple[I64, npt.NDArray[np.bool_]]:
        """(W, blocked) of `rays`, which test entry k. mode: 'current' (the threading's order),
        'best' (choose and keep each node's order) or 'kept' (the orders 'best' chose)."""
        tests, blocked = np.ones(len(rays), np.int64), np.zeros(len(rays), dtype=bool)
        ol, il = self.o[rays], self.inv[rays]
        t0, t1 = (self.lo[k] - ol) * il, (self.hi[k] - ol) * il
        near = np.maximum(np.minimum(t0, t1).max(axis=1), 0.0)
        entered = np.flatnonzero(near <= np.minimum(np.maximum(t0, t1).min(axis=1), 1.0))
        if not entered.size:
            return tests, blocked
        inside = rays[entered]
        ref_k = int(self.tree.bits[k, 0, 3])
        if ref_k & LEAF:
            first, count = ref_k & ~LEAF, int(self.tree.bits[k, 1, 3])
            hit = np.zeros(len(inside), dtype=bool)
            for j in range(count):
                tri = np.broadcast_to(self.tree.triangles[first + j], (len(inside), 3, 3))
                hit |= segment_hits(self.o[inside], self.d[inside], tri)
            blocked[entered] = hit
            return tests, blocked
        a, b = self.children(k)
        wa, ba = self.walk(a, inside, mode)
        wb, bb = self.walk(b, inside, mode)
        as_is, swapped = wa + np.where(ba, 0, wb), wb + np.where(bb, 0, wa)
        if mode == "best":
            self.swapped[k] = bool(swapped.sum() < as_is.sum())
        swap = mode != "current" and self.swapped.get(k, False)
        tests[entered] += swapped if swap else as_is
        blocked[entered] = ba | bb
        return tests, blocked


def order_row(tree: Tree, o: F64, d: F64, rays: int) -> dict[str, object]:
    """Box tests a ray with the threading's order and with the best fixed order for `rays` rays
    drawn at random (train), and both for as many others (held out). The walk recurses once a
    level: the builder keeps the tree within HVK_BVH_STACK levels."""
    pick = np.random.default_rng(1).permutation(len(o))
    train, held_out = pick[:rays], pick[rays : 2 * rays]
    best = FixedOrder(tree, o, d)
    row: dict[str, object] = {"rays": len(train)}
    for name, sample in (("train", train), ("held_out", held_out)):
        row[f"box_tests_current_order_{name}"] = float(best.walk(0, sample, "current")[0].mean())
        row[f"box_tests_best_order_{name}"] = float(
            best.walk(0, sample, "best" if name == "train" else "kept")[0].mean()
        )
    row["swapped_nodes"], row["interior_nodes"] = sum(best.swapped.values()), len(best.swapped)
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--step", type=int, default=10)
    p.add_argument("--res", type=resolution, default=(640, 480))
    p.add_argument("--spp", type=int, default=3)
    p.add_argument("--light", type=float, nargs=3, help="the light's centre (default the scene's)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--cache-out", type=Path, help="also the occluder caches' hit rates, as CSV")
    p.add_argument("--order-out", type=Path, help="also the best fixed child order's box tests, as CSV")
    p.add_argument("--order-rays", type=int, default=60000, help="rays it is chosen for, and as many held out")
    args = p.parse_args(argv)
    width, height = args.res
    scene = thesis_scene(args.step)
    if args.light:
        scene = replace(scene, light=replace(scene.light, center=tuple(args.light)))
    with Renderer() as r:
        device, driver = r.device.name, r.device.driver
        upload(r, scene)
        cfg = frame_config(scene, width, height, spp=args.spp, accel="bvh", traversal="ray")
        r.configure(cfg)
        r.render(1)
        position, normal = r.read_gbuffer()
        factor = r.read_shadow()
        counts = r.count_shadow()
        stats = r.scene_stats()
    surface, origins, targets, behind = ref.frame_segments(cfg, position, normal, max_coordinate=scene.max_coordinate())
    o = np.repeat(origins, cfg.spp, axis=0)
    d = (targets - origins[:, None, :]).reshape(-1, 3)
    cast = ~behind.reshape(-1)  # a ray behind its receiver is blocked without a walk
    # rays_cast counts a pixel's rays behind its receiver too, which walk nothing.
    device_per_ray = counts.walk_box_tests / max(int(cast.sum()), 1)
    tree = threaded_tree(scene)
    print(f"replaying {int(cast.sum())} rays over {len(tree.entries)} entries", file=sys.stderr)
    walk = replay(tree, o[cast], d[cast])
    blocked = np.ones(len(o), dtype=bool)
    blocked[cast] = walk["boxes_stopped"] >= 0
    per_pixel = blocked.reshape(-1, cfg.spp).sum(axis=1)
    differ = int((np.rint(factor[surface] * cfg.spp) != per_pixel).sum())
    print(
        f"tree: {stats.bvh_nodes} nodes on the device, {tree.nodes} here; pixels whose blocked count the "
        f"replay does not match: {differ} of {len(per_pixel)}",
        file=sys.stderr,
    )
    pixel_class = np.where(per_pixel == 0, "lit", np.where(per_pixel == cfg.spp, "shadowed", "penumbra"))
    ray_class = np.repeat(pixel_class, cfg.spp)[cast]
    outcome = np.where(walk["boxes_stopped"] >= 0, "blocked", "unblocked")
    boxes = np.where(walk["boxes_stopped"] >= 0, walk["boxes_stopped"], walk["boxes_unstopped"])
    replay_per_ray = float(boxes.mean())
    print(
        f"walk box tests per ray: device {device_per_ray:.3f}, replay {replay_per_ray:.3f} (totals "
        f"{counts.walk_box_tests} and {int(boxes.sum())})",
        file=sys.stderr,
    )
    rows: list[dict[str, object]] = []
    for cls in ("lit", "penumbra", "shadowed", "all"):
        for out in ("unblocked", "blocked", "all"):
            m = np.ones(len(boxes), dtype=bool)
            if cls != "all":
                m &= ray_class == cls
            if out != "all":
                m &= outcome == out
            if not m.any():
                continue
            low = walk["lower"][m]
            rows.append({
                "pixel_class": cls, "outcome": out, "rays": int(m.sum()), "ray_share": float(m.mean()),
                "box_test_share": float(boxes[m].sum() / boxes.sum()), "box_tests_per_ray": float(boxes[m].mean()),
                "triangle_tests_per_ray": float(walk["triangle_tests"][m].mean()),
                "box_tests_unstopped_per_ray": float(walk["boxes_unstopped"][m].mean()),
                "box_tests_lower_bound_per_ray": float(np.where(low >= 0, low, boxes[m]).mean()),
            })  # fmt: skip
    common = {"device": device, "driver": driver, "width": width, "height": height, "step": args.step,
              "spp": cfg.spp, "light": " ".join(f"{c:g}" for c in scene.light.center),
              "device_walk_box_tests_per_ray": device_per_ray, "replay_walk_box_tests_per_ray": replay_per_ray,
              "commit": source_commit(), "date": utc_now()}  # fmt: skip
    write_csv([{**common, **row} for row in rows], args.out, COLUMNS)
    if args.cache_out is not None:
        per_ray = np.zeros(len(o), np.int64)
        per_ray[cast] = boxes
        walked = cast.reshape(-1, cfg.spp)
        blockers: dict[str, I64] = {}
        for kind, key in (("found first", "blocker"), ("nearest the origin", "nearest")):
            b = np.full(len(o), -1, np.int64)
            b[cast] = walk[key]
            blockers[kind] = b.reshape(-1, cfg.spp)
        caches = cache_rows(tree, surface=surface, origins=origins, targets=targets, walked=walked,
                            boxes=per_ray.reshape(-1, cfg.spp), blockers=blockers)  # fmt: skip
        write_csv([{**common, **row} for row in caches], args.cache_out, CACHE_COLUMNS)
        for row in caches:
            print(
                f"{row['cache']}, blockers {row['blocker']}: {row['blocked_rays_resolved']:.3f} of blocked "
                f"rays resolved, {row['box_tests_saved']:.3f} of box tests saved",
                file=sys.stderr,
            )
    if args.order_out is not None:
        order = order_row(tree, o[cast], d[cast], args.order_rays)
        write_csv([{**common, **order}], args.order_out, ORDER_COLUMNS)
        print(f"box tests a ray, the threading's order against the best fixed order for {order['rays']} rays: "
              f"{order['box_tests_current_order_train']:.2f} / {order['box_tests_best_order_train']:.2f} on them, "
              f"{order['box_tests_current_order_held_out']:.2f} / {order['box_tests_best_order_held_out']:.2f} on "
              f"as many others ({order['swapped_nodes']} of {order['interior_nodes']} nodes swapped)",
              file=sys.stderr)  # fmt: skip
    for row in rows:
        print(f"{row['pixel_class']:>9} {row['outcome']:>9}: rays {row['ray_share']:.3f}, box tests "
              f"{row['box_test_share']:.3f}, {row['box_tests_per_ray']:.1f} a ray (to the end "
              f"{row['box_tests_unstopped_per_ray']:.1f}, at least {row['box_tests_lower_bound_per_ray']:.1f}), "
              f"{row['triangle_tests_per_ray']:.2f} triangles")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
