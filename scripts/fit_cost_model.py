"""Measures what `--accel auto`'s cost model (hybrid_vk/cost.py) needs, on this device, with the
current defaults (sampler, intersection, origin, skips), and fits its constants:

    .venv/bin/python scripts/fit_cost_model.py --out results/cost-model.csv
    .venv/bin/python scripts/fit_cost_model.py --modes grid --out results/cost-model.csv  # grid's rows anew

Per mode and thesis step: the median shadow-pass time over --frames frames after a warm-up frame
(640x480, spp 3, the thesis's setting), and the build time of bvh (a fresh host build), of
rayquery (the driver's structures, where the device has ray queries) and of grid. The fit is least
squares: none linear in the triangle count, spheres linear in the object count, bvh, rayquery and
grid a cubic in log-log (the log of the per-ray cost against the log of the triangle count; bundle traversal makes
bvh's curve flat, then steep, then flat again, which no power law follows), their builds linear in
the triangle count (relative error, over the builds longer than cost.BUILD_FIT_MIN_MS where a mode
has any). The script prints the constants to paste into cost.py;
tests/device/test_cost.py checks cost.py's predictions against every committed row.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from hybrid_vk.cost import BUILD_FIT_MIN_MS, StructureModel
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer, build_bvh
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import thesis_scene

COLUMNS = ["device", "driver", "width", "height", "spp", "step", "triangles", "objects", "accel", "intersect",
           "sampler", "frames", "shadow_ms", "build_ms", "commit", "date"]  # fmt: skip
STEPS = {"none": (1, 3, 5), "spheres": (1, 3, 5, 7), "bvh": tuple(range(1, 11)), "rayquery": tuple(range(1, 11)),
         "grid": tuple(range(1, 11))}  # fmt: skip
WIDTH, HEIGHT, SPP = 640, 480, 3
ROOM = thesis_scene(1).enclosure_triangles  # the same room at every step, outside the BVH


def measure(frames: int, modes: list[str]) -> list[dict[str, object]]:
    stamp = {"commit": source_commit(), "date": utc_now()}
    rows: list[dict[str, object]] = []
    with Renderer() as r:
        for step in range(1, 11):
            scene = thesis_scene(step)
            upload(r, scene)
            # the median of five host builds of the tree a bvh configuration builds (its bvh_sah, its
            # light): one build varies by up to a third from run to run
            bvh = frame_config(scene, WIDTH, HEIGHT, spp=SPP, accel="bvh")
            light = (*bvh.light_center, bvh.light_radius) if bvh.bvh_sah == "light" else None
            build_ms = float("nan")  # only bvh rows read it
            if "bvh" in modes:
                build_ms = float(np.median([build_bvh(scene.triangles()[ROOM:], bvh.bvh_sah, light).build_ms
                                            for _ in range(5)]))  # fmt: skip
            for accel, steps in STEPS.items():
                if accel not in modes or step not in steps or (accel == "rayquery" and not r.device.ray_query):
                    continue
                cfg = frame_config(scene, WIDTH, HEIGHT, spp=SPP, accel=accel)
                r.configure(cfg)
                r.render(1)  # JIT warm-up
                shadow_ms = float(np.median(r.render(frames).shadow_ms))
                # bvh: a fresh host build of the same triangles; rayquery: the driver's build of this
                # scene; grid: its build for this configuration
                stats = r.scene_stats()
                built = build_ms if accel == "bvh" else stats.build_ms(accel)
                rows.append({"device": r.device.name, "driver": r.device.driver, "width": WIDTH, "height": HEIGHT,
                             "spp": SPP, "step": step, "triangles": scene.triangle_count,
                             "objects": len(scene.object_ranges), "accel": accel, "intersect": cfg.intersect,
                             "sampler": cfg.sampler, "frames": frames, "shadow_ms": shadow_ms,
                             "build_ms": "" if built is None else built, **stamp})  # fmt: skip
                print(
                    f"step {step:2d} {accel:8s} shadow {shadow_ms:9.1f} ms"
                    + (f"  build {built:.1f} ms" if built is not None else "")
                )
    return rows


LOG_DEGREE = 3


def fit(rows: list[dict[str, object]]) -> dict[str, float | StructureModel]:
    """cost.py's constants from the rows (ns per ray; ns per triangle for the build)."""
    rays = WIDTH * HEIGHT * SPP

    def series(accel: str, key: str) -> tuple[np.ndarray, np.ndarray]:
        sel = [row for row in rows if row["accel"] == accel]
        return (np.array([float(row[key]) for row in sel]),  # type: ignore[arg-type]
                np.array([float(row["shadow_ms"]) * 1e6 / rays for row in sel]))  # type: ignore[arg-type]  # fmt: skip

    m, ns = series("none", "triangles")
    none = float(m @ ns / (m @ m))
    k, ns = series("spheres", "objects")
    per_object, fixed = np.polyfit(k, ns, 1)
    out: dict[str, float | StructureModel] = {"NS_PER_SCENE_TRIANGLE_NONE": none,
                                              "NS_PER_SPHERE_TEST": float(per_object),
                                              "SPHERES_FIXED_NS": float(fixed)}  # fmt: skip
    for accel in ("bvh", "rayquery", "grid"):
        if not any(row["accel"] == accel for row in rows):
            continue
        m, ns = series(accel, "triangles")
        coeffs = np.polyfit(np.log(m - ROOM), np.log(ns), LOG_DEGREE)
        built = [row for row in rows if row["accel"] == accel and float(row["build_ms"]) > 0]  # type: ignore[arg-type]
        sel = [row for row in built if float(row["build_ms"]) > BUILD_FIT_MIN_MS] or built  # type: ignore[arg-type]
        tris = np.array([float(row["triangles"]) - ROOM for row in sel])  # type: ignore[arg-type]
        build = np.array([float(row["build_ms"]) * 1e6 for row in sel])  # type: ignore[arg-type]
        ratio = tris / build  # least squares of the relative error, so the large builds do not rule alone
        out[accel] = StructureModel(log_ns=tuple(float(c) for c in coeffs),
                                    triangle_range=(float(m.min() - ROOM), float(m.max() - ROOM)),
                                    build_ns_per_triangle=float(ratio.sum() / (ratio @ ratio)))  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--modes", default=",".join(STEPS), help="the modes to measure (default all); the "
                    "other modes' rows are kept from --out, and the fit is over every row")  # fmt: skip
    args = ap.parse_args()
    modes = args.modes.split(",")
    if unknown := sorted(set(modes) - set(STEPS)):
        ap.error(f"unknown --modes {','.join(unknown)}")
    kept: list[dict[str, object]] = []
    if args.out.exists() and set(modes) != set(STEPS):
        with open(args.out, newline="") as fh:
            kept = [row for row in csv.DictReader(fh) if row["accel"] not in modes]
    rows = kept + measure(args.frames, modes)
    rows.sort(key=lambda row: (int(str(row["step"])), list(STEPS).index(str(row["accel"]))))
    write_csv(rows, args.out, COLUMNS)
    for name, value in fit(rows).items():
        if isinstance(value, StructureModel):  # an entry of STRUCTURES
            coeffs = ", ".join(f"{v:.6g}" for v in value.log_ns)
            lo, hi = value.triangle_range
            print(f'    "{name}": StructureModel(log_ns=({coeffs}), triangle_range=({lo:.6g}, {hi:.6g}), '
                  f"build_ns_per_triangle={value.build_ns_per_triangle:.4g}),")  # fmt: skip
        else:
            print(f"{name} = {value:.4g}")


if __name__ == "__main__":
    main()
