"""The `hybridvk` command: bench, render, scene, info.

Bad input is a one-line error on stderr and exit code 2; runtime failures exit 1. Only tables
and summaries go to stdout; progress goes to stderr, and only to a terminal.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np
import numpy.typing as npt

from . import __version__
from .bench import SweepSpec, run_sweep, utc_now
from .cost import choose_accel
from .native import (
    ACCEL_MODES,
    HVK_ERROR_INVALID_ARGUMENT,
    HVK_ERROR_UNSUPPORTED,
    PRIMARY_MODES,
    SAMPLERS,
    SKIPS,
    NativeError,
    Renderer,
    resolve_device,
)
from .progress import Progress
from .report import (
    COMPARISON_COLUMNS,
    bench_table,
    comparison_table,
    plot_fps,
    thesis_comparison,
    write_csv,
)
from .scene import (
    MAX_STEP,
    Scene,
    SceneError,
    atomic_write,
    export_scene,
    frame_config,
    mesh_scene,
    thesis_scene,
    upload,
)

THESIS_RESOLUTIONS = [(320, 240), (640, 480), (800, 600), (1280, 1024), (1680, 1050)]
MAX_SPP = 4096


class UsageError(Exception):
    """Bad command-line input; exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


# ---- argument types: each raises UsageError naming the bad value ----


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


def int_in(lo: int, hi: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise UsageError(f"bad {what} {text!r}: expected an integer") from None
        if not lo <= v <= hi:
            raise UsageError(f"bad {what} {v}: must be in {lo}..{hi}")
        return v

    return parse


def choices(allowed: Sequence[str], what: str) -> Callable[[str], list[str]]:
    def parse(text: str) -> list[str]:
        items = [t.strip() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in allowed]
        if not items or bad:
            raise UsageError(f"bad {what} {text!r}: choose from {', '.join(allowed)}")
        return list(dict.fromkeys(items))

    return parse


def skips(text: str) -> tuple[str, ...] | None:
    if text == "auto":
        return None
    if text == "none":
        return ()
    return tuple(choices(list(SKIPS), "--skips")(text))


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--device", help="device index or name substring (default: first GPU, else lavapipe; "
                   "env HYBRIDVK_DEVICE)")  # fmt: skip
    p.add_argument("--spp", type=int_in(1, MAX_SPP, "--spp"), default=3, help="shadow rays per pixel (default 3)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1, "--seed"), default=1, help="scene and sampling seed")
    p.add_argument("--primary", choices=list(PRIMARY_MODES), default="raster",
                   help="primary visibility: raster pass or primary rays in compute")  # fmt: skip
    p.add_argument("--mesh", type=Path, help="place this mesh (OBJ, PLY, STL, GLB) in the room instead of the boxes")
    p.add_argument("--sampler", choices=list(SAMPLERS), default="volume",
                   help="where shadow rays end: volume (in the ball, the thesis's rule), surface, or cone "
                   "(uniform over the light's cone: unbiased)")  # fmt: skip
    p.add_argument("--skips", type=skips, default=None, help="work skips: 'auto' (bvh: enclosure,horizon; none and "
                   "spheres: none, as the thesis), 'none', or a list of enclosure,horizon")  # fmt: skip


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
    b.add_argument("--compare-thesis", action="store_true", help="also print and write FPS beside the thesis's")
    _add_common(b)

    r = sub.add_parser("render", help="render one frame and write the image, shadow factor, G-buffer")
    r.add_argument("--res", type=resolution, default=(640, 480), help="WxH (default 640x480)")
    r.add_argument("--step", type=int_in(1, MAX_STEP, "--step"), default=1, help="thesis scene step (default 1)")
    r.add_argument("--accel", choices=[*ACCEL_MODES, "auto"], default="auto",
                   help="mode (default auto: chosen by the cost model)")  # fmt: skip
    r.add_argument("--out", type=Path, help="frame PNG")
    r.add_argument("--shadow-out", type=Path, help="shadow factor, float32 HxW .npy")
    r.add_argument("--gbuffer-out", type=Path, help="G-buffer .npz: position, normal (HxWx3), hit (HxW)")
    _add_common(r)

    s = sub.add_parser("scene", help="build a scene and export it")
    s.add_argument("--step", type=int_in(1, MAX_STEP, "--step"), default=1)
    s.add_argument("--seed", type=int_in(0, 2**32 - 1, "--seed"), default=1)
    s.add_argument("--mesh", type=Path, help="place this mesh in the room instead of the boxes")
    s.add_argument("--export", type=Path, required=True, help="scene.npz or scene.obj")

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
    spec = SweepSpec(resolutions=args.res, accels=args.accel, primary=args.primary, spp=args.spp,
                     frames=args.frames, warmup=args.warmup, seed=args.seed, skips=args.skips,
                     sampler=args.sampler)  # fmt: skip
    _check_out_dir(args.out, "--out")
    if args.mesh is not None:
        mesh = mesh_scene(args.mesh)  # fails on a bad mesh before any device work
        scenes = [(0, lambda: mesh)]
    else:
        scenes = [(k, _scene_factory(None, k, args.seed)) for k in range(1, args.steps + 1)]
    with _open_renderer(args.device) as r:
        _check_resolutions(r, spec.resolutions)
        progress = Progress(len(scenes) * len(spec.resolutions) * len(spec.accels))
        try:
            rows = run_sweep(r, scenes, spec, on_case=progress.step, on_done=progress.advance,
                             on_choice=lambda line: _note(progress, line))  # fmt: skip
        finally:
            progress.close()
        _validation_clean(r)
        title = f"hybridvk bench on {r.device.name} ({r.device.driver}), spp {spec.spp}, {spec.primary} primary"
    stamp = utc_now().replace(":", "").replace("-", "")
    csv_path = args.out / f"bench-{stamp}.csv"
    write_csv(rows, csv_path)
    plot_fps(rows, csv_path.with_suffix(".png"), title + f", commit {rows[0]['commit']}")
    print(bench_table(rows))
    for row in rows:
        if row["status"] != "ok":
            where = f"{row['width']}x{row['height']} step {row['step']} {row['accel']}"
            detail = ""
            if row["status"] == "truncated":
                detail = f" ({row['truncated_pixels']} pixels cut short by the driver's loop cap; figures invalid)"
            print(f"hybridvk: warning: {where}: {row['status']}{detail}", file=sys.stderr)
    if args.compare_thesis:
        comparison = thesis_comparison(rows)
        write_csv(comparison, args.out / f"bench-{stamp}-thesis.csv", COMPARISON_COLUMNS)
        print()
        print(comparison_table(comparison) if comparison else "no configuration matches a published thesis figure")
    print(f"\nwrote {csv_path} and {csv_path.with_suffix('.png')}", file=sys.stderr)
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    _check_out_file(args.out, [".png"], "--out")
    _check_out_file(args.shadow_out, [".npy"], "--shadow-out")
    _check_out_file(args.gbuffer_out, [".npz"], "--gbuffer-out")
    scene = _scene_factory(args.mesh, args.step, args.seed)()
    width, height = args.res
    with _open_renderer(args.device) as r:
        _check_resolutions(r, [args.res])
        if args.accel == "auto":
            args.accel, note = choose_accel(
                scene, width, height, spp=args.spp, frames=1, loop_cap=r.device.loop_iteration_cap
            )
            print(f"hybridvk: {note}", file=sys.stderr)
        upload(r, scene)
        r.configure(frame_config(scene, width, height, spp=args.spp, accel=args.accel, primary=args.primary,
                                 seed=args.seed, skips=args.skips, sampler=args.sampler))  # fmt: skip
        t = r.render(1)
        shadow = r.read_shadow()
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
    if args.gbuffer_out is not None:
        hit = position[..., 3] != 0
        atomic_write(args.gbuffer_out, lambda tmp: _save_gbuffer(tmp, position[..., :3], normal[..., :3], hit))
    print(f"{scene.name} {width}x{height} {args.accel} {args.primary} spp {args.spp}: {t.wall_ms[0]:.1f} ms, "
          f"mean shadow factor {float(shadow.mean()):.4f}")  # fmt: skip
    return 0


def _save_gbuffer(
    tmp: Path, position: npt.NDArray[np.float32], normal: npt.NDArray[np.float32], hit: npt.NDArray[np.bool_]
) -> None:
    with open(tmp, "wb") as fh:
        np.savez(fh, position=position, normal=normal, hit=hit)


def cmd_scene(args: argparse.Namespace) -> int:
    _check_out_file(args.export, [".npz", ".obj"], "--export")
    scene = _scene_factory(args.mesh, args.step, args.seed)()
    export_scene(scene, args.export)
    print(f"{scene.name}: {scene.triangle_count} triangles, {len(scene.object_ranges)} objects -> {args.export}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from .native import list_devices

    devices = list_devices()
    chosen = resolve_device(_device_selector(args.device))
    with Renderer(device=chosen) as r:
        d = r.device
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
    print(f"timestamps: {d.timestamp_valid_bits} valid bits, period {d.timestamp_period_ns} ns")
    return 0


def _note(progress: Progress, line: str) -> None:
    progress.close()  # the bar's line would run into the note
    print(f"hybridvk: {line}", file=sys.stderr)


def _validation_clean(r: Renderer) -> None:
    count, first = r.validation_messages()
    if count:
        raise NativeError(1, f"{count} Vulkan validation message(s); first: {first.splitlines()[0] if first else ''}")


VERBS = {"bench": cmd_bench, "render": cmd_render, "scene": cmd_scene, "info": cmd_info}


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


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(_attach_dash_values(sys.argv[1:] if argv is None else argv))
        return VERBS[args.verb](args)
    except (UsageError, SceneError) as e:
        print(f"hybridvk: error: {e}", file=sys.stderr)
        return 2
    except NativeError as e:
        print(f"hybridvk: error: {e}", file=sys.stderr)
        return 2 if e.status in (HVK_ERROR_INVALID_ARGUMENT, HVK_ERROR_UNSUPPORTED) else 1
    except KeyboardInterrupt:
        print("hybridvk: interrupted", file=sys.stderr)
        return 130
    except OSError as e:
        print(f"hybridvk: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
