"""Where lavapipe's JIT code spends a frame: samples the renderer's process with `perf record`
(cpu-clock, no hardware counters needed) while it renders one configuration in a loop, then dumps
the hot JIT code with gdb while the process still runs, and attributes every sample to its
instruction. Writes a CSV of the hottest code regions (a run of sampled addresses with no gap of
more than 64 bytes) with what their instructions hold, and optionally the annotated disassembly
(percent of all samples per instruction). Which GLSL a region is comes from reading its
instructions: a texel fetch is an indirect call into a small function of eight 16-byte loads and a
transpose; the watertight test's double-precision tie-break shows as double arithmetic; the
slab test as min/max chains.

    .venv/bin/python scripts/profile_jit.py --step 10 --seconds 10 --out results/jit-profile.csv \
        --disasm /tmp/jit-step10.txt

Needs perf and gdb, and ptrace rights over the child (root, or kernel.yama.ptrace_scope 0).
"""

from __future__ import annotations

import argparse
import bisect
import collections
import csv
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hybrid_vk.cli import resolution
from hybrid_vk.provenance import source_commit, utc_now

_WORKER = """
import dataclasses, sys, time
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.scene import thesis_scene
step, width, height, spp = (int(v) for v in (sys.argv[1], sys.argv[3], sys.argv[4], sys.argv[5]))
seconds = float(sys.argv[2])
fields = dict(a.split("=", 1) for a in sys.argv[6:])
with Renderer() as r:
    scene = thesis_scene(step)
    upload(r, scene)
    r.configure(dataclasses.replace(frame_config(scene, width, height, accel="bvh", spp=spp), **fields))
    r.render(2)
    print("READY", flush=True)
    t0 = time.time()
    while time.time() - t0 < seconds:
        r.render(1)
"""


def jit_samples(perf_data: Path) -> tuple[collections.Counter[int], int]:
    """Sampled instruction addresses in anonymous executable memory (perf names it [JIT] or a perf
    map), and the number of all the process's samples."""
    out = subprocess.run(["perf", "script", "-i", str(perf_data), "-F", "ip,dso"], capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    c: collections.Counter[int] = collections.Counter()
    lines = out.splitlines()
    for line in lines:
        parts = line.split()
        if len(parts) >= 2 and ("perf-" in parts[1] or "JIT" in parts[1] or parts[1] == "([unknown])"):
            c[int(parts[0], 16)] += 1
    return c, len(lines)


def regions(addrs: list[int], gap: int = 64) -> list[tuple[int, int]]:
    """Runs of sampled addresses with no gap wider than `gap` bytes."""
    out: list[tuple[int, int]] = []
    for a in sorted(addrs):
        if out and a - out[-1][1] <= gap:
            out[-1] = (out[-1][0], a)
        else:
            out.append((a, a))
    return out


def disassemble(pid: int, spans: list[tuple[int, int]]) -> dict[int, str]:
    """Instructions of each span (from 64 bytes before it), read from the live process by gdb."""
    cmds: list[str] = []
    for lo, hi in spans:
        cmds += ["-ex", f"x/{(hi - lo + 256) // 2}i {lo - 64:#x}"]
    # gdb's exit status says nothing useful here (it detaches and returns 0 or 1 alike): read what it printed.
    text = subprocess.run(["gdb", "-p", str(pid), "-batch", *cmds], check=False, capture_output=True, text=True).stdout
    ins: dict[int, str] = {}
    for line in text.splitlines():
        m = re.match(r"\s*(?:=> )?0x([0-9a-f]+)(?: <[^>]*>)?:\s*(.*)", line)
        if m:
            ins[int(m.group(1), 16)] = m.group(2)
    return ins


DOUBLE_ARITHMETIC = re.compile(r"v(add|sub|mul|div|fn?m\w+)pd\b|vcvt(pd2ps|ps2pd)")
LOAD_16B = re.compile(r"vmovdqa\s+\(|vinserti128 \$0x1,\(")  # a 16-byte load from a register address


def what_it_holds(body: list[str]) -> dict[str, int]:
    """Counts of the instructions that tell one region from another."""
    return {
        "instructions": len(body),
        "calls": sum(t.startswith("call") for t in body),
        "double_arithmetic": sum(bool(DOUBLE_ARITHMETIC.match(t)) for t in body),
        "minmax_ops": sum(t.startswith(("vminps", "vmaxps")) for t in body),
        "loads_16b": sum(bool(LOAD_16B.match(t)) for t in body),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--step", type=int, default=10)
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--spp", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0, help="sampling time")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a FrameConfig field with a string value (traversal=ray)")  # fmt: skip
    ap.add_argument("--top", type=int, default=12, help="regions to print")
    ap.add_argument("--out", type=Path, required=True, help="the regions' CSV")
    ap.add_argument("--disasm", type=Path, help="the annotated disassembly")
    args = ap.parse_args()
    width, height = args.res
    with tempfile.TemporaryDirectory() as tmp:
        worker = subprocess.Popen(
            [sys.executable, "-c", _WORKER, str(args.step), str(args.seconds + 60), str(width), str(height),
             str(args.spp), *args.set],
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            assert worker.stdout is not None
            if worker.stdout.readline().strip() != "READY":
                sys.exit("profile_jit: the worker did not start rendering")
            time.sleep(1.0)
            perf_data = Path(tmp) / "perf.data"
            record = ["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-p", str(worker.pid), "-o",
                      str(perf_data), "--", "sleep", str(args.seconds)]  # fmt: skip
            subprocess.run(record, check=True, capture_output=True)
            samples, all_samples = jit_samples(perf_data)
            # each region with its samples, hottest first
            spans = sorted(((sum(v for a, v in samples.items() if lo <= a <= hi), lo, hi)
                            for lo, hi in regions(list(samples))), reverse=True)  # fmt: skip
            ins = disassemble(worker.pid, [(lo, hi) for _, lo, hi in spans[: args.top * 4]])
        finally:
            worker.kill()
            worker.wait()
    addrs = sorted(ins)
    per: collections.Counter[int] = collections.Counter()
    for a, v in samples.items():
        i = bisect.bisect_right(addrs, a) - 1
        per[addrs[i] if i >= 0 and a - addrs[i] < 16 else a] += v
    jit = sum(samples.values())
    print(f"{all_samples} samples, {100 * jit / all_samples:.1f} % in JIT code; its hottest regions (share of all"
          " samples, first and last sampled address):")  # fmt: skip
    rows = []
    for count, lo, hi in spans[: args.top]:
        share = count / all_samples
        rows.append({"share": round(share, 4), "bytes": hi - lo + 1,
                     **what_it_holds([ins[a] for a in addrs if lo <= a <= hi])})  # fmt: skip
        print(f"  {100 * share:5.1f} %  {lo:#x}-{hi:#x}  {hi - lo + 1:6d} bytes")
    stamp = {"step": args.step, "res": f"{width}x{height}", "spp": args.spp, "fields": " ".join(args.set),
             "all_samples": all_samples, "jit_share": round(jit / all_samples, 4), "commit": source_commit(),
             "date": utc_now()}  # fmt: skip
    with args.out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["region", *rows[0], *stamp])
        w.writeheader()
        for k, row in enumerate(rows):
            w.writerow({"region": k, **row, **stamp})
    print(f"wrote {args.out}")
    if args.disasm:
        with args.disasm.open("w") as f:
            f.write(f"# scripts/profile_jit.py step {args.step} {width}x{height} spp {args.spp} {' '.join(args.set)}: "
                    f"percent of all {all_samples} samples per instruction\n")  # fmt: skip
            for a in addrs:
                f.write(f"{100 * per[a] / all_samples:6.2f} {a:#x} {ins[a]}\n")
        print(f"wrote {args.disasm}")


if __name__ == "__main__":
    main()
