"""Our shadow pass and frame against CPU peer ray tracers, side by side in one process, on the same
rays.

For each step of the thesis scene it renders our frame (accel bvh; --skips as in `hybridvk bench`,
default auto: enclosure + horizon), reads the G-buffer back and rebuilds from it the exact shadow
segments shadow.comp casts (reference.shadow_segments). Each peer then traces those segments as
occlusion queries, and the camera's primary rays (reference.camera_rays) as closest-hit queries.
Every step is set up first, each in renderers of its own; the timed runs are then interleaved round
by round (in a round every step, and in a step ours, then each peer), so drift in machine load hits
every tool and every step alike; each figure is a median over --reps rounds after --warmup rounds.

  shadow Mrays/s = surface pixels x spp / shadow time (effective rays per second; rays our horizon
                   skip answers without casting count, as in `hybridvk bench`)
  frame FPS      = ours: 1000 / host frame time (raster + shadow + composite, submit -> fence);
                   a peer: 1000 / (closest-hit primary rays for every pixel + the shadow rays),
                   with no shading, no ray generation and no G-buffer: a peer's lower bound.
  build_ms       = ours: the BVH build; a peer: triangles in numpy to a scene ready to trace.
  fps_vs_base_step = a tool's FPS over its own at --base-step (default 5): FPS(10)/FPS(5) in the
                   step-10 row, measured in the same interleaved rounds.

Answers are cross-checked on the same rays: every pixel's shadow factor from a peer's flags
against our shadow image, each peer's flags and our factors against the float64 reference
(reference.shadow_first_blockers) on random pixels, and each peer's primary hits against our
G-buffer. Writes results/peers-<UTC timestamp>.csv (atomically) and prints ours vs each peer.

    .venv/bin/python scripts/bench_peers.py --steps 1,5,7,10 --res 640x480 --peers open3d,mitsuba,embreex
    .venv/bin/python scripts/bench_peers.py --skips enclosure ...   # ours without the horizon skip

Peers need the optional extra (pip install '.[peers]'); a missing one is a one-line error.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hybrid_vk.cli import _open_renderer, _validation_clean, resolution
from hybrid_vk.flags import UsageError, choices, int_in, skips
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import peers
from hybrid_vk.native import (
    HVK_ERROR_INVALID_ARGUMENT,
    HVK_ERROR_UNSUPPORTED,
    FrameConfig,
    NativeError,
    Renderer,
    SceneStats,
    TestCounts,
)
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.references.mirror import UNBLOCKED, camera_rays, frame_segments, shadow_first_blockers
from hybrid_vk.reports.tables import format_table, write_csv
from hybrid_vk.scene import MAX_STEP, Scene, SceneError, thesis_scene

COLUMNS = [
    "device", "driver", "tool", "version", "threads", "cores_busy", "width", "height", "step", "triangles", "spp",
    "seed", "surface_pixels", "shadow_rays", "rays_cast", "primary_rays", "build_ms", "first_query_ms",
    "shadow_ms", "shadow_ms_min", "shadow_ms_max", "mrays_per_s", "primary_ms", "frame_ms", "fps",
    "mrays_vs_ours", "fps_vs_ours", "fps_vs_base_step", "check_pixels", "segments_vs_reference", "pixels_vs_reference",
    "pixels_vs_ours", "primary_vs_gbuffer", "reps", "warmup", "heap", "commit", "date",
]  # fmt: skip

# The targets set for us, as the best CPU peer's figures on a 2-core machine (shadow Mrays/s, frame
# FPS): quoted, not measured; printed beside the measured peers so the two can be compared.
TARGET_FIGURES = {1: (214.0, 90.0), 5: (63.0, 33.0), 7: (20.0, 14.0), 10: (9.3, 6.8)}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def peer_list(text: str) -> list[str]:
    """--peers: a comma-separated list, or `none` for our side alone (rays and checks still run)."""
    return [] if text == "none" else choices(peers.PEERS, "--peers")(text)


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = _Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=choices([str(k) for k in range(1, MAX_STEP + 1)], "--steps"), default="1,5,7,10")
    ap.add_argument("--res", type=resolution, default=(640, 480))
    ap.add_argument("--spp", type=int_in(1, 64, "--spp"), default=3)
    ap.add_argument("--seed", type=int_in(0, 2**32 - 1, "--seed"), default=1)
    ap.add_argument("--peers", type=peer_list, default="open3d,mitsuba,embreex", help="or none")
    ap.add_argument("--skips", type=skips, default="auto", help="our skips: auto (bvh's defaults), none, or a list")
    ap.add_argument("--ours", type=choices(["bvh", "rayquery", "grid"], "--ours"), default=["bvh", "rayquery", "grid"],
                    help="our accel modes, each in its own renderer (default bvh,rayquery,grid; rayquery only "
                    "where the device has ray queries)")  # fmt: skip
    ap.add_argument(
        "--base-step",
        type=int_in(1, MAX_STEP, "--base-step"),
        default=5,
        help="the step each tool's FPS is divided by (fps_vs_base_step; empty if not run)",
    )
    ap.add_argument("--reps", type=int_in(1, 1000, "--reps"), default=5, help="timed rounds (median)")
    ap.add_argument("--warmup", type=int_in(0, 100, "--warmup"), default=1, help="untimed rounds first")
    ap.add_argument("--threads", type=int_in(1, 1024, "--threads"), default=len(os.sched_getaffinity(0)),
                    help="threads for every tool (lavapipe via LP_NUM_THREADS unless already set)")  # fmt: skip
    ap.add_argument(
        "--check-pixels",
        type=int_in(1, 10**7, "--check-pixels"),
        default=6667,
        help="random pixels whose segments the float64 reference traces (default: ~20k segments)",
    )
    ap.add_argument("--check-pairs", type=float, default=3e8,
                    help="cap on reference ray-triangle pairs per step: fewer pixels on big scenes")  # fmt: skip
    ap.add_argument("--device", default=None, help="Vulkan device index or name (default: hybridvk's choice)")
    ap.add_argument("--out", type=Path, default=Path("results"))
    args = ap.parse_args(argv)
    if not args.check_pairs > 0:
        raise UsageError(f"bad --check-pairs {args.check_pairs}: must be positive")
    return args


@dataclass
class Times:
    shadow: list[float] = field(default_factory=list)
    primary: list[float] = field(default_factory=list)
    frame: list[float] = field(default_factory=list)
    cores: list[float] = field(default_factory=list)  # process CPU time / wall time of the shadow query


def _cores(run: Callable[[], object]) -> tuple[float, float]:
    """(wall ms, cores busy) of one call: process CPU time over wall time, which shows whether a
    tool really ran on the threads it was given (lavapipe's workers are threads of this process)."""
    c0, t0 = time.process_time(), time.perf_counter()
    run()
    wall = time.perf_counter() - t0
    return wall * 1e3, (time.process_time() - c0) / wall if wall > 0 else float("nan")


def _timed(run: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    res = run()
    return (time.perf_counter() - t0) * 1e3, res


def _median(v: list[float]) -> float:
    return float(np.median(v)) if v else float("nan")


def tool_name(mode: str) -> str:
    """Our accel mode's name among the tools: "hybridvk" for bvh, "hybridvk <mode>" for the others."""
    return "hybridvk" if mode == "bvh" else f"hybridvk {mode}"


@dataclass
class StepRun:
    """One step, set up: our renderers (accel mode -> renderer, bvh first) configured on its scene,
    the rays every tool traces, the peers' queries, and each tool's timings so far (by tool name)."""

    step: int
    scene: Scene
    cfg: FrameConfig
    ours: dict[str, Renderer]
    position: np.ndarray
    ours_shadow: np.ndarray
    counts: TestCounts
    stats: SceneStats
    applied: list[str]
    surface: np.ndarray
    origins: np.ndarray
    targets: np.ndarray
    behind: np.ndarray
    shadow_rays: peers.Rays
    primary: peers.Rays
    tracers: list[peers.Tracer]
    queries: dict[str, tuple[peers.Query, peers.Query]]
    first_ms: dict[str, float]  # by tool: our first frame, a peer's first shadow query (JIT included)
    answers: dict[str, tuple[object, object]]
    times: dict[str, Times]


def prepare_step(ours: dict[str, Renderer], step: int, args: argparse.Namespace) -> StepRun:
    """One step set up and warmed: ours (keyed by accel mode, bvh first) and the peers, on the
    same rays."""
    width, height = args.res
    scene = thesis_scene(step, args.seed)
    first_ms: dict[str, float] = {}
    cfg = frame_config(scene, width, height, spp=args.spp, accel="bvh", seed=args.seed, skips=args.skips)
    for mode, renderer in ours.items():
        upload(renderer, scene)
        # each mode with its own defaults (bvh's bundle traversal is not the driver's)
        renderer.configure(cfg if mode == "bvh" else frame_config(scene, width, height, spp=args.spp, accel=mode,
                                                                  seed=args.seed, skips=args.skips))  # fmt: skip
        first_ms[tool_name(mode)] = float(renderer.render(1).wall_ms[0])  # includes lavapipe's JIT
        if args.warmup:
            renderer.render(args.warmup)
    r = ours["bvh"]
    position, normal = r.read_gbuffer()
    ours_shadow = r.read_shadow()
    counts = r.count_tests()
    stats = r.scene_stats()
    applied = [s for s in cfg.skips if s != "enclosure" or stats.enclosure_skip_applied]
    # The segments exactly as shadow.comp forms them; those toward light points behind the
    # receiver's tangent plane are blocked by rule there (not traced), and the peers' answers get
    # the same rule below, though they trace every segment.
    surface, origins, targets, behind = frame_segments(cfg, position, normal, max_coordinate=scene.max_coordinate())
    shadow_rays = peers.segment_rays(origins, targets)
    if len(shadow_rays) != counts.shadow_rays:
        raise RuntimeError(f"step {step}: {len(shadow_rays)} segments from the G-buffer but the shader counted "
                           f"{counts.shadow_rays} shadow rays")  # fmt: skip
    primary = peers.camera_segment_rays(cfg.eye, camera_rays(cfg.eye, cfg.target, cfg.up, cfg.fov_y_deg,
                                                             width=width, height=height))  # fmt: skip

    tracers: list[peers.Tracer] = []
    queries: dict[str, tuple[peers.Query, peers.Query]] = {}
    answers: dict[str, tuple[object, object]] = {}
    for name in args.peers:
        tracer = peers.make_tracer(name, scene.vertices, scene.faces, threads=args.threads)
        occ, hit = tracer.occlusion(shadow_rays), tracer.closest(primary)
        first_ms[name], occ_res = _timed(occ.run)  # includes any JIT compilation
        _, hit_res = _timed(hit.run)
        answers[name] = (occ_res, hit_res)
        for _ in range(args.warmup):
            occ.run()
            hit.run()
        tracers.append(tracer)
        queries[name] = (occ, hit)
    times = {name: Times() for name in [*map(tool_name, ours), *args.peers]}
    return StepRun(step, scene, cfg, ours, position, ours_shadow, counts, stats, applied, surface,
                   origins, targets, behind, shadow_rays, primary, tracers, queries, first_ms, answers,
                   times)  # fmt: skip


def time_round(run: StepRun) -> None:
    """One timed round of a step: a frame of each of ours, then each peer's queries."""
    times = run.times
    for mode, renderer in run.ours.items():
        name = tool_name(mode)
        c0 = time.process_time()
        t = renderer.render(1)
        times[name].cores.append((time.process_time() - c0) / (float(t.wall_ms[0]) * 1e-3))
        times[name].shadow.append(float(t.shadow_ms[0]))
        times[name].frame.append(float(t.wall_ms[0]))
        times[name].primary.append(float(t.passes[renderer.passes[0]][0]))  # the G-buffer pass
    for name, (occ, hit) in run.queries.items():
        ms, cores = _cores(occ.run)
        times[name].shadow.append(ms)
        times[name].cores.append(cores)
        times[name].primary.append(_timed(hit.run)[0])
        times[name].frame.append(times[name].shadow[-1] + times[name].primary[-1])


def step_rows(run: StepRun, args: argparse.Namespace, stamp: dict[str, str]) -> list[dict[str, object]]:
    """A step's rows from its timings, with the cross-checks (untimed)."""
    r, cfg, scene, times = run.ours["bvh"], run.cfg, run.scene, run.times
    width, height = args.res
    tris = scene.triangles()
    # Reference: every segment of random surface pixels, as many as the pair budget allows (a
    # brute-force float64 test of each segment against every triangle).
    pixels = len(run.origins)
    n_check = max(1, min(pixels, args.check_pixels, int(args.check_pairs // (cfg.spp * len(tris)))))
    pick = np.sort(np.random.default_rng(args.seed).choice(pixels, n_check, replace=False))
    ref_flags = shadow_first_blockers(tris, run.origins[pick], run.targets[pick], run.behind[pick]) != UNBLOCKED
    ours_factor = run.ours_shadow[run.surface].astype(np.float64)
    tolerance = 1e-3 * scene.extent()
    applied = "+".join(run.applied) or "-"

    base = {"device": r.device.name, "driver": r.device.driver, "width": width, "height": height, "step": run.step,
            "triangles": scene.triangle_count, "spp": cfg.spp, "seed": cfg.seed, "surface_pixels": pixels,
            "shadow_rays": len(run.shadow_rays), "primary_rays": len(run.primary), "check_pixels": n_check,
            "reps": args.reps, "warmup": args.warmup, "heap": r.heap, **stamp}  # fmt: skip
    ours = times[tool_name("bvh")]
    ours_mrays = len(run.shadow_rays) / (_median(ours.shadow) * 1e3)
    ours_fps = 1000.0 / _median(ours.frame)
    ours_row: dict[str, object] = {
        **base,
        "tool": tool_name("bvh"),
        "version": f"accel bvh, skips {applied}",
        "threads": int(os.environ.get("LP_NUM_THREADS", os.cpu_count() or 1)),
        "cores_busy": _median(ours.cores),  # over the whole frame
        "rays_cast": run.counts.rays_cast,
        "build_ms": run.stats.bvh_build_ms,
        "first_query_ms": run.first_ms[tool_name("bvh")],
        "shadow_ms": _median(ours.shadow),
        "shadow_ms_min": min(ours.shadow),
        "shadow_ms_max": max(ours.shadow),
        "mrays_per_s": ours_mrays,
        "primary_ms": _median(ours.primary),
        "frame_ms": _median(ours.frame),
        "fps": ours_fps,
        "mrays_vs_ours": 1.0,
        "fps_vs_ours": 1.0,
        "pixels_vs_reference": peers.factor_disagreement(ours_factor[pick], ref_flags.mean(axis=1), cfg.spp),
    }
    rows = [ours_row]
    for mode, other in run.ours.items():
        if mode == "bvh":
            continue
        name = tool_name(mode)
        tm = times[name]
        factor = other.read_shadow()[run.surface].astype(np.float64)
        counted = other.count_tests()
        mrays = len(run.shadow_rays) / (_median(tm.shadow) * 1e3)
        fps = 1000.0 / _median(tm.frame)
        rows.append({
            **base, "tool": name, "version": f"accel {mode}, skips {applied}",
            "threads": ours_row["threads"], "cores_busy": _median(tm.cores), "rays_cast": counted.rays_cast,
            "build_ms": other.scene_stats().build_ms(mode),
            "first_query_ms": run.first_ms[name], "shadow_ms": _median(tm.shadow),
            "shadow_ms_min": min(tm.shadow), "shadow_ms_max": max(tm.shadow), "mrays_per_s": mrays,
            "primary_ms": _median(tm.primary), "frame_ms": _median(tm.frame), "fps": fps,
            "mrays_vs_ours": mrays / ours_mrays, "fps_vs_ours": fps / ours_fps,
            "pixels_vs_reference": peers.factor_disagreement(factor[pick], ref_flags.mean(axis=1), cfg.spp),
            "pixels_vs_ours": peers.factor_disagreement(factor, ours_factor, cfg.spp),
        })  # fmt: skip
    for tracer in run.tracers:
        occ, hit = run.queries[tracer.name]
        occ_res, hit_res = run.answers[tracer.name]
        flags = occ.read(occ_res) | run.behind.reshape(-1)
        factors = peers.pixel_factors(flags, cfg.spp)
        tm = times[tracer.name]
        mrays = len(run.shadow_rays) / (_median(tm.shadow) * 1e3)
        fps = 1000.0 / _median(tm.frame)
        rows.append(
            {
                **base,
                "tool": tracer.name,
                "version": tracer.version,
                "threads": tracer.threads,
                "cores_busy": _median(tm.cores),  # over the shadow query
                "rays_cast": len(run.shadow_rays),
                "build_ms": tracer.build_ms,
                "first_query_ms": run.first_ms[tracer.name],
                "shadow_ms": _median(tm.shadow),
                "shadow_ms_min": min(tm.shadow),
                "shadow_ms_max": max(tm.shadow),
                "mrays_per_s": mrays,
                "primary_ms": _median(tm.primary),
                "frame_ms": _median(tm.frame),
                "fps": fps,
                "mrays_vs_ours": mrays / ours_mrays,
                "fps_vs_ours": fps / ours_fps,
                "segments_vs_reference": peers.flag_disagreement(flags.reshape(pixels, cfg.spp)[pick], ref_flags),
                "pixels_vs_reference": peers.factor_disagreement(factors[pick], ref_flags.mean(axis=1), cfg.spp),
                "pixels_vs_ours": peers.factor_disagreement(factors, ours_factor, cfg.spp),
                "primary_vs_gbuffer": peers.primary_mismatch(hit.read(hit_res), run.primary, run.position, tolerance),
            }
        )
    return rows


def add_step_ratios(rows: list[dict[str, object]], base_step: int) -> None:
    """Each row's FPS over the same tool's at base_step (empty where that step was not run). The
    steps' rounds are interleaved, so the machine's drift hits both FPS alike, as it does two tools'."""
    base = {row["tool"]: float(str(row["fps"])) for row in rows if row["step"] == base_step}
    for row in rows:
        at_base = base.get(row["tool"])
        row["fps_vs_base_step"] = float(str(row["fps"])) / at_base if at_base else ""


CHECKS = ("segments_vs_reference", "pixels_vs_reference", "pixels_vs_ours", "primary_vs_gbuffer")


def _fraction(row: dict[str, object], key: str) -> str:
    v = row.get(key, "")
    return f"{float(str(v)):.2e}" if v != "" else "-"


def table(rows: list[dict[str, object]], base_step: int) -> str:
    """Ours vs each peer: the peers' rows carry ours / theirs; ours carries the quoted target figures."""
    headers = ["step", "triangles", "tool", "thr", "busy", "build_ms", "shadow_ms", "Mrays/s", "ours/tool", "FPS",
               "ours/tool FPS", f"FPS/FPS({base_step})", "seg!=ref", "px!=ref", "px!=ours", "prim!=gbuf",
               "target Mrays/s", "target FPS"]  # fmt: skip
    body = []
    for row in rows:
        quoted = TARGET_FIGURES.get(int(str(row["step"])), (float("nan"), float("nan")))
        ours = str(row["tool"]).startswith("hybridvk")
        first = row["tool"] == "hybridvk"  # ours with bvh: the others' ratios are to it
        ratios = ("", "") if first else tuple(1.0 / float(str(row[k])) for k in ("mrays_vs_ours", "fps_vs_ours"))
        checks = [_fraction(row, k) for k in CHECKS]
        body.append([row["step"], row["triangles"], row["tool"], row["threads"], row["cores_busy"], row["build_ms"],
                     row["shadow_ms"], row["mrays_per_s"], ratios[0], row["fps"], ratios[1], row["fps_vs_base_step"],
                     *checks, *(quoted if ours else ("", ""))])  # fmt: skip
    return format_table(headers, body)


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse_args(sys.argv[1:] if argv is None else argv)
        for name in args.peers:
            peers.check_available(name)  # before any device work: one line if a peer is missing
        os.environ.setdefault("LP_NUM_THREADS", str(args.threads))  # read when lavapipe starts
        stamp = {"commit": source_commit(), "date": utc_now()}
        rows: list[dict[str, object]] = []
        # HYBRIDVK_DEVICE and HYBRIDVK_VALIDATION apply as in `hybridvk bench`. Each step has
        # renderers of its own, so that every step stays set up while the rounds go over them all.
        opened: list[Renderer] = []
        try:
            modes = [m for m in args.ours if m != "bvh"]
            runs: list[StepRun] = []
            for step in (int(s) for s in args.steps):
                print(f"step {step} ...", file=sys.stderr, flush=True)
                bvh = _open_renderer(args.device)
                opened.append(bvh)
                if "rayquery" in modes and not bvh.device.ray_query:  # the same device for every step
                    print(f"bench_peers: {bvh.device.name} has no ray queries: ours is bvh only", file=sys.stderr)
                    modes.remove("rayquery")
                ours: dict[str, Renderer] = {"bvh": bvh}
                for mode in modes:
                    ours[mode] = _open_renderer(args.device)
                    opened.append(ours[mode])
                runs.append(prepare_step(ours, step, args))
            for _ in range(args.reps):  # interleaved: load drift hits every step and tool alike
                for run in runs:
                    time_round(run)
            for run in runs:
                rows += step_rows(run, args, stamp)
            add_step_ratios(rows, args.base_step)
            for renderer in opened:
                _validation_clean(renderer)
        finally:
            for renderer in opened:
                renderer.close()
        path = args.out / f"peers-{stamp['date'].replace(':', '').replace('-', '')}.csv"
        write_csv(rows, path, COLUMNS)
        print(f"{rows[0]['device']} ({rows[0]['driver']}), {args.res[0]}x{args.res[1]}, spp {args.spp}, "
              f"median of {args.reps} interleaved rounds, commit {stamp['commit']}")  # fmt: skip
        print(table(rows, args.base_step))
        print(f"\nwrote {path}", file=sys.stderr)
        return 0
    except (UsageError, SceneError) as e:
        print(f"bench_peers: error: {e}", file=sys.stderr)
        return 2
    except peers.PeerUnavailable as e:
        print(f"bench_peers: error: {e}", file=sys.stderr)
        return 1
    except NativeError as e:
        print(f"bench_peers: error: {e}", file=sys.stderr)
        return 2 if e.status in (HVK_ERROR_INVALID_ARGUMENT, HVK_ERROR_UNSUPPORTED) else 1
    except (OSError, RuntimeError, MemoryError) as e:
        print(f"bench_peers: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("bench_peers: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
