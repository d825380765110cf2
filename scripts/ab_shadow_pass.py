"""A/B of the shadow pass in one process: one FrameConfig field takes each of several values,
interleaved round by round so drift in machine load hits every variant alike. Writes a CSV to
results/ and prints each variant's median shadow-pass time against the first value's.

    .venv/bin/python scripts/ab_shadow_pass.py --field bvh_node_fetch --values storage,texel \\
        --out results/bvh-node-fetch.csv
    .venv/bin/python scripts/ab_shadow_pass.py --field shadow_group --values 8x8,16x4,32x2,64x1 \\
        --out results/shadow-group.csv
    .venv/bin/python scripts/ab_shadow_pass.py --field skips --values none,enclosure,horizon,enclosure+horizon \\
        --steps 1,5,10 --out results/skips.csv
    .venv/bin/python scripts/ab_shadow_pass.py --field traversal --values ray,bundle --set bundle_rows=8 \\
        --steps 1,5,7,10 --counts --out results/bundle-traversal.csv
    .venv/bin/python scripts/ab_shadow_pass.py --field accel --values bvh,grid --steps 5,7,10 \\
        --out results/grid-vs-bvh.csv

With --field accel each mode takes its own default traversal (bvh's bundles) unless --set
traversal=... fixes one. --set FIELD=VALUE fixes another field in every variant (a field a variant
does not use, such as bundle_rows with traversal=ray, changes nothing). --counts adds the counting pass's totals of each
variant (tests and box tests per ray; for bundle traversal its walks, overflows, fallback share and
candidates per walk; the SIMD use of the per-ray walks). process_cpu_ms is the process's CPU time
per timed frame, all threads and passes: on a machine shared with other work it moves far less
than the wall-clock pass times.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from hybrid_vk.cli import resolution
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import FrameConfig, Renderer, ShadowCounts
from hybrid_vk.options import default_traversal
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import thesis_scene

COLUMNS = ["device", "driver", "width", "height", "step", "triangles", "accel", "spp", "field", "value", "fixed",
           "rounds", "frames", "shadow_ms", "raster_ms", "frame_ms", "shadow_ms_vs_first", "raster_ms_vs_first",
           "frame_ms_vs_first", "process_cpu_ms",
           "process_cpu_vs_first", "tests_per_ray", "box_tests_per_ray", "walks", "overflowed_walks",
           "fallback_share", "candidates_per_walk", "shaft_box_tests_per_walk", "walk_lane_use", "commit",
           "date"]  # fmt: skip


def variant(base: FrameConfig, field: str, text: str, fixed: dict[str, str]) -> FrameConfig:
    """`base` with `field` set to `text`; an accel mode takes its own default traversal (bvh's
    bundles, the others' per-ray walks) unless --set fixes one."""
    changed = dataclasses.replace(base, **{field: parse_value(field, text)})
    if field == "accel" and "traversal" not in fixed:
        changed = dataclasses.replace(changed, traversal=default_traversal(text))
    return changed


def parse_value(field: str, text: str) -> object:
    """A field's value as FrameConfig holds it: WxH pairs become tuples, integers ints, points
    written x:y:z float triples (light_center=-2.5:3:0.5); skips are written enclosure+horizon (or none)."""
    if field == "skips":
        return tuple(s for s in text.split("+") if s and s != "none")
    if field == "sample_lanes":
        return text == "true"
    if ":" in text:
        return tuple(float(v) for v in text.split(":"))
    default = FrameConfig.__dataclass_fields__[field].default if field in FrameConfig.__dataclass_fields__ else None
    if isinstance(default, tuple) or ("x" in text and text.replace("x", "").isdigit()):
        return tuple(int(v) for v in text.split("x"))
    if isinstance(default, int) or (default is dataclasses.MISSING and text.isdigit()):
        return int(text)
    return text


def count_columns(c: ShadowCounts) -> dict[str, object]:
    listed = c.walks - c.overflowed_walks
    return {"tests_per_ray": c.tests_per_ray, "box_tests_per_ray": c.box_tests_per_ray, "walks": c.walks,
            "overflowed_walks": c.overflowed_walks, "fallback_share": c.fallback_share,
            "candidates_per_walk": c.candidates / listed if listed else "",
            "shaft_box_tests_per_walk": c.shaft_box_tests / c.walks if c.walks else "",
            "walk_lane_use": c.walk_lane_use if c.walk_slots else ""}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--field", required=True, choices=sorted(FrameConfig.__dataclass_fields__))
    ap.add_argument("--values", required=True, help="comma-separated; the first is the baseline")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="fixed in every variant")
    ap.add_argument("--steps", default="5,8,10")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--accel", default="bvh")
    ap.add_argument("--spp", type=int, default=3)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--counts", action="store_true", help="add the counting pass's totals of each variant")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    values = [v.strip() for v in args.values.split(",")]
    fixed = dict(s.split("=", 1) for s in args.set)
    fixed_values = {k: parse_value(k, v) for k, v in fixed.items()}
    stamp = {"commit": source_commit(), "date": utc_now()}
    rows: list[dict[str, object]] = []
    with Renderer() as r:
        for step in (int(s) for s in args.steps.split(",")):
            scene = thesis_scene(step)
            upload(r, scene)
            base = dataclasses.replace(frame_config(scene, *args.res, accel=args.accel, spp=args.spp), **fixed_values)
            times: dict[str, dict[str, list[float]]] = {
                v: {"shadow": [], "raster": [], "frame": [], "cpu": []} for v in values
            }
            counts: dict[str, dict[str, object]] = {}
            for _ in range(args.rounds):
                for v in values:
                    r.configure(variant(base, args.field, v, fixed))
                    r.render(1)  # JIT warm-up
                    cpu = time.process_time()
                    t = r.render(args.frames)
                    times[v]["cpu"].append((time.process_time() - cpu) * 1e3 / args.frames)
                    times[v]["shadow"] += list(t.shadow_ms)
                    times[v]["raster"] += list(next(iter(t.passes.values())))  # the G-buffer pass
                    times[v]["frame"] += list(t.wall_ms)
                    if args.counts and v not in counts:
                        counts[v] = count_columns(r.count_shadow())
            first, first_cpu, first_raster, first_frame = (
                float(np.median(times[values[0]][k])) for k in ("shadow", "cpu", "raster", "frame")
            )
            for v in values:
                ms, cpu_ms, raster_ms, frame_ms = (
                    float(np.median(times[v][k])) for k in ("shadow", "cpu", "raster", "frame")
                )
                rows.append({"device": r.device.name, "driver": r.device.driver, "width": args.res[0],
                             "height": args.res[1], "step": step, "triangles": scene.triangle_count,
                             "accel": args.accel, "spp": args.spp, "field": args.field, "value": v,
                             "fixed": " ".join(args.set), "rounds": args.rounds, "frames": args.frames,
                             "shadow_ms": ms, "raster_ms": raster_ms, "frame_ms": frame_ms,
                             "shadow_ms_vs_first": ms / first, "raster_ms_vs_first": raster_ms / first_raster,
                             "frame_ms_vs_first": frame_ms / first_frame,
                             "process_cpu_ms": cpu_ms, "process_cpu_vs_first": cpu_ms / first_cpu,
                             **counts.get(v, {}), **stamp})  # fmt: skip
                ratio = f"{ms / first:.3f} x {values[0]}, process CPU {cpu_ms / first_cpu:.3f} x"
                print(
                    f"step {step:2d} spp {args.spp} {args.field}={v:8s} shadow {ms:9.1f} ms  ({ratio})  "
                    f"raster {raster_ms:7.1f} ms ({raster_ms / first_raster:.3f} x)",
                    flush=True,
                )
    write_csv(rows, args.out, COLUMNS)


if __name__ == "__main__":
    main()
