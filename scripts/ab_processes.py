"""A/B of whole environments, interleaved: each variant is a set of environment variables (another
source tree and its library through PYTHONPATH and HYBRIDVK_LIB, or another driver through
VK_DRIVER_FILES), and every round runs each variant in a fresh process, one after the other, so
drift in machine load hits them alike. Per (step, accel) and variant: the median shadow-pass,
G-buffer-pass and frame times over every round's frames, and the ratio to the first variant.

    # the driver alone: Debian 12's lavapipe 22.3 (scripts/old-lavapipe.sh DIR) against the installed one
    .venv/bin/python scripts/ab_processes.py --variant mesa-22.3:VK_DRIVER_FILES=DIR/lvp_icd.json \\
        --variant installed: --steps 1,5,7,10 --accel bvh --out results/driver-ab.csv
    # a refactor: a checkout of the commit before it (TREE, its library built in LIB) against this tree
    .venv/bin/python scripts/ab_processes.py --variant before:PYTHONPATH=TREE,HYBRIDVK_LIB=LIB/libhybridvk.so \\
        --variant after: --steps 1,5,10 --accel bvh --out results/refactor-ab.csv

The worker uses only what every tree since the BVH has (frame_config, render, shadow_ms, wherever
they live), so it runs against older checkouts too.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from hybrid_vk.cli import resolution
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.reports.tables import write_csv

COLUMNS = ["variant", "env", "device", "driver", "width", "height", "step", "triangles", "accel", "spp", "status",
           "rounds", "frames", "shadow_ms", "gbuffer_ms", "composite_ms", "frame_ms", "shadow_ms_vs_first",
           "frame_ms_vs_first", "composite_ms_vs_first", "commit", "date"]  # fmt: skip

_WORKER = """
import json, sys
import numpy as np
from hybrid_vk.native import NativeError, Renderer
from hybrid_vk.scene import thesis_scene
try:
    from hybrid_vk.frame import frame_config, upload
except ImportError:  # a tree from before frame.py
    from hybrid_vk.scene import frame_config, upload
w, h, spp, frames, warmup = (int(x) for x in sys.argv[1:6])
accels, steps = sys.argv[6].split(","), [int(s) for s in sys.argv[7].split(",")]
out = {"cases": {}}
with Renderer() as r:
    out["device"], out["driver"] = r.device.name, r.device.driver
    for step in steps:
        s = thesis_scene(step)
        upload(r, s)
        for accel in accels:
            key = f"{step}/{accel}"
            try:
                r.configure(frame_config(s, w, h, spp=spp, accel=accel))
            except NativeError as e:
                out["cases"][key] = {"status": f"refused: {e}", "triangles": s.triangle_count}
                continue
            r.render(warmup)
            t = r.render(frames)
            passes = getattr(t, "passes", None)
            gbuffer = next(iter(passes.values())) if passes else t.raster_ms
            composite = passes.get("composite", []) if passes else []
            out["cases"][key] = {"status": "ok", "triangles": s.triangle_count, "shadow": list(map(float, t.shadow_ms)),
                                 "gbuffer": list(map(float, gbuffer)), "composite": list(map(float, composite)),
                                 "frame": list(map(float, t.wall_ms))}
print(json.dumps(out))
"""


def parse_variant(text: str) -> tuple[str, dict[str, str]]:
    """'label:NAME=VALUE,NAME=VALUE' (an empty list: this process's environment as it is)."""
    label, _, assignments = text.partition(":")
    env = {}
    for item in filter(None, assignments.split(",")):
        name, eq, value = item.partition("=")
        if not eq:
            raise SystemExit(f"ab_processes: bad assignment {item!r} in --variant {text!r}")
        env[name] = os.path.expanduser(os.path.expandvars(value))
    return label, env


def run_round(env: dict[str, str], args: argparse.Namespace) -> dict[str, object]:
    command = [sys.executable, "-c", _WORKER, str(args.res[0]), str(args.res[1]), str(args.spp), str(args.frames),
               str(args.warmup), args.accel, args.steps]  # fmt: skip
    p = subprocess.run(command, env=dict(os.environ, **env), cwd=tempfile.gettempdir(), capture_output=True,
                       text=True, check=False)  # fmt: skip
    if p.returncode != 0:
        raise SystemExit(f"ab_processes: worker failed ({env}):\n{p.stderr[-3000:]}")
    out: dict[str, object] = json.loads(p.stdout.splitlines()[-1])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", action="append", required=True, help="label:NAME=VALUE,... (at least two)")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--steps", default="1,5,10")
    ap.add_argument("--accel", default="bvh", help="accel modes, comma-separated")
    ap.add_argument("--spp", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    variants = [parse_variant(v) for v in args.variant]
    if len(variants) < 2:
        raise SystemExit("ab_processes: give at least two --variant")
    times: dict[tuple[str, str], dict[str, list[float]]] = {}
    info: dict[str, dict[str, object]] = {}
    for rnd in range(args.rounds):
        order = variants if rnd % 2 == 0 else variants[::-1]  # neither variant always runs first
        for label, env in order:
            out = run_round(env, args)
            info[label] = out
            cases = out["cases"]
            assert isinstance(cases, dict)
            for key, case in cases.items():
                slot = times.setdefault((label, key), {"shadow": [], "gbuffer": [], "composite": [], "frame": []})
                for what in slot:
                    slot[what] += case.get(what, [])
        print(f"round {rnd + 1}/{args.rounds} done", file=sys.stderr)
    stamp = {"commit": source_commit(), "date": utc_now()}
    rows: list[dict[str, object]] = []
    first = variants[0][0]
    for label, env in variants:
        cases = info[label]["cases"]
        assert isinstance(cases, dict)
        for key, case in cases.items():
            step, accel = key.split("/")
            t = times[(label, key)]
            med, base = (
                {what: float(np.median(v)) if v else float("nan") for what, v in runs.items()}
                for runs in (t, times[(first, key)])
            )
            rows.append({
                "variant": label, "env": " ".join(f"{k}={v}" for k, v in env.items()) or "-",
                "device": info[label]["device"], "driver": info[label]["driver"], "width": args.res[0],
                "height": args.res[1], "step": step, "triangles": case["triangles"], "accel": accel, "spp": args.spp,
                "status": case["status"], "rounds": args.rounds, "frames": args.frames, "shadow_ms": med["shadow"],
                "gbuffer_ms": med["gbuffer"], "composite_ms": med["composite"], "frame_ms": med["frame"],
                **{f"{what}_ms_vs_first": med[what] / base[what] for what in ("shadow", "frame", "composite")},
                **stamp,
            })  # fmt: skip
    write_csv(rows, args.out, COLUMNS)
    for r in rows:
        print(
            f"{r['variant']:>12} step {r['step']:>2} {r['accel']:<8} shadow {r['shadow_ms']:8.2f} ms "
            f"({r['shadow_ms_vs_first']:.3f}x)  composite {r['composite_ms']:6.2f} ms "
            f"({r['composite_ms_vs_first']:.3f}x)  frame {r['frame_ms']:8.2f} ms ({r['frame_ms_vs_first']:.3f}x)"
        )
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
