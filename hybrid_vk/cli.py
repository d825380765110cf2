"""The `hybridvk` command: bench, render, accuracy, reference, scene, info.

Bad input is a one-line error on stderr and exit code 2; runtime failures exit 1. Only tables
and summaries go to stdout; progress goes to stderr, and only to a terminal.
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import signal
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import NoReturn

import numpy as np
import numpy.typing as npt

from . import __version__, metrics
from .cost import choose_accel
from .files import atomic_write
from .flags import UsageError, add_ray_options, choices, int_in, ray_options
from .frame import frame_config, upload
from .measure import accuracy
from .measure.bench import NOT_RUN, CaseKey, SweepInterrupted, SweepSpec, case_key, check_options, run_sweep
from .mesh import export_scene, mesh_scene
from .native import (
    ACCEL_MODES,
    HVK_ERROR_INVALID_ARGUMENT,
    HVK_ERROR_UNSUPPORTED,
    NativeError,
    Renderer,
    resolve_device,
)
from .options import identity
from .progress import Progress
from .provenance import source_commit, utc_now
from .references.converged import ConvergedReference, converged_reference
from .references.tiles import AUTO_MIN_SECONDS, CONNECT_TIMEOUT_S, ClusterError
from .reports import accuracy_plots
from .reports.plots import plot_fps
from .reports.tables import bench_table, cell, write_csv
from .reports.thesis import COMPARISON_COLUMNS, comparison_table, thesis_comparison
from .scene import MAX_STEP, Scene, SceneError, thesis_scene

THESIS_RESOLUTIONS = [(320, 240), (640, 480), (800, 600), (1280, 1024), (1680, 1050)]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


# ---- argument types: each raises UsageError naming the bad value (the ray options' are in flags.py) ----


def resolutions(text: str) -> list[tuple[int, int]]:
    if text == "thesis":
        return list(THESIS_RESOLUTIONS)
    out = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)x(\d+)\s*", part)
        if not m:
            raise UsageError(f"bad resolution {part!r}: expected WxH like 640x480, or 'thesis'")
        w, h = int(m.group(1)), int(m.group(2))
        if w < 1 or h < 1:
            raise UsageError(f"bad resolution {part!r}: width and height must be at least 1")
        out.append((w, h))
    return out


def resolution(text: str) -> tuple[int, int]:
    res = resolutions(text)
    if len(res) != 1:
        raise UsageError(f"expected one resolution, got {text!r}")
    return res[0]


def power_of_two(lo: int, hi: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        value = int_in(lo, hi, what)(text)
        if value & (value - 1):
            raise UsageError(f"{what} {text}: must be a power of two (a whole Sobol net)")
        return value

    return parse


def _add_scene(p: argparse.ArgumentParser, *, device: bool = True) -> None:
    if device:
        p.add_argument("--device", help="device index or name substring (default: first GPU, else lavapipe; "
                       "env HYBRIDVK_DEVICE)")  # fmt: skip
    p.add_argument("--mesh", type=Path, help="place this mesh (OBJ, PLY, STL, GLB) in the room instead of the boxes")
    p.add_argument("--scene-seed", type=int_in(0, 2**32 - 1, "--scene-seed"), default=1,
                   help="places the thesis scene's boxes (default 1, every committed run's); --seed seeds the "
                   "light samples alone")  # fmt: skip


def _add_workers(p: argparse.ArgumentParser) -> None:
    """Where the converged reference's tiles run (references/tiles.py)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int_in(1, 4096, "--workers"),
                   help="worker processes of a local Dask cluster for the reference's tiles (default: one per "
                   f"core, but this process alone where one process is estimated to take under {AUTO_MIN_SECONDS:g} "
                   "s); 1: this process, no cluster")  # fmt: skip
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="compute the reference's tiles on this dask.distributed scheduler's workers (started with "
                   f"`dask scheduler` and `dask worker`), e.g. tcp://10.0.0.5:8786; {CONNECT_TIMEOUT_S:g} s to "
                   "connect")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hybridvk", description="Benchmark hybrid rendering: raster + ray-traced soft shadows.")
    parser.add_argument("--version", action="version", version=f"hybridvk {__version__}")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    b = sub.add_parser("bench", help="sweep resolutions, steps and modes; write CSV + plot")
    b.add_argument("--res", type=resolutions, default=[(640, 480)], help="WxH list (320x240,640x480) or 'thesis'")
    b.add_argument("--steps", type=int_in(1, MAX_STEP, "--steps"), default=5, help="run steps 1..N (default 5)")
    b.add_argument("--accel", type=choices([*ACCEL_MODES, "auto"], "--accel"), default=["none", "spheres"],
                   help="modes, comma-separated (default none,spheres); auto: chosen per scene by a "
                   "measured cost model")  # fmt: skip
    b.add_argument("--frames", type=int_in(1, 100000, "--frames"), default=20, help="timed frames (default 20)")
    b.add_argument("--warmup", type=int_in(0, 100000, "--warmup"), default=3, help="untimed frames first (default 3)")
    b.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    b.add_argument("--report", type=Path, metavar="FILE.html", help="also write the HTML report of --out there")
    b.add_argument("--resume", type=Path, metavar="FILE",
                   help="a bench CSV an interrupted run of the same sweep wrote: run the cases it lacks and "
                   "complete it in place")  # fmt: skip
    b.add_argument("--compare-thesis", action="store_true", help="also print and write FPS beside the thesis's")
    _add_scene(b)
    add_ray_options(b)

    r = sub.add_parser("render", help="render one frame and write the image, shadow factor, G-buffer")
    r.add_argument("--res", type=resolution, default=(640, 480), help="WxH (default 640x480)")
    r.add_argument("--step", type=int_in(1, MAX_STEP, "--step"), default=1, help="thesis scene step (default 1)")
    r.add_argument("--accel", choices=[*ACCEL_MODES, "auto"], default="auto",
                   help="mode (default auto: chosen by the cost model)")  # fmt: skip
    r.add_argument("--out", type=Path, help="frame PNG")
    r.add_argument(
        "--shadow-out",
        type=Path,
        help="the shadow factor the composite used (denoised when --denoise is on), float32 HxW .npy",
    )
    r.add_argument(
        "--raw-shadow-out", type=Path, help="the shadow pass's own estimate (before any denoiser), float32 HxW .npy"
    )
    r.add_argument("--gbuffer-out", type=Path, help="G-buffer .npz: position, normal (HxWx3), hit (HxW)")
    _add_scene(r)
    add_ray_options(r)

    a = sub.add_parser("accuracy", help="sweep samplers x spp x adaptive against a converged reference; "
                       "write CSV, plots, equal-error and equal-time tables")  # fmt: skip
    a.add_argument("--res", type=resolution, default=(320, 240), help="WxH (default 320x240)")
    a.add_argument("--step", type=int_in(1, MAX_STEP, "--step"), default=4, help="thesis scene step (default 4)")
    a.add_argument("--seeds", type=int_in(2, 64, "--seeds"), default=4,
                   help="independent seeds per configuration, for error statistics (default 4)")  # fmt: skip
    a.add_argument("--frames", type=int_in(1, 1000, "--frames"), default=3, help="timed frames (default 3)")
    a.add_argument("--accel", choices=list(ACCEL_MODES), default="bvh", help="acceleration mode (default bvh)")
    a.add_argument("--reference-samples", type=power_of_two(64, 1 << 20, "--reference-samples"), default=4096,
                   help="converged reference: cone samples per pixel per scramble (default 4096)")  # fmt: skip
    a.add_argument("--no-cache", action="store_true", help="recompute the reference even if cached")
    _add_workers(a)
    a.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    a.add_argument("--report", type=Path, metavar="FILE.html", help="also write the HTML report of --out there")
    _add_scene(a)
    add_ray_options(a, swept=accuracy.SWEPT)

    c = sub.add_parser("reference", help="the converged float64 true shadow factor of a view (CPU, cached)")
    c.add_argument("--res", type=resolution, default=(320, 240), help="WxH (default 320x240)")
    c.add_argument("--step", type=int_in(1, MAX_STEP, "--step"), default=4, help="thesis scene step (default 4)")
    c.add_argument("--out", type=Path, required=True, help="float64 HxW .npy (NaN where no surface)")
    c.add_argument("--samples", type=power_of_two(1, 1 << 20, "--samples"), default=4096,
                   help="Sobol cone samples per pixel per scramble, a power of two (default 4096)")  # fmt: skip
    c.add_argument("--seed", type=int_in(0, 2**32 - 1, "--seed"), default=1,
                   help="seeds the scrambles (default 1); --scene-seed places the boxes")  # fmt: skip
    _add_scene(c)
    c.add_argument("--no-cache", action="store_true", help="neither read nor write the cache "
                   "($HYBRIDVK_CACHE, default ~/.cache/hybridvk/reference)")  # fmt: skip
    _add_workers(c)

    s = sub.add_parser("scene", help="build a scene and export it")
    s.add_argument("--step", type=int_in(1, MAX_STEP, "--step"), default=1)
    _add_scene(s, device=False)
    s.add_argument("--seed", type=int_in(0, 2**32 - 1, "--seed"), dest="scene_seed", default=argparse.SUPPRESS,
                   help="the same as --scene-seed (a scene has no light samples)")  # fmt: skip
    s.add_argument("--export", type=Path, help="scene.npz or scene.obj")
    s.add_argument("--show", type=Path, metavar="OUT.png",
                   help="draw the scene in 3D (room, boxes or mesh, light, camera frustum) into a PNG")  # fmt: skip

    st = sub.add_parser("stability", help="run the numerical-stability suite; one row per check, exit 1 on a failure")
    st.add_argument("--quick", action="store_true", help="small sizes (seconds, not minutes)")
    st.add_argument("--out", type=Path, help="also write the table as CSV (atomically)")
    st.add_argument("--cases", metavar="NAME,...", help="only these cases (default: every one; names as the table's)")
    st.add_argument("--device", help="device index or name substring")

    rp = sub.add_parser("report", help="one self-contained HTML page of results (CSVs and their figures)")
    rp.add_argument("results", type=Path, nargs="*", default=[Path("results")],
                    help="folders and CSV files (default results/)")  # fmt: skip
    rp.add_argument("--out", type=Path, default=Path("report.html"), help="the HTML file (default report.html)")

    i = sub.add_parser("info", help="list devices; show the chosen one's driver and limits")
    i.add_argument("--device", help="device index or name substring")
    return parser


# ---- verbs ----


def _device_selector(arg: str | None) -> str | None:
    return arg if arg is not None else os.environ.get("HYBRIDVK_DEVICE")


def _open_renderer(selector: str | None) -> Renderer:
    text = os.environ.get("HYBRIDVK_VALIDATION", "0") or "0"
    if text not in ("0", "1", "2"):
        raise UsageError(f"bad HYBRIDVK_VALIDATION {text!r}: expected 0, 1 or 2")
    validation = int(text)
    return Renderer(device=resolve_device(_device_selector(selector)), validation=validation)


def _check_resolutions(r: Renderer, res: Sequence[tuple[int, int]]) -> None:
    limit = r.device.max_image_dimension_2d
    for w, h in res:
        if w > limit or h > limit:
            raise UsageError(f"resolution {w}x{h} exceeds {r.device.name}'s maxImageDimension2D {limit}")


def _check_accels(r: Renderer, accels: Sequence[str]) -> None:
    """A mode the device cannot run at all is bad input for it (a configuration it cannot run, such
    as brute force past a loop cap, is a refused row instead)."""
    if "rayquery" in accels and not r.device.ray_query:
        raise UsageError(f"--accel rayquery: {r.device.label} has no ray queries "
                         "(VK_KHR_ray_query with VK_KHR_acceleration_structure)")  # fmt: skip


def _check_writable_dir(folder: Path, flag: str, path: Path) -> None:
    """Refuses, before any work, a folder that cannot take a new file (a probe file, never linked)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as e:
        raise UsageError(f"{flag} {str(path)!r}: cannot write in {str(folder)!r}: {e.strerror}") from None


def _check_out_file(path: Path | None, suffixes: Sequence[str], flag: str) -> None:
    """An output file: the right suffix, in a folder that exists and can be written."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        raise UsageError(f"{flag} {str(path)!r} must end in {' or '.join(suffixes)}")
    folder = path.parent
    if not folder.is_dir():
        problem = "is not a folder" if folder.exists() else "does not exist"
        raise UsageError(f"{flag} {str(path)!r}: {str(folder)!r} {problem}")
    if path.is_dir():
        raise UsageError(f"{flag} {str(path)!r} is a folder")
    _check_writable_dir(folder, flag, path)


def _check_out_dir(path: Path, flag: str) -> None:
    """An output folder, created later if missing: it, or its nearest existing parent, must take files."""
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{flag} {str(path)!r}: {str(existing)!r} is not a folder")
    _check_writable_dir(existing, flag, path)


def _scene_factory(mesh: Path | None, step: int, seed: int) -> Callable[[], Scene]:
    if mesh is not None:
        return lambda: mesh_scene(mesh)
    return lambda: thesis_scene(step, seed)


def cmd_bench(args: argparse.Namespace) -> int:
    spec = SweepSpec(resolutions=args.res, accels=args.accel, options=ray_options(args, accel=args.accel[0]),
                     frames=args.frames, warmup=args.warmup)  # fmt: skip
    _check_out_dir(args.out, "--out")
    _check_out_file(args.report, [".html"], "--report")
    if args.mesh is not None:
        mesh = mesh_scene(args.mesh)  # fails on a bad mesh before any device work
        scenes = [(0, lambda: mesh)]
    else:
        scenes = [(k, _scene_factory(None, k, args.scene_seed)) for k in range(1, args.steps + 1)]
    done = _resumable(args.resume, spec, [k for k, _ in scenes]) if args.resume else {}
    with _open_renderer(args.device) as r:
        _check_resolutions(r, spec.resolutions)
        _check_accels(r, spec.accels)
        _note_fp64(r, args.intersect)
        check_options(r, scenes[0][1](), spec)  # bad option values fail here, before the sweep
        progress = Progress(len(scenes) * len(spec.resolutions) * len(spec.accels) - len(done))
        interrupted: SweepInterrupted | None = None
        try:
            rows = run_sweep(r, scenes, spec, done=done, on_case=progress.step, on_done=progress.advance,
                             on_choice=lambda line: _note(progress, line))  # fmt: skip
        except SweepInterrupted as e:
            rows, interrupted = e.rows, e
        finally:
            progress.close()
        if interrupted is None:
            _validation_clean(r)
        title = f"hybridvk bench on {r.device.label}, spp {args.spp}, {args.primary} primary"
    stamp = utc_now().replace(":", "").replace("-", "")
    if args.resume:
        csv_path = args.resume
        write_csv(rows, csv_path)
    else:
        csv_path = write_csv(rows, args.out / f"bench-{stamp}.csv", new=True)  # a name no other run holds
    if interrupted is not None:
        missing = sum(row["status"] == NOT_RUN for row in rows)
        print(f"hybridvk: interrupted: wrote {csv_path} with {len(rows) - missing} of {len(rows)} cases "
              f"(the rest marked '{NOT_RUN}'); the same command with --resume {csv_path} completes it",
              file=sys.stderr)  # fmt: skip
        return 128 + interrupted.signal
    plot = csv_path.with_suffix(".png")
    plot_fps(rows, plot, title + f", commit {rows[0]['commit']}")
    print(bench_table(rows))
    for row in rows:
        if row["status"] != "ok":
            where = f"{row['width']}x{row['height']} step {row['step']} {row['accel']}"
            detail = ""
            if row["status"] == "truncated":
                detail = f" ({row['truncated_pixels']} pixels cut short by the driver's loop cap; figures invalid)"
            print(f"hybridvk: warning: {where}: {row['status']}{detail}", file=sys.stderr)
    written = [csv_path, plot]
    if args.compare_thesis:
        comparison = thesis_comparison(rows)
        written.append(write_csv(comparison, csv_path.with_name(f"{csv_path.stem}-thesis.csv"), COMPARISON_COLUMNS))
        print()
        print(comparison_table(comparison) if comparison else "no configuration matches a published thesis figure")
    print(f"\nwrote {', '.join(map(str, written))}", file=sys.stderr)
    _report(args)
    return 0


def _resumable(path: Path, spec: SweepSpec, steps: list[int]) -> dict[CaseKey, dict[str, object]]:
    """The measured rows of an interrupted run of this sweep, by case; a file of another sweep, or
    not a bench CSV, is refused naming why."""
    if not path.is_file():
        raise UsageError(f"--resume {str(path)!r}: no such file")
    try:
        with open(path, newline="") as fh:
            rows: list[dict[str, object]] = list(csv.DictReader(fh))
        keys = [case_key(row) for row in rows]
    except (OSError, KeyError, ValueError, csv.Error) as e:
        raise UsageError(f"--resume {str(path)!r}: not a bench CSV ({type(e).__name__}: {e})") from None
    wanted = {(step, w, h, req) for step in steps for w, h in spec.resolutions for req in spec.accels}
    for key, row in zip(keys, rows, strict=True):
        # the mode the row ran, or (not run) was asked for
        asked = identity(spec.case_options(str(row.get("accel") or row.get("accel_requested") or "auto")))
        differs = [k for k, v in asked.items() if str(row.get(k, "")) != cell(v)]
        if key not in wanted or differs:
            what = f"{differs[0]} {row.get(differs[0])}, not {asked[differs[0]]}" if differs else f"case {key}"
            raise UsageError(f"--resume {str(path)!r} holds another sweep ({what}); give the same options")
    return {key: row for key, row in zip(keys, rows, strict=True) if row.get("status") != NOT_RUN}


def cmd_render(args: argparse.Namespace) -> int:
    _check_out_file(args.out, [".png"], "--out")
    _check_out_file(args.shadow_out, [".npy"], "--shadow-out")
    _check_out_file(args.raw_shadow_out, [".npy"], "--raw-shadow-out")
    _check_out_file(args.gbuffer_out, [".npz"], "--gbuffer-out")
    scene = _scene_factory(args.mesh, args.step, args.scene_seed)()
    width, height = args.res
    with _open_renderer(args.device) as r:
        _check_resolutions(r, [args.res])
        _check_accels(r, [args.accel])
        _note_fp64(r, args.intersect)
        upload(r, scene)
        options = ray_options(args, accel=args.accel)
        if args.accel == "auto":
            args.accel, note = choose_accel(r, scene, width, height, options, frames=1)
            print(f"hybridvk: {note}", file=sys.stderr)
            options = replace(options, accel=args.accel)
        r.configure(frame_config(scene, width, height, options))
        t = r.render(1)
        shadow, raw = r.read_shadow(), r.read_raw_shadow()
        position, normal = r.read_gbuffer()
        final = r.read_final()
        _validation_clean(r)
    if args.out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        atomic_write(args.out, lambda tmp: plt.imsave(tmp, final[..., :3], format="png"))
    if args.shadow_out is not None:
        atomic_write(args.shadow_out, lambda tmp: np.save(tmp, shadow))
    if args.raw_shadow_out is not None:
        atomic_write(args.raw_shadow_out, lambda tmp: np.save(tmp, raw))
    if args.gbuffer_out is not None:
        hit = position[..., 3] != 0
        atomic_write(args.gbuffer_out, lambda tmp: _save_gbuffer(tmp, position[..., :3], normal[..., :3], hit))
    print(f"{scene.name} {width}x{height} {args.accel} {args.primary} spp {args.spp}: {t.wall_ms[0]:.1f} ms, "
          f"mean shadow factor {float(shadow.mean()):.4f}")  # fmt: skip
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    _check_out_dir(args.out, "--out")
    _check_out_file(args.report, [".html"], "--report")
    width, height = args.res
    spec = accuracy.AccuracySpec(width=width, height=height, spps=args.spp, samplers=args.sampler,
                                 adaptives=args.adaptive, seeds=args.seeds, frames=args.frames,
                                 denoisers=accuracy.denoisers(args.denoise, args.denoise_mu), shadows=args.shadows,
                                 map_sizes=args.map_size, map_taps=args.map_taps,
                                 base=ray_options(args, accel=args.accel, swept=accuracy.SWEPT))  # fmt: skip
    scene = _scene_factory(args.mesh, args.step, args.scene_seed)()
    with _open_renderer(args.device) as r:
        _check_resolutions(r, [args.res])
        _check_accels(r, [args.accel])
        upload(r, scene)
        surface = accuracy.render_surface(r, scene, spec)
        ref = _reference(args, scene, surface.position, surface.normal, samples=args.reference_samples)
        print(f"hybridvk: reference: {ref.samples} cone samples per pixel, estimated RMS error "
              f"{ref.error_rms:.2e}, {ref.exact_pixels} pixels exact, "
              f"{'from cache' if ref.cached else f'{ref.seconds:.1f} s'}", file=sys.stderr)  # fmt: skip
        progress = Progress(len(accuracy.cases(spec)))
        try:
            rows, images = accuracy.run_accuracy(r, scene, spec, surface=surface, reference=ref.factor,
                                        on_case=progress.step, on_done=progress.advance)  # fmt: skip
        finally:
            progress.close()
        _validation_clean(r)
        device = r.device
    stamp = utc_now()
    provenance = {"device": device.name, "driver": device.driver, "width": width, "height": height,
                  "step": 0 if args.mesh else args.step, "scene": scene.name, "triangles": scene.triangle_count,
                  "accel": args.accel, "primary": args.primary, "intersect": args.intersect,
                  "origin": args.origin, "skips": "+".join(spec.base.resolved_skips()) or "-", "seed": args.seed,
                  "scene_seed": "" if args.mesh else args.scene_seed,
                  "reference_samples": ref.samples, "reference_error_rms": ref.error_rms,
                  "penumbra_pixels": int(metrics.penumbra(ref.factor).sum()), "commit": source_commit(),
                  "date": stamp}  # fmt: skip
    csv_path = write_csv(
        [provenance | asdict(row) for row in rows],
        args.out / f"accuracy-{stamp.replace(':', '').replace('-', '')}.csv",
        accuracy.ACCURACY_COLUMNS,
        new=True,
    )  # a name no other run holds; figures share it
    base = csv_path.with_suffix("")
    title = (f"hybridvk accuracy: {scene.name} {width}x{height}, {args.accel}, {args.seeds} seeds; "
             f"{device.label}, commit {provenance['commit']}")  # fmt: skip
    budgets = accuracy.time_budgets(rows)
    figures = accuracy_plots.write_figures(rows, images, ref.factor, base, budget=budgets[len(budgets) // 2],
                                           title=title)  # fmt: skip
    print(accuracy.equal_error_table(rows))
    print()
    print(accuracy.equal_time_table(rows, budgets))
    print()
    print("convergence: fitted slope of log(penumbra RMSE) vs log(spp)")
    for (sampler, adaptive), slope in accuracy.convergence_slopes(rows).items():
        print(f"      {sampler:<11}{' adaptive ' + str(adaptive) if adaptive else '':<12} {slope:+.3f}")
    print(f"\nwrote {base}.csv, " + ", ".join(str(f) for f in figures), file=sys.stderr)
    _report(args)
    return 0


def _save_gbuffer(
    tmp: Path, position: npt.NDArray[np.float32], normal: npt.NDArray[np.float32], hit: npt.NDArray[np.bool_]
) -> None:
    with open(tmp, "wb") as fh:
        np.savez(fh, position=position, normal=normal, hit=hit)


def cmd_reference(args: argparse.Namespace) -> int:
    _check_out_file(args.out, [".npy"], "--out")
    scene = _scene_factory(args.mesh, args.step, args.scene_seed)()
    width, height = args.res
    with _open_renderer(args.device) as r:
        _check_resolutions(r, [args.res])
        upload(r, scene)
        r.configure(frame_config(scene, width, height, spp=1, accel="bvh", seed=args.seed))
        r.render(1)
        position, normal = r.read_gbuffer()
        _validation_clean(r)
    ref = _reference(args, scene, position, normal, samples=args.samples, seed=args.seed)
    atomic_write(args.out, lambda tmp: np.save(tmp, ref.factor))
    timing = "from the cache" if ref.cached else f"{ref.seconds:.1f} s"
    print(f"{scene.name} {width}x{height}: {ref.samples} samples x 2 scrambles, {timing}, "
          f"{ref.exact_pixels}/{ref.surface_pixels} surface pixels exact, estimated RMS error "
          f"{ref.error_rms:.2e} over the sampled ones -> {args.out}")  # fmt: skip
    return 0


def _reference(
    args: argparse.Namespace, scene: Scene, position: npt.ArrayLike, normal: npt.ArrayLike, *, samples: int,
    seed: int = 0,
) -> ConvergedReference:  # fmt: skip
    """The converged reference, with a bar of its finished tiles on a terminal."""
    bar = Progress(1)

    def on_progress(done: int, total: int) -> None:
        bar.total, bar.done = max(total, 1), done
        bar.step("reference")

    try:
        return converged_reference(scene, position, normal, samples=samples, seed=seed, cache=not args.no_cache,
                                   progress=on_progress, workers=args.workers, scheduler=args.scheduler)  # fmt: skip
    finally:
        bar.close()


def cmd_scene(args: argparse.Namespace) -> int:
    if args.export is None and args.show is None:
        raise UsageError("scene: give --export FILE, --show OUT.png, or both")
    _check_out_file(args.export, [".npz", ".obj"], "--export")
    _check_out_file(args.show, [".png"], "--show")
    scene = _scene_factory(args.mesh, args.step, args.scene_seed)()
    written = []
    if args.export is not None:
        export_scene(scene, args.export)
        written.append(args.export)
    if args.show is not None:
        from .reports.scene_view import draw_scene

        draw_scene(scene, args.show)
        written.append(args.show)
    print(f"{scene.name}: {scene.triangle_count} triangles, {len(scene.object_ranges)} objects -> "
          + ", ".join(map(str, written)))  # fmt: skip
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from .reports.html import ReportError, write_report

    _check_out_file(args.out, [".html"], "--out")
    try:
        path = write_report(args.results, args.out)
    except ReportError as e:
        raise UsageError(str(e)) from None
    print(f"wrote {path}", file=sys.stderr)
    return 0


def _report(args: argparse.Namespace) -> None:
    """bench and accuracy: write the report of their folder (--report), or say how to."""
    if args.report is None:
        print(f"hybridvk: a report of these results: hybridvk report {args.out} --out {args.out / 'report.html'}",
              file=sys.stderr)  # fmt: skip
        return
    from .reports.html import write_report

    print(f"wrote {write_report([args.out], args.report)}", file=sys.stderr)


def cmd_info(args: argparse.Namespace) -> int:
    from .native import list_devices

    devices = list_devices()
    with _open_renderer(args.device) as r:  # HYBRIDVK_VALIDATION holds here as for every verb
        d, heap = r.device, r.heap
        _validation_clean(r)
    for dev in devices:
        print(f"device {dev.index}: {dev.name} [{dev.device_type}]{'  <- chosen' if dev.name == d.name else ''}")
    print(f"driver: {d.driver}")
    print(f"vulkan: {d.api_version}")
    print(f"maxImageDimension2D: {d.max_image_dimension_2d}")
    print(f"maxStorageBufferRange: {d.max_storage_buffer_range} bytes ({d.max_storage_buffer_range >> 20} MiB)")
    print(f"maxMemoryAllocationSize: {d.max_memory_allocation_size >> 20} MiB")
    print(f"device-local heap: {d.device_local_heap_bytes >> 20} MiB")
    print(f"maxComputeWorkGroupInvocations: {d.max_compute_work_group_invocations}")
    print(f"subgroup size: {d.subgroup_size}")
    fp64 = "yes (watertight ties settled in double)" if d.shader_float64 else "no (watertight ties stay ties)"
    print(f"shaderFloat64: {fp64}")
    listed = devices[d.index] if 0 <= d.index < len(devices) else next(x for x in devices if x.name == d.name)
    print(f"ray queries: {'yes' if listed.ray_query else 'no'} (VK_KHR_ray_query with VK_KHR_acceleration_structure)")
    cap = d.loop_iteration_cap
    capped = f"{cap} iterations per invocation, all loops together (probed): brute force past it is refused"
    print(f"loop cap: {capped if cap else 'none (probed)'}")
    print(f"timestamps: {d.timestamp_valid_bits} valid bits, period {d.timestamp_period_ns} ns")
    compare = "2x2 filtered compare per tap" if d.depth_compare_linear else "one comparison per tap (no D32 filtering)"
    print(f"shadow maps: cube faces up to {d.max_image_dimension_cube} texels; PCF: {compare}")
    kept = "glibc keeps what the driver frees each frame" if heap == "keep" else "the C library's own policy"
    print(f"host heap: {heap} ({kept}; HYBRIDVK_HEAP)")
    return 0


def cmd_stability(args: argparse.Namespace) -> int:
    from .measure import stability

    _check_out_file(args.out, [".csv"], "--out")
    cases = None if args.cases is None else choices(list(stability.CASES), "--cases")(args.cases)
    with _open_renderer(args.device) as r:
        print(f"hybridvk stability on {r.device.label}{' --quick' if args.quick else ''}")
        rows = stability.run_suite(r, stability.QUICK if args.quick else stability.FULL, cases=cases,
                                   on_row=lambda row: print(stability.format_row(row), flush=True))  # fmt: skip
        _validation_clean(r)
    if args.out is not None:
        stamp = {"device": r.device.name, "driver": r.device.driver, "commit": source_commit(), "date": utc_now()}
        write_csv([{**row.as_dict(), **stamp} for row in rows], args.out, stability.CSV_COLUMNS)
    failed = [row for row in rows if row.passed is False]
    print(f"{len(rows)} checks, {len(failed)} failed")
    return 1 if failed else 0


def _note_fp64(r: Renderer, intersect: str) -> None:
    if intersect == "watertight" and not r.device.shader_float64:
        note = "the watertight test runs without its double-precision tie-break (underflows stay ties; no leaks)"
        print(f"hybridvk: note: {r.device.name} has no shaderFloat64: {note}", file=sys.stderr)


def _note(progress: Progress, line: str) -> None:
    progress.close()  # the bar's line would run into the note
    print(f"hybridvk: {line}", file=sys.stderr)


def _validation_clean(r: Renderer) -> None:
    count, first = r.validation_messages()
    if count:
        raise NativeError(1, f"{count} Vulkan validation message(s); first: {first.splitlines()[0] if first else ''}")


VERBS = {
    "bench": cmd_bench,
    "render": cmd_render,
    "accuracy": cmd_accuracy,
    "reference": cmd_reference,
    "scene": cmd_scene,
    "info": cmd_info,
    "report": cmd_report,
    "stability": cmd_stability,
}


def _attach_dash_values(argv: Sequence[str]) -> list[str]:
    """`--res -1x2` -> `--res=-1x2`: argparse takes a value that starts with '-' and is not a plain
    number for an option, and would then report a missing value instead of the bad one."""
    out: list[str] = []
    for token in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and re.match(r"-\d", token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


class Stopped(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is: a sweep keeps what it measured. `signal` is its number."""

    def __init__(self, signal: int) -> None:
        super().__init__()
        self.signal = signal


def _stop(signum: int, _frame: object) -> None:
    raise Stopped(signum)


def main(argv: Sequence[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _stop)
    try:
        args = build_parser().parse_args(_attach_dash_values(sys.argv[1:] if argv is None else argv))
        return VERBS[args.verb](args)
    except BrokenPipeError:
        # The reader went away (`hybridvk info | head -3`): not an error, as for any Unix tool. Point
        # stdout at /dev/null so that the interpreter's last flush does not complain either.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (UsageError, SceneError) as e:
        print(f"hybridvk: error: {e}", file=sys.stderr)
        return 2
    except (NativeError, ClusterError) as e:
        print(f"hybridvk: error: {e}", file=sys.stderr)
        bad_input = isinstance(e, NativeError) and e.status in (HVK_ERROR_INVALID_ARGUMENT, HVK_ERROR_UNSUPPORTED)
        return 2 if bad_input else 1
    except KeyboardInterrupt as e:
        print("hybridvk: interrupted", file=sys.stderr)
        return 128 + getattr(e, "signal", signal.SIGINT)
    except OSError as e:
        print(f"hybridvk: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
