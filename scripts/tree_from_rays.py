"""Would another tree give the walks fewer box tests? A binned-SAH builder on the host whose split
weights come from shadow rays (Bittner & Havran 2009's ray distribution heuristic: a child's
chance to be entered is the share of its parent's sample rays that enter it, blended with the
light-solid-angle measure of native/bvh.cpp where a node holds few of them), threaded by the
library and replayed (hybrid_vk/references/walk.py) on rays it was not built from: other rays of the
same frame, and the rays of another camera's frame. The library's own tree and the same host
builder with the light measure alone are the controls, all over the faces the light-backface skip
keeps. Box tests only: nothing here runs on the device but the frames whose G-buffers give the rays.

Sample rays, per tree: "the frame's rays" (a sample of the frame's own), "rays from the lit
surfaces" (points drawn by area on every triangle of the scene that faces the light, each to a
random point of the light ball: rays that do not depend on the view).

    .venv/bin/python scripts/tree_from_rays.py --step 10 --out results/tree-from-rays-step10.csv
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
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
    enters,
    light_facing,
    rendered_rays,
    replay,
    slab_inverse,
    threaded_tree,
    tree_of_nodes,
)
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import Camera, Scene, thesis_scene

BINS = 16  # native/bvh.cpp kBins
MAX_LEAF = 8  # native/bvh.hpp kBvhMaxLeaf
TRAVERSAL_COST = 2.0  # native/bvh.hpp kSahTraversalCost
ISOTROPIC_SHARE = 1.0 / 64  # native/bvh.cpp light_solid_angle

COLUMNS = ["device", "driver", "width", "height", "step", "spp", "tree", "sample_rays", "prior_rays",
           "evaluated_on", "rays", "box_tests_per_ray", "triangle_tests_per_ray", "blocked_share",
           "nodes", "depth", "build_s", "commit", "date"]  # fmt: skip


def light_weight(lo: F64, hi: F64, light: tuple[float, float, float, float]) -> F64:
    """native/bvh.cpp light_solid_angle, per row of boxes (K, 3)."""
    c = np.asarray(light[:3])
    ex = hi - lo
    d = 0.5 * (lo + hi) - c
    dist2 = (d * d).sum(axis=1)
    around = np.all((lo <= c) & (c <= hi), axis=1)
    mean = 0.5 * (ex[:, 0] * ex[:, 1] + ex[:, 1] * ex[:, 2] + ex[:, 2] * ex[:, 0])
    inv = 1.0 / np.sqrt(np.maximum(dist2, 1e-300))
    seen = (np.abs(d[:, 0]) * ex[:, 1] * ex[:, 2] + np.abs(d[:, 1]) * ex[:, 2] * ex[:, 0]
            + np.abs(d[:, 2]) * ex[:, 0] * ex[:, 1]) * inv  # fmt: skip
    w = np.minimum(4 * np.pi, (seen + ISOTROPIC_SHARE * mean) / np.maximum(dist2, light[3] ** 2))
    return np.where(ex[:, 0] < 0, 0.0, np.where(around, 4 * np.pi, w))


@dataclass
class Node:
    tris: I64
    lo: F64
    hi: F64
    rays: I64
    depth: int
    index: int  # position in the build list
    left: int = -1  # build-list index of the left child (right is left + 1), -1 for a leaf


def build(
    triangles: F64, light: tuple[float, float, float, float], o: F64, d: F64, prior: float
) -> tuple[list[Node], I64]:
    """Binned SAH (16 bins of centroids, as native/bvh.cpp) with each child weighed by
    (rays of the node entering it + prior * its light weight / the node's) / (rays + prior).
    With no rays it is the library's light measure. Returns the build nodes and the leaf order."""
    tlo, thi = triangles.min(axis=1), triangles.max(axis=1)
    cen = 0.5 * (tlo + thi)
    inv = slab_inverse(d)
    root_lo, root_hi = tlo.min(axis=0), thi.max(axis=0)
    inside = np.flatnonzero(enters(root_lo, root_hi, o, inv)) if len(o) else np.zeros(0, np.int64)
    root = Node(np.arange(len(triangles)), root_lo, root_hi, inside, 1, 0)
    nodes = [root]
    todo = [root]
    while todo:
        node = todo.pop()
        n = len(node.tris)
        if n <= 2:
            continue
        idx = node.tris
        c = cen[idx]
        clo, chi = c.min(axis=0), c.max(axis=0)
        cand_lo, cand_hi, cand_n, cand_axis, cand_bin = [], [], [], [], []
        bins_of: list[I64 | None] = []
        for a in range(3):
            extent = chi[a] - clo[a]
            if extent <= 0:
                bins_of.append(None)
                continue
            b = np.minimum(BINS - 1, ((c[:, a] - clo[a]) * (BINS / extent)).astype(np.int64))
            bins_of.append(b)
            counts = np.bincount(b, minlength=BINS)
            blo = np.full((BINS, 3), np.inf)
            bhi = np.full((BINS, 3), -np.inf)
            srt = np.argsort(b, kind="stable")
            present = np.flatnonzero(counts)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])[present]
            blo[present] = np.minimum.reduceat(tlo[idx[srt]], starts, axis=0)
            bhi[present] = np.maximum.reduceat(thi[idx[srt]], starts, axis=0)
            llo, lhi = np.minimum.accumulate(blo, axis=0)[:-1], np.maximum.accumulate(bhi, axis=0)[:-1]
            rlo = np.minimum.accumulate(blo[::-1], axis=0)[::-1][1:]
            rhi = np.maximum.accumulate(bhi[::-1], axis=0)[::-1][1:]
            ln = np.cumsum(counts)[:-1]
            ok = (ln > 0) & (ln < n)
            for i in np.flatnonzero(ok):
                cand_lo.append((llo[i], rlo[i]))
                cand_hi.append((lhi[i], rhi[i]))
                cand_n.append((ln[i], n - ln[i]))
                cand_axis.append(a)
                cand_bin.append(i + 1)
        if not cand_lo:
            if n > MAX_LEAF:  # every centroid equal: halve by index
                halves = [idx[: n // 2], idx[n // 2 :]]
            else:
                continue
        else:
            lo = np.array(cand_lo).reshape(-1, 3)  # (2K, 3): left, right of each candidate
            hi = np.array(cand_hi).reshape(-1, 3)
            cn = np.array(cand_n, dtype=np.float64).reshape(-1)
            q = light_weight(lo, hi, light) / max(float(light_weight(node.lo[None], node.hi[None], light)[0]), 1e-300)
            r = len(node.rays)
            if r:
                hits = np.zeros(len(lo))
                for s in range(0, r, 4096):
                    js = node.rays[s : s + 4096]
                    hits += enters(lo, hi, o[js, None], inv[js, None]).sum(axis=0)
                p = (hits + prior * q) / (r + prior)
            else:
                p = q
            cost = (p * cn).reshape(-1, 2).sum(axis=1)
            best = int(np.argmin(cost))
            if not (TRAVERSAL_COST + cost[best] < n or n > MAX_LEAF):
                continue
            bins = bins_of[cand_axis[best]]
            assert bins is not None
            left_mask = bins < cand_bin[best]
            halves = [idx[left_mask], idx[~left_mask]]
        node.left = len(nodes)
        for h in halves:
            hlo, hhi = tlo[h].min(axis=0), thi[h].max(axis=0)
            rays = node.rays
            if len(rays):
                keep = enters(hlo, hhi, o[rays], inv[rays])
                rays = rays[keep]
            child = Node(h, hlo, hhi, rays, node.depth + 1, len(nodes))
            nodes.append(child)
            todo.append(child)
    leaves = [nd for nd in nodes if nd.left < 0]
    order = np.concatenate([nd.tris for nd in leaves])
    return nodes, order


def device_nodes(nodes: list[Node], order: I64) -> npt.NDArray[np.float32]:
    """The build nodes in the BvhNode layout (layouts.hpp), boxes padded as native/bvh.cpp pads them."""
    leaf_bit = value("HVK_BVH_LEAF_BIT")
    first: dict[int, int] = {}
    pos = 0
    for nd in nodes:
        if nd.left < 0:
            first[nd.index] = pos
            pos += len(nd.tris)
    interior = [nd for nd in nodes if nd.left >= 0]
    device_index = {nd.index: k for k, nd in enumerate(interior)}
    out = np.zeros((max(len(interior), 1), 4, 4), dtype=np.float32)
    bits = out.view(np.uint32)
    eps = np.finfo(np.float32).eps
    for nd in interior:
        k = device_index[nd.index]
        for slot, child in enumerate((nodes[nd.left], nodes[nd.left + 1])):
            lo, hi = child.lo.astype(np.float32), child.hi.astype(np.float32)
            magnitude = np.float32(max(np.abs(lo).max(), np.abs(hi).max()))
            pad = np.float32(4.0) * np.float32(eps) * magnitude
            out[k, 2 * slot, :3] = lo - pad
            out[k, 2 * slot + 1, :3] = hi + pad
            if child.left < 0:
                bits[k, 2 * slot, 3] = leaf_bit | first[child.index]
                bits[k, 2 * slot + 1, 3] = len(child.tris)
            else:
                bits[k, 2 * slot, 3] = device_index[child.index]
                bits[k, 2 * slot + 1, 3] = 0
    return out


def surface_rays(scene: Scene, count: int, rng: np.random.Generator) -> tuple[F64, F64]:
    """`count` segments from points drawn by area on the scene's triangles that face the light
    (room included, nudged off their surface) to uniform points in the light ball."""
    tri = scene.triangles().astype(np.float64)
    c = np.asarray(scene.light.center)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    facing = ((c - tri.mean(axis=1)) * n).sum(axis=1) > 0
    w = np.where(facing, area, 0.0)
    pick = rng.choice(len(tri), size=count, p=w / w.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tri[pick]
    p = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    unit = n[pick] / np.linalg.norm(n[pick], axis=1, keepdims=True)
    p = p + 1e-4 * unit
    g = rng.normal(size=(count, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    target = c + scene.light.radius * np.cbrt(rng.random(count))[:, None] * g
    return p, target - p


def device_frame(scene: Scene, width: int, height: int, spp: int) -> tuple[str, str, F64, F64]:
    with Renderer() as r:
        device, driver = r.device.name, r.device.driver
        upload(r, scene)
        rays = rendered_rays(r, scene, frame_config(scene, width, height, spp=spp, accel="bvh", traversal="ray"))
    return device, driver, rays.o[rays.cast], rays.d[rays.cast]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--step", type=int, default=10)
    p.add_argument("--res", type=resolution, default=(640, 480))
    p.add_argument("--spp", type=int, default=3)
    p.add_argument("--sample-rays", type=int, default=30000, help="rays each ray-weighted tree is built from")
    p.add_argument("--prior", type=float, nargs="+", default=[8.0], help="weight of the light measure, in rays")
    p.add_argument("--eval-rays", type=int, default=150000, help="rays of each frame replayed")
    p.add_argument("--other-eye", type=float, nargs=3, default=(2.8, 3.2, 1.2), help="the other camera's eye")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    width, height = args.res
    scene = thesis_scene(args.step)
    other = replace(scene, camera=Camera(tuple(args.other_eye), scene.camera.target, scene.camera.up,
                                         scene.camera.fov_y_deg))  # fmt: skip
    rng = np.random.default_rng(7)
    device, driver, o, d = device_frame(scene, width, height, args.spp)
    _, _, o2, d2 = device_frame(other, width, height, args.spp)
    perm = rng.permutation(len(o))
    train, held = perm[: args.sample_rays], perm[args.sample_rays : args.sample_rays + args.eval_rays]
    other_pick = rng.permutation(len(o2))[: args.eval_rays]
    evals = {"the frame's other rays": (o[held], d[held]), "another camera's frame": (o2[other_pick], d2[other_pick])}
    so, sd = surface_rays(scene, args.sample_rays, rng)
    light = (*scene.light.center, scene.light.radius)
    scene_tris = scene.triangles()[scene.enclosure_triangles :]
    kept = light_facing(scene_tris, scene.light.center, scene.light.radius)  # as the library's tree
    tris: F64 = scene_tris[kept].astype(np.float64)
    trees: list[tuple[str, int, float, Tree, float, int]] = []
    t0 = time.perf_counter()
    lib = threaded_tree(scene)
    trees.append(("library (light measure)", 0, 0.0, lib, time.perf_counter() - t0, int(lib.depth.max())))
    specs = [("host, light measure", np.zeros((0, 3)), np.zeros((0, 3)), 0.0)]
    for prior in args.prior:
        specs.append(("host, the frame's rays", o[train], d[train], prior))
        specs.append(("host, rays from the lit surfaces", so, sd, prior))
    for name, bo, bd, prior in specs:
        t0 = time.perf_counter()
        nodes, order = build(tris, light, bo, bd, prior)
        tree = tree_of_nodes(device_nodes(nodes, order), tris[order], scene.light.center)
        secs = time.perf_counter() - t0
        print(
            f"{name} prior {prior:g}: {tree.nodes} nodes, depth {int(tree.depth.max())}, {secs:.0f} s", file=sys.stderr
        )
        trees.append((name, len(bo), prior, tree, secs, int(tree.depth.max())))
    rows: list[dict[str, object]] = []
    for name, sample, prior, tree, secs, depth in trees:
        for where, (eo, ed) in evals.items():
            w = replay(tree, eo, ed)
            row = {"tree": name, "sample_rays": sample, "prior_rays": prior, "evaluated_on": where, "rays": len(eo),
                   "box_tests_per_ray": float(w["boxes"].mean()),
                   "triangle_tests_per_ray": float(w["triangle_tests"].mean()),
                   "blocked_share": float((w["boxes_stopped"] >= 0).mean()), "nodes": tree.nodes, "depth": depth,
                   "build_s": secs}  # fmt: skip
            print(f"{name:>34} prior {prior:>4g} on {where}: {row['box_tests_per_ray']:.2f} box, "
                  f"{row['triangle_tests_per_ray']:.2f} triangle tests a ray, blocked {row['blocked_share']:.3f}",
                  file=sys.stderr)  # fmt: skip
            rows.append(row)
    common = {"device": device, "driver": driver, "width": width, "height": height, "step": args.step,
              "spp": args.spp, "commit": source_commit(), "date": utc_now()}  # fmt: skip
    write_csv([{**common, **row} for row in rows], args.out, COLUMNS)
    return 0


if __name__ == "__main__":
    sys.exit(main())
