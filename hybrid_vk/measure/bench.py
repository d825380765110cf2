"""The sweep behind `hybridvk bench`: for each scene, resolution and mode, render warm-up frames,
then timed frames, and reduce them to one row of statistics."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..cost import choose_accel
from ..frame import frame_config, upload
from ..native import HVK_ERROR_UNSUPPORTED, DeviceInfo, NativeError, Renderer
from ..options import IDENTITY, RayOptions, identity
from ..provenance import source_commit, utc_now
from ..scene import Scene

# One CSV row per (resolution, step, accel), columns in this order; the frame's passes (the
# native side names them: raster or primary, shadow, composite) each get a <pass>_ms column where
# PASS_COLUMNS stands, in the order they first appear in a sweep.
PASS_COLUMNS = "<pass>_ms"
CSV_COLUMNS_TEMPLATE = [
    "device", "driver", "width", "height", "step", "scene", "scene_seed", "triangles", "accel", "accel_requested",
    "skips",
    *IDENTITY,
    "map_faces_skipped", "map_triangles", "occluded_objects", "status", "truncated_pixels",
    "frames", "warmup", "passes", "fps", "frame_ms", "frame_ms_p5", "frame_ms_p95", PASS_COLUMNS,
    "gpu_ms", "shadow_rays", "rays_cast", "mrays_per_s", "ray_triangle_tests", "gtests_per_s",
    "pipeline_ms", "first_frame_ms", "upload_ms", "bvh_build_ms", "bvh_nodes", "bvh_depth", "as_build_ms",
    "grid_build_ms", "grid_cells", "device_peak_mib",
    "heap", "commit", "date",
]  # fmt: skip


def pass_columns(rows: Iterable[dict[str, object]]) -> list[str]:
    """The <name>_ms column of every pass the rows' frames had (their `passes` column, names joined
    by +), in the order they first appear."""
    passes: dict[str, None] = {}
    for r in rows:
        names = str(r.get("passes", ""))
        passes.update(dict.fromkeys(f"{n}_ms" for n in names.split("+") if n))
    return list(passes)


def csv_columns(rows: Sequence[dict[str, object]]) -> list[str]:
    """The bench CSV's columns for these rows: the template with the pass columns in place."""
    i = CSV_COLUMNS_TEMPLATE.index(PASS_COLUMNS)
    return [*CSV_COLUMNS_TEMPLATE[:i], *pass_columns(rows), *CSV_COLUMNS_TEMPLATE[i + 1 :]]


@dataclass(frozen=True)
class SweepSpec:
    """Every (resolution, accel) of every scene, with the same options (their accel aside)."""

    resolutions: list[tuple[int, int]]
    accels: list[str]  # a mode, or auto: chosen per scene and resolution by the cost model
    options: RayOptions = field(default_factory=RayOptions)
    frames: int = 20
    warmup: int = 3

    def case_options(self, accel: str) -> RayOptions:
        """One case's options: the sweep's, with the mode the case ran or was asked for (an unrun
        auto keeps the sweep's own)."""
        return self.options if accel == "auto" else replace(self.options, accel=accel)


def check_options(renderer: Renderer, scene: Scene, spec: SweepSpec) -> None:
    """Raises the NativeError of a configuration the library rejects as bad input, before a sweep
    starts (one it cannot run, HVK_ERROR_UNSUPPORTED, becomes a refused row instead)."""
    upload(renderer, scene)
    for width, height in spec.resolutions:
        for accel in spec.accels:
            try:
                renderer.check(
                    frame_config(scene, width, height, spec.options, accel="bvh" if accel == "auto" else accel)
                )
            except NativeError as e:
                if e.status != HVK_ERROR_UNSUPPORTED:
                    raise


def run_case(
    renderer: Renderer,
    scene: Scene,
    *,
    step: int,
    width: int,
    height: int,
    accel: str,
    spec: SweepSpec,
    upload_ms: float,
) -> dict[str, object]:
    """The measured half of a row: one configuration configured, warmed up, timed and counted."""
    cfg = frame_config(scene, width, height, spec.options, accel=accel)
    pipeline_ms = renderer.configure(cfg)
    first_frame_ms = float("nan")
    if spec.warmup > 0:
        # lavapipe compiles shader variants at first use: the first frame shows that cost.
        first_frame_ms = float(renderer.render(1).wall_ms[0])
        if spec.warmup > 1:
            renderer.render(spec.warmup - 1)
    t = renderer.render(spec.frames)
    counts = renderer.count_tests()  # an extra, untimed shadow pass in its counting variant
    rays = counts.shadow_rays
    # rayquery: the driver's triangle tests are not ours to count (the counter sees only the
    # enclosure's, tested apart), so the row leaves them blank.
    tests: int | float = counts.triangle_tests if accel != "rayquery" else float("nan")
    stats = renderer.scene_stats()
    proven = {"enclosure": stats.enclosure_skip_applied, "backfaces": stats.backface_skip_applied,
              "occluded": stats.occluded_skip_applied,
              "lightbackfaces": stats.light_backface_skip_applied}  # fmt: skip
    applied = [s for s in cfg.skips if proven.get(s, 1)]
    frame_ms = float(np.median(t.wall_ms))
    shadow_ms = float(np.median(t.shadow_ms))
    return {
        "passes": "+".join(t.passes),
        **{f"{name}_ms": float(np.median(ms)) for name, ms in t.passes.items()},
        "skips": "+".join(sorted(applied)) or "-",
        "map_faces_skipped": stats.skipped_faces if cfg.shadows != "rays" else "",
        "map_triangles": stats.map_triangles if cfg.shadows != "rays" else "",
        "occluded_objects": stats.occluded_objects if "occluded" in applied else "",
        # A pixel whose loops the driver cut short has a wrong shadow factor: the row is invalid.
        "status": "ok" if counts.truncated_pixels == 0 else "truncated",
        "truncated_pixels": counts.truncated_pixels,
        "frames": spec.frames,
        "warmup": spec.warmup,
        "fps": 1000.0 / frame_ms,
        "frame_ms": frame_ms,
        "frame_ms_p5": float(np.percentile(t.wall_ms, 5)),
        "frame_ms_p95": float(np.percentile(t.wall_ms, 95)),
        "gpu_ms": float(np.median(t.gpu_ms)),
        "shadow_rays": rays,
        "rays_cast": counts.rays_cast,
        "mrays_per_s": rays / (shadow_ms * 1e3) if shadow_ms > 0 else float("nan"),
        "ray_triangle_tests": tests,
        "gtests_per_s": tests / (shadow_ms * 1e6) if shadow_ms > 0 else float("nan"),
        "pipeline_ms": pipeline_ms,
        "first_frame_ms": first_frame_ms,
        "upload_ms": upload_ms,
        "bvh_build_ms": stats.bvh_build_ms if accel == "bvh" else float("nan"),
        "bvh_nodes": stats.bvh_nodes if accel == "bvh" else "",
        "bvh_depth": stats.bvh_depth if accel == "bvh" else "",
        "as_build_ms": stats.as_build_ms if accel == "rayquery" else float("nan"),
        "grid_build_ms": stats.grid_build_ms if accel == "grid" else float("nan"),
        "grid_cells": stats.grid_cells if accel == "grid" else "",
        "device_peak_mib": stats.device_peak_bytes / 2**20,
    }


def case_identity(
    device: DeviceInfo, scene: Scene, *, step: int, width: int, height: int, accel: str, requested: str,
    spec: SweepSpec,
) -> dict[str, object]:  # fmt: skip
    """The half of a row that says what was run, shared by measured and refused rows."""
    return {
        "device": device.name,
        "driver": device.driver,
        "width": width,
        "height": height,
        "step": step,
        "scene": scene.name,
        "scene_seed": "" if scene.placement_seed is None else scene.placement_seed,
        "triangles": scene.triangle_count,
        "accel": accel,
        "accel_requested": requested,
        **identity(spec.case_options(accel)),  # the case's mode, not the sweep's first
    }


# A case of a sweep: (step, width, height, accel as asked for). A mesh sweep's step is 0.
CaseKey = tuple[int, int, int, str]
NOT_RUN = "not run: interrupted"  # the status of a case an interrupted sweep never measured


def case_key(row: Mapping[str, object]) -> CaseKey:
    return int(str(row["step"])), int(str(row["width"])), int(str(row["height"])), str(row["accel_requested"])


class SweepInterrupted(Exception):
    """A sweep stopped by SIGINT or SIGTERM: every case's row, those it never measured marked
    NOT_RUN. `signal` is the signal's number."""

    def __init__(self, rows: list[dict[str, object]], signal: int) -> None:
        super().__init__(f"interrupted after {sum(r['status'] != NOT_RUN for r in rows)} of {len(rows)} cases")
        self.rows = rows
        self.signal = signal


def run_sweep(
    renderer: Renderer,
    scenes: Sequence[tuple[int, Callable[[], Scene]]],
    spec: SweepSpec,
    *,
    done: Mapping[CaseKey, dict[str, object]] | None = None,
    on_case: Callable[[str], None] | None = None,
    on_done: Callable[[], None] | None = None,
    on_choice: Callable[[str], None] | None = None,
) -> list[dict[str, object]]:
    """Scenes are (step, factory) pairs, built and uploaded once each, then swept over
    resolutions x accel modes. `done` holds rows of cases measured before (bench --resume): they
    are kept as they are, not run again. Raises SweepInterrupted on SIGINT or SIGTERM."""
    done = done or {}
    stamp = {"heap": renderer.heap, "commit": source_commit(), "date": utc_now()}
    keys = [(step, w, h, req) for step, _ in scenes for w, h in spec.resolutions for req in spec.accels]
    rows: dict[CaseKey, dict[str, object]] = {}
    try:
        for step, make_scene in scenes:
            todo = [k for k in keys if k[0] == step and k not in done]
            if not todo:
                continue
            scene = make_scene()
            upload_ms = upload(renderer, scene)
            for key in todo:
                _, width, height, requested = key
                accel = requested
                if requested == "auto":
                    accel, note = choose_accel(renderer, scene, width, height, spec.options,
                                               frames=spec.warmup + spec.frames)  # fmt: skip
                    if on_choice:
                        on_choice(note)
                if on_case:
                    on_case(f"{scene.name} {width}x{height} {accel}")
                identity = case_identity(renderer.device, scene, step=step, width=width, height=height,
                                         accel=accel, requested=requested, spec=spec)  # fmt: skip
                try:
                    measured = run_case(renderer, scene, step=step, width=width, height=height, accel=accel,
                                        spec=spec, upload_ms=upload_ms)  # fmt: skip
                except NativeError as e:
                    if e.status != HVK_ERROR_UNSUPPORTED:
                        raise
                    # Beyond what this device can run correctly (e.g. lavapipe's loop cap): a
                    # row that says so, with no figures, rather than a wrong one or none.
                    measured = {"status": f"refused: {e}"}
                rows[key] = {**identity, **measured, **stamp}
                if on_done:
                    on_done()
    except KeyboardInterrupt as e:
        missing = {k: _not_run(renderer.device, k, spec) for k in keys if k not in done and k not in rows}
        raise SweepInterrupted([{**done, **rows, **missing}[k] for k in keys], getattr(e, "signal", 2)) from None
    return [{**done, **rows}[k] for k in keys]


def _not_run(device: DeviceInfo, key: CaseKey, spec: SweepSpec) -> dict[str, object]:
    step, width, height, requested = key
    return {"device": device.name, "driver": device.driver, "width": width, "height": height, "step": step,
            "accel_requested": requested, **identity(spec.case_options(requested)), "status": NOT_RUN,
            "frames": spec.frames,
            "warmup": spec.warmup}  # fmt: skip
