"""A/B in one process: --accel bvh reading its nodes from a storage buffer vs a uniform texel
buffer (lavapipe scalarises storage reads whose address differs per lane; see
../shared/notes/lavapipe.md). Writes results/bvh-node-fetch.csv and prints the ratios.

    .venv/bin/python scripts/measure_bvh_node_fetch.py [--steps 5,8,10] [--res 640x480]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from hybrid_vk.bench import source_commit, utc_now
from hybrid_vk.cli import resolution
from hybrid_vk.native import NODE_FETCH, Renderer
from hybrid_vk.report import write_csv
from hybrid_vk.scene import frame_config, thesis_scene, upload

COLUMNS = ["device", "driver", "width", "height", "step", "triangles", "bvh_node_fetch", "rounds", "frames",
           "shadow_ms", "raster_ms", "frame_ms", "shadow_ms_vs_storage", "commit", "date"]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", default="5,8,10")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3, help="A B A B ... rounds, each --frames timed frames")
    ap.add_argument("--out", type=Path, default=Path("results/bvh-node-fetch.csv"))
    args = ap.parse_args()
    stamp = {"commit": source_commit(), "date": utc_now()}
    rows: list[dict[str, object]] = []
    with Renderer() as r:
        for step in (int(s) for s in args.steps.split(",")):
            scene = thesis_scene(step)
            upload(r, scene)
            base = frame_config(scene, *args.res, accel="bvh")
            shadow: dict[str, list[float]] = {k: [] for k in NODE_FETCH}
            raster: dict[str, list[float]] = {k: [] for k in NODE_FETCH}
            frame: dict[str, list[float]] = {k: [] for k in NODE_FETCH}
            for _ in range(args.rounds):  # interleaved, so drift in machine load hits both alike
                for fetch in NODE_FETCH:
                    r.configure(dataclasses.replace(base, bvh_node_fetch=fetch))
                    r.render(1)  # JIT warm-up
                    t = r.render(args.frames)
                    shadow[fetch] += list(t.shadow_ms)
                    raster[fetch] += list(t.raster_ms)
                    frame[fetch] += list(t.wall_ms)
            storage_ms = float(np.median(shadow["storage"]))
            for fetch in NODE_FETCH:
                ms = float(np.median(shadow[fetch]))
                rows.append({"device": r.device.name, "driver": r.device.driver, "width": args.res[0],
                             "height": args.res[1], "step": step, "triangles": scene.triangle_count,
                             "bvh_node_fetch": fetch, "rounds": args.rounds, "frames": args.frames,
                             "shadow_ms": ms, "raster_ms": float(np.median(raster[fetch])),
                             "frame_ms": float(np.median(frame[fetch])), "shadow_ms_vs_storage": ms / storage_ms,
                             **stamp})  # fmt: skip
                print(f"step {step:2d} {fetch:8s} shadow {ms:9.1f} ms  ({ms / storage_ms:.3f} x storage)")
    write_csv(rows, args.out, COLUMNS)


if __name__ == "__main__":
    main()
