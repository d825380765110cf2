"""PROBE (uncommitted design, reverted): the shadow pass with any-hit rays walking a uniform grid of
the objects' bounding spheres (--accel spheres, native/scene.cpp probe_grid_records), against the BVH
with bundles and with per-ray walks, in one process, interleaved round by round. HVK_PROBE_GRID_LAMBDA
(cells per object) is read when a scene is uploaded, so each grid variant has its own renderer.

    .venv/bin/python scripts/probe_grid.py --steps 5,7,10 --lambdas 1 --out results/grid-probe.csv
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from dataclasses import replace

from hybrid_vk.cli import resolution
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import thesis_scene

COLUMNS = ["device", "driver", "width", "height", "step", "spp", "light", "variant", "cells_per_object", "register", "rounds",
           "frames", "shadow_ms", "shadow_ms_vs_bvh_bundle", "frame_ms", "identical_to_bvh", "bound_tests_per_ray",
           "triangle_tests_per_ray", "commit", "date"]
# bound tests: box tests for the BVH (with bundles, their shafts too), bounding-sphere tests for the grid
SKIPS = ("enclosure", "backfaces", "occluded")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", default="5,7,10")
    ap.add_argument("--lambdas", default="1")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--spp", type=int, default=3)
    ap.add_argument("--light", type=float, nargs=4, help="centre and radius (also HVK_PROBE_LIGHT)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--register", choices=["box", "sphere"], default="box",
                    help="list an object in the cells its sphere's box meets, or only those its sphere meets")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    w, h = args.res
    lambdas = [float(v) for v in args.lambdas.split(",")]
    if args.light:
        os.environ["HVK_PROBE_LIGHT"] = " ".join(str(v) for v in args.light)
    if args.register == "sphere":
        os.environ["HVK_PROBE_GRID_REGISTER"] = "sphere"
    rows = []
    for step in [int(s) for s in args.steps.split(",")]:
        scene = thesis_scene(step)
        if args.light:
            scene = replace(scene, light=replace(scene.light, center=tuple(args.light[:3]), radius=args.light[3]))
        renderers = {"bvh": Renderer()}
        upload(renderers["bvh"], scene)
        for lam in lambdas:
            os.environ["HVK_PROBE_GRID_LAMBDA"] = str(lam)
            renderers[f"grid {lam:g}"] = Renderer()
            upload(renderers[f"grid {lam:g}"], scene)
        variants = {"bvh bundle": ("bvh", frame_config(scene, w, h, spp=args.spp, accel="bvh")),
                    "bvh ray": ("bvh", frame_config(scene, w, h, spp=args.spp, accel="bvh", traversal="ray"))}
        for lam in lambdas:
            variants[f"grid {lam:g}"] = (f"grid {lam:g}", frame_config(scene, w, h, spp=args.spp, accel="spheres", skips=SKIPS))
        ref = None
        info: dict[str, dict[str, object]] = {}
        for name, (rk, cfg) in variants.items():
            r = renderers[rk]
            r.configure(cfg)
            r.render(1)
            shadow = r.read_shadow()
            c = r.count_shadow()
            if ref is None:
                ref = shadow
            info[name] = {"identical_to_bvh": bool(np.array_equal(shadow, ref)),
                          "bound_tests_per_ray": c.box_tests / max(c.shadow_rays, 1),
                          "triangle_tests_per_ray": c.triangle_tests / max(c.shadow_rays, 1)}
        times = {k: [] for k in variants}
        frames = {k: [] for k in variants}
        for _ in range(args.rounds):
            for name, (rk, cfg) in variants.items():
                r = renderers[rk]
                r.configure(cfg)
                r.render(1)
                t = r.render(3)
                times[name] += list(t.shadow_ms)
                frames[name] += list(t.wall_ms)
        base = float(np.median(times["bvh bundle"]))
        dev = renderers["bvh"].device
        for name in variants:
            med = float(np.median(times[name]))
            rows.append({"device": dev.name, "driver": dev.driver, "width": w, "height": h, "step": step,
                         "spp": args.spp, "light": " ".join(f"{v:g}" for v in scene.light.center),
                         "variant": name.split(" ")[0] + (" " + name.split(" ")[1] if name.startswith("bvh") else ""),
                         "cells_per_object": name.split(" ")[1] if name.startswith("grid") else "",
                         "register": args.register if name.startswith("grid") else "",
                         "rounds": args.rounds, "frames": 3, "shadow_ms": med, "shadow_ms_vs_bvh_bundle": med / base,
                         "frame_ms": float(np.median(frames[name])), **info[name],
                         "commit": source_commit(), "date": utc_now()})
            print(f"step {step}: {name} {med:.1f} ms ({med / base:.2f}), {info[name]}", flush=True)
        for r in renderers.values():
            r.close()
    write_csv(rows, args.out, COLUMNS)


if __name__ == "__main__":
    main()
