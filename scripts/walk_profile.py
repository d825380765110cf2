"""Where the per-ray walks' box tests go: the device frame's own shadow rays (the float64 mirror
rebuilds them from its G-buffer, frame_segments) replayed on the host through the threaded walk
(hybrid_vk/references/walk.py), split by the ray's outcome and its pixel's class (lit: no ray
blocked; penumbra; shadowed: every ray blocked). The replay's totals are printed beside the
device's count. Per class and outcome: the share of rays and of box tests, the box tests a ray to
its first blocker, to the end of the tree, and the fewest any walk could take (the path to the
shallowest blocking leaf). An unblocked ray's walk tests every box whose parent it enters, in any
order and with any early exit, so only another tree or cheaper tests can make it cheaper.
--cache-out: how many blocked rays occluder caches of other rays' blockers would answer.
--order-out: a fixed child order fitted to a sample of the rays, and what it does on others.
--lanes-out: the walks' SIMD use had their rays been dealt to a subgroup's lanes in other ways.

    .venv/bin/python scripts/walk_profile.py --step 10 --res 640x480 --spp 3 --out results/walk-profile-step10.csv
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hybrid_vk.cli import resolution
from hybrid_vk.constants import value
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.references.walk import (
    F64,
    I64,
    Tree,
    dispatch_order,
    enters,
    lane_slots,
    rendered_rays,
    replay,
    segment_hits,
    slab_inverse,
    threaded_tree,
    walk_slots,
)
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import thesis_scene

COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "pixel_class", "outcome", "rays",
           "ray_share", "box_test_share", "box_tests_per_ray", "triangle_tests_per_ray",
           "box_tests_unstopped_per_ray", "box_tests_lower_bound_per_ray", "device_walk_box_tests_per_ray",
           "replay_walk_box_tests_per_ray", "commit", "date"]  # fmt: skip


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


LANES_COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "grouping", "key_known",
                 "lane_use", "vector_steps_vs_shadow_pass", "device_walk_lane_use", "commit", "date"]  # fmt: skip


def lane_rows(boxes: I64, lanes: int) -> list[dict[str, object]]:
    """The SIMD use of the frame's walks (box tests over lane-slots), had their rays been dealt to
    the `lanes` lanes of a subgroup in other ways. boxes: (H, W, S) each ray's box tests, 0 for a ray
    that does not walk. A subgroup waits for its slowest lane at every walk it runs together (the
    shadow pass loops over a pixel's samples, walk_slots), or once for its slowest lane's whole
    stream. key_known: what an order needs to know, and when."""
    tile = value("HVK_LOCAL_SIZE") ** 2
    if tile % lanes:
        raise ValueError(f"a tile of {tile} pixels is not whole subgroups of {lanes}")
    pixels = dispatch_order(boxes)
    total = int(pixels.sum())
    tiles = pixels.reshape(-1, tile, pixels.shape[1])
    tile_order = np.argsort(-tiles.sum(axis=2), axis=1, kind="stable")
    tiles_by_cost = np.take_along_axis(tiles, tile_order[:, :, None], axis=1).reshape(pixels.shape)
    by_cost = pixels[np.argsort(-pixels.sum(axis=1), kind="stable")]
    walked = pixels[pixels > 0]
    ways: list[tuple[str, str, int]] = [
        ("neighbouring pixels of a row, a walk per sample (the shadow pass)", "before the frame",
         walk_slots(boxes, lanes)),
        ("neighbouring pixels of a row, each lane's samples in one stream", "before the frame",
         lane_slots(pixels.sum(axis=1), lanes)),
        ("every walking ray, compacted in pixel order", "before the walks (a compaction pass)",
         lane_slots(walked, lanes)),
        ("pixels ordered by their box tests, within each tile", "the previous frame (a static view)",
         lane_slots(tiles_by_cost, lanes)),
        ("pixels ordered by their box tests, the whole frame", "the previous frame (a static view)",
         lane_slots(by_cost, lanes)),
        ("rays ordered by their box tests, within each tile", "only after the walks (a bound)",
         sum(lane_slots(np.sort(t.reshape(-1))[::-1], lanes) for t in tiles)),
        ("rays ordered by their box tests, the whole frame", "only after the walks (a bound)",
         lane_slots(np.sort(walked)[::-1], lanes)),
    ]  # fmt: skip
    base = ways[0][2]
    return [
        {"grouping": name, "key_known": known, "lane_use": total / max(taken, 1),
         "vector_steps_vs_shadow_pass": taken / max(base, 1)}
        for name, known, taken in ways
    ]  # fmt: skip


ORDER_COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "rays", "swapped_nodes",
                 "interior_nodes", "box_tests_current_order_train", "box_tests_fitted_order_train",
                 "box_tests_current_order_held_out", "box_tests_fitted_order_held_out", "commit",
                 "date"]  # fmt: skip


class FittedOrder:
    """A fixed child order of the threaded walk fitted to a set of rays, node by node, bottom-up. A
    walk's box tests below an entry k that a ray tests are W(k) = 1 where the ray misses k or k is a
    leaf, else 1 + W(first) + W(second) unless the first child blocked it; whether a subtree blocks a
    ray depends on no order. Each node takes the order with the fewer tests in total for the rays
    that enter it, given the orders fitted below. (Not the best of all fixed orders: a node's second
    child is tested only by the rays its first did not block, so the orders below were fitted to
    more rays than some of them meet.)"""

    def __init__(self, tree: Tree, o: F64, d: F64) -> None:
        self.tree, self.o, self.d = tree, o, d
        self.inv = slab_inverse(d)
        self.lo = tree.entries[:, 0, :3].astype(np.float64)
        self.hi = tree.entries[:, 1, :3].astype(np.float64)
        self.swapped: dict[int, bool] = {}
        self.leaf_bit = value("HVK_BVH_LEAF_BIT")

    def children(self, k: int) -> tuple[int, int]:
        first = k + 1
        ref1 = int(self.tree.bits[first, 0, 3])
        second = self.tree.base + 2 * (first + 1) if ref1 & self.leaf_bit else ref1
        return first, (second - self.tree.base) // 2

    def walk(self, k: int, rays: I64, mode: str) -> tuple[I64, npt.NDArray[np.bool_]]:
        """(W, blocked) of `rays`, which test entry k. mode: 'current' (the threading's order),
        'fit' (choose and keep each node's order) or 'kept' (the orders 'fit' chose)."""
        tests, blocked = np.ones(len(rays), np.int64), np.zeros(len(rays), dtype=bool)
        entered = np.flatnonzero(enters(self.lo[k], self.hi[k], self.o[rays], self.inv[rays]))
        if not entered.size:
            return tests, blocked
        inside = rays[entered]
        ref_k = int(self.tree.bits[k, 0, 3])
        if ref_k & self.leaf_bit:
            first, count = ref_k & ~self.leaf_bit, int(self.tree.bits[k, 1, 3])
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
        if mode == "fit":
            self.swapped[k] = bool(swapped.sum() < as_is.sum())
        swap = mode != "current" and self.swapped.get(k, False)
        tests[entered] += swapped if swap else as_is
        blocked[entered] = ba | bb
        return tests, blocked


def order_row(tree: Tree, o: F64, d: F64, rays: int) -> dict[str, object]:
    """Box tests a ray with the threading's order and with the order fitted to `rays` rays
    drawn at random (train), and both for as many others (held out). The walk recurses once a
    level: the builder keeps the tree within HVK_BVH_STACK levels."""
    pick = np.random.default_rng(1).permutation(len(o))
    train, held_out = pick[:rays], pick[rays : 2 * rays]
    fitted = FittedOrder(tree, o, d)
    row: dict[str, object] = {"rays": len(train)}
    for name, sample in (("train", train), ("held_out", held_out)):
        row[f"box_tests_current_order_{name}"] = float(fitted.walk(0, sample, "current")[0].mean())
        row[f"box_tests_fitted_order_{name}"] = float(
            fitted.walk(0, sample, "fit" if name == "train" else "kept")[0].mean()
        )
    row["swapped_nodes"], row["interior_nodes"] = sum(fitted.swapped.values()), len(fitted.swapped)
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--step", type=int, default=10)
    p.add_argument("--res", type=resolution, default=(640, 480))
    p.add_argument("--spp", type=int, default=3)
    p.add_argument("--light", type=float, nargs=3, help="the light's centre (default the scene's)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--cache-out", type=Path, help="also the occluder caches' hit rates, as CSV")
    p.add_argument("--order-out", type=Path, help="also the box tests of a child order fitted to the rays, as CSV")
    p.add_argument("--lanes-out", type=Path, help="also the walks' SIMD use under other ways to deal rays to lanes")
    p.add_argument("--order-rays", type=int, default=60000, help="rays it is chosen for, and as many held out")
    args = p.parse_args(argv)
    width, height = args.res
    scene = thesis_scene(args.step)
    if args.light:
        scene = replace(scene, light=replace(scene.light, center=tuple(args.light)))
    with Renderer() as r:
        device, driver, subgroup = r.device.name, r.device.driver, r.device.subgroup_size
        upload(r, scene)
        cfg = frame_config(scene, width, height, spp=args.spp, accel="bvh", traversal="ray")
        rays = rendered_rays(r, scene, cfg)
        factor = r.read_shadow()
        counts = r.count_shadow()
        stats = r.scene_stats()
    surface, origins, targets, o, d, cast = rays.surface, rays.origins, rays.targets, rays.o, rays.d, rays.cast
    # rays_cast counts a pixel's rays behind its receiver too, which walk nothing.
    device_per_ray = counts.walk_box_tests / max(int(cast.sum()), 1)
    tree = threaded_tree(scene)
    print(f"replaying {int(cast.sum())} rays over {len(tree.entries)} entries", file=sys.stderr)
    walk = replay(tree, o[cast], d[cast])
    per_pixel = rays.blocked_counts(walk["boxes_stopped"] >= 0)
    differ = int((np.rint(factor[surface] * cfg.spp) != per_pixel).sum())
    print(
        f"tree: {stats.bvh_nodes} nodes on the device, {tree.nodes} here; pixels whose blocked count the "
        f"replay does not match: {differ} of {len(per_pixel)}",
        file=sys.stderr,
    )
    pixel_class = np.where(per_pixel == 0, "lit", np.where(per_pixel == cfg.spp, "shadowed", "penumbra"))
    ray_class = np.repeat(pixel_class, cfg.spp)[cast]
    outcome = np.where(walk["boxes_stopped"] >= 0, "blocked", "unblocked")
    boxes = walk["boxes"]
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
        print(f"box tests a ray, the threading's order against one fitted to {order['rays']} rays: "
              f"{order['box_tests_current_order_train']:.2f} / {order['box_tests_fitted_order_train']:.2f} on them, "
              f"{order['box_tests_current_order_held_out']:.2f} / {order['box_tests_fitted_order_held_out']:.2f} on "
              f"as many others ({order['swapped_nodes']} of {order['interior_nodes']} nodes swapped)",
              file=sys.stderr)  # fmt: skip
    if args.lanes_out is not None:
        lanes = lane_rows(rays.per_ray_image(boxes), subgroup)
        write_csv([{**common, **row, "device_walk_lane_use": counts.walk_lane_use} for row in lanes], args.lanes_out,
                  LANES_COLUMNS)  # fmt: skip
        print(f"walk SIMD use on the device {counts.walk_lane_use:.3f}; dealt to lanes", file=sys.stderr)
        for row in lanes:
            print(f"  {row['grouping']} (known {row['key_known']}): {row['lane_use']:.3f}, vector steps "
                  f"{row['vector_steps_vs_shadow_pass']:.3f}", file=sys.stderr)  # fmt: skip
    for row in rows:
        print(f"{row['pixel_class']:>9} {row['outcome']:>9}: rays {row['ray_share']:.3f}, box tests "
              f"{row['box_test_share']:.3f}, {row['box_tests_per_ray']:.1f} a ray (to the end "
              f"{row['box_tests_unstopped_per_ray']:.1f}, at least {row['box_tests_lower_bound_per_ray']:.1f}), "
              f"{row['triangle_tests_per_ray']:.2f} triangles")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
