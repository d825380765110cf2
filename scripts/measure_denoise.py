"""What the denoise pass buys and costs: the measurements behind the README's denoising section,
each written to results/ with the device, driver and commit columns.

    .venv/bin/python scripts/measure_denoise.py cost                      # results/denoise-cost.csv
    .venv/bin/python scripts/measure_denoise.py accuracy --view thesis-step4   # the tuned view
    .venv/bin/python scripts/measure_denoise.py accuracy --view thesis-step6 --samplers sobol   # views not tuned on
    .venv/bin/python scripts/measure_denoise.py accuracy --view cylinder
    .venv/bin/python scripts/measure_denoise.py summary                   # results/denoise-summary.{csv,md}
    .venv/bin/python scripts/measure_denoise.py all                       # the four above, in order

cost: the shadow pass of the plain frame against the variants a denoiser runs (atrous: the outputs
with first hits; aaf: with closest hits) and the denoise pass itself, interleaved round by round in
one process (medians after a warm-up frame), at 320x240 on the accuracy view for spp 4, 16, 64.

accuracy: `hybridvk accuracy`'s sweep (hybrid_vk.measure.accuracy) on one view at 320x240 with 8
seeds per configuration against the converged reference (4096 cone samples per pixel per scramble,
its own scrambles: never the samples it judges): samplers cone, stratified, sobol; undenoised at
spp 1..256, adaptive 0 and 16; denoised at spp 1..64: on the tuned view (thesis step 4) aaf at every
MU_SWEEP strength and atrous at every ATROUS_MUS one, there choosing the default strength (the
smallest mu whose RMS penumbra bias stays <= 0.005 at every spp 4..64 of every sampler); on the
views not looked at while tuning (thesis step 6, a cylinder placed as a user mesh) aaf at the default
and the MU_SWEEP strengths either side of it, atrous at its nominal 2. Writes
results/denoise-accuracy-<view>.csv and its figures (error vs time with the Pareto front, error vs
spp, the strips at equal time).

summary: the denoiser's targets, per view, from those CSVs and the cost CSV: equal error (RMSE <=
0.02, 0.01: the best denoised time over the best undenoised one, target <= 1/4), equal time
(penumbra RMSE of the default strength at spp 4..16 over the undenoised one of the same sampler at
the same time, interpolated log-log; target <= 1/2), the RMS penumbra bias at the default strength
(target <= 0.005), the contact band at equal time (target <= 1), the denoise pass against the
spp-16 shadow pass (target <= 1/2). Writes results/denoise-summary.csv and .md.

Timing on a shared machine is noisy: rerun on an idle one; every ratio here is within one process.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hybrid_vk import metrics
from hybrid_vk.files import atomic_write
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import accuracy
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, Renderer
from hybrid_vk.options import RayOptions
from hybrid_vk.provenance import source_commit, utc_now
from hybrid_vk.references.converged import converged_reference
from hybrid_vk.reports import accuracy_plots
from hybrid_vk.reports.tables import write_csv
from hybrid_vk.scene import Scene, thesis_scene

RESULTS = Path("results")
WIDTH, HEIGHT = 320, 240
SAMPLERS = ("cone", "stratified", "sobol")
SPPS = (1, 2, 4, 8, 16, 32, 64, 128, 256)
DENOISED_SPPS = (1, 2, 4, 8, 16, 32, 64)  # past 64 the undenoised sweep already reaches RMSE 0.01
MU_SWEEP = (0.75, 1.0, 1.5, 2.0, 3.0)  # aaf strengths swept on the tuned view
ATROUS_MUS = (1.0, 2.0, 4.0)
DEFAULT_MU = RayOptions().denoise_mu
ATROUS_NOMINAL_MU = 2.0  # SVGF's sigma_l = 4
SEEDS, REFERENCE_SAMPLES = 8, 4096
# Times come from a phase of their own after the scoring: every configuration timed in each of
# TIMING_ROUNDS round-robin rounds over the whole sweep (a warm-up frame, then TIMING_FRAMES), the
# medians over all of them, so a drift in the machine's load spreads over every row alike.
TIMING_ROUNDS, TIMING_FRAMES = 3, 2
TUNED = "thesis-step4"
F64 = npt.NDArray[np.float64]


def _cylinder() -> Scene:
    """A user mesh: trimesh's 16-sided cylinder, stood upright (it has 64 faces, so place_mesh keeps it
    one closed convex object, which the converged reference tests as a solid; a torus's 2048
    faces, tested one by one, would take the reference hours at 320x240)."""
    import trimesh

    c = trimesh.creation.cylinder(radius=0.5, height=1.4, sections=16)
    upright = c.vertices[:, [0, 2, 1]] * np.array([1.0, 1.0, -1.0])  # z up -> y up, still right-handed
    return place_mesh(upright, c.faces, name="cylinder")


VIEWS: dict[str, Callable[[], Scene]] = {
    "thesis-step4": lambda: thesis_scene(4),
    "thesis-step6": lambda: thesis_scene(6),
    "cylinder": _cylinder,
}


def _stamp(r: Renderer) -> dict[str, object]:
    return {"device": r.device.name, "driver": r.device.driver, "commit": source_commit(), "date": utc_now()}


# ---- cost ----

COST_COLUMNS = ["device", "driver", "width", "height", "scene", "accel", "sampler", "spp", "variant", "rounds",
                "frames", "shadow_ms", "denoise_ms", "shadow_ms_vs_plain", "denoise_ms_vs_plain_shadow",
                "commit", "date"]  # fmt: skip
VARIANTS = {"plain": "none", "outputs, first hit (atrous)": "atrous", "outputs, closest hit (aaf)": "aaf"}


def measure_cost(rounds: int, frames: int) -> Path:
    scene = thesis_scene(4)
    rows: list[dict[str, object]] = []
    with Renderer() as r:
        upload(r, scene)
        stamp = _stamp(r)
        for spp in (4, 16, 64):
            base = frame_config(scene, WIDTH, HEIGHT, spp=spp, accel="bvh", sampler="sobol")
            times: dict[str, dict[str, list[float]]] = {v: {"shadow": [], "denoise": []} for v in VARIANTS}
            for _ in range(rounds):
                for variant, mode in VARIANTS.items():
                    r.configure(replace(base, denoise=mode))
                    r.render(1)  # lavapipe compiles at first use
                    t = r.render(frames)
                    times[variant]["shadow"] += list(t.shadow_ms)
                    times[variant]["denoise"] += list(t.passes.get("denoise", []))
            plain = float(np.median(times["plain"]["shadow"]))
            for variant in VARIANTS:
                shadow = float(np.median(times[variant]["shadow"]))
                denoise_ms = float(np.median(times[variant]["denoise"])) if times[variant]["denoise"] else 0.0
                rows.append({"width": WIDTH, "height": HEIGHT, "scene": scene.name, "accel": "bvh",
                             "sampler": "sobol", "spp": spp, "variant": variant, "rounds": rounds, "frames": frames,
                             "shadow_ms": shadow, "denoise_ms": denoise_ms, "shadow_ms_vs_plain": shadow / plain,
                             "denoise_ms_vs_plain_shadow": denoise_ms / plain, **stamp})  # fmt: skip
                print(f"spp {spp:3d} {variant:28s} shadow {shadow:8.1f} ms ({shadow / plain:.3f}x plain), "
                      f"denoise {denoise_ms:6.1f} ms ({denoise_ms / plain:.3f}x the plain shadow pass)")  # fmt: skip
    path = RESULTS / "denoise-cost.csv"
    write_csv(rows, path, COST_COLUMNS)
    return path


# ---- accuracy ----

EXTRA_COLUMNS = ["view", "tuned", "contact_pixels", "silhouette_pixels", "timing"]


def measure_accuracy(view: str, samplers: tuple[str, ...] = SAMPLERS) -> Path:
    """The sweep on one view; `samplers` a subset of SAMPLERS to shorten a run on a view not tuned on
    (each sampler's rows are complete on their own: its equal-error and equal-time figures)."""
    scene = VIEWS[view]()
    if view == TUNED:
        modes = [
            *accuracy.denoisers(["aaf"], sorted({*MU_SWEEP, DEFAULT_MU})),
            *accuracy.denoisers(["atrous"], ATROUS_MUS),
        ]
    else:  # the tuned strengths, and the aaf ones either side, to see whether the choice carries over
        i = MU_SWEEP.index(DEFAULT_MU)
        modes = [*accuracy.denoisers(["aaf"], MU_SWEEP[max(0, i - 1) : i + 2]), ("atrous", ATROUS_NOMINAL_MU)]
    raw = accuracy.AccuracySpec(width=WIDTH, height=HEIGHT, spps=SPPS, samplers=samplers, adaptives=(0, 16),
                                seeds=SEEDS, frames=1)  # fmt: skip
    # One (sampler, spp) at a time, undenoised then denoised: the rows a comparison pairs are timed
    # minutes apart at most, not an hour, on a machine whose load drifts.
    specs = [replace(raw, samplers=[sampler], spps=[spp]) for sampler in samplers for spp in SPPS]
    specs += [replace(raw, samplers=[sampler], spps=[spp], adaptives=(0,), denoisers=modes)
              for sampler in samplers for spp in DENOISED_SPPS]  # fmt: skip
    specs.sort(key=lambda spec: (samplers.index(spec.samplers[0]), spec.spps[0], spec.denoisers[0][0] != "none"))
    with Renderer() as r:
        upload(r, scene)
        surface = accuracy.render_surface(r, scene, raw)
        ref = converged_reference(scene, surface.position, surface.normal, samples=REFERENCE_SAMPLES)
        print(f"{view}: reference {ref.samples} samples, RMS error {ref.error_rms:.1e}", file=sys.stderr)
        regions = metrics.regions(ref.factor, surface.position, surface.normal, scene.triangles(), scene.light.center)
        total = sum(len(accuracy.cases(spec)) for spec in specs)
        done = [0]

        def progress(label: str) -> None:
            done[0] += 1
            print(f"  {done[0]}/{total}: {label}", file=sys.stderr, flush=True)

        rows: list[accuracy.AccuracyRow] = []
        images = accuracy.SweepImages()
        for spec in specs:
            got, got_images = accuracy.run_accuracy(r, scene, spec, surface=surface, reference=ref.factor,
                                                    on_case=progress, regions=regions)  # fmt: skip
            rows += got
            images.shadow.update(got_images.shadow)
        rows.sort(key=lambda row: (row.sampler, row.denoise, -1 if row.denoise == "none" else row.denoise_mu,
                                   row.adaptive, row.spp))  # fmt: skip
        rows, _ = retime(r, scene, rows)
        stamp = _stamp(r)
    write_view(view, scene, rows=rows, images=images, reference=ref.factor, regions=regions,
               reference_error=ref.error_rms, stamp=stamp)  # fmt: skip
    return RESULTS / f"denoise-accuracy-{view}.csv"


def _config(scene: Scene, case: accuracy.Case) -> FrameConfig:
    """The frame the sweep scored `case` with, at its first seed."""
    spec = accuracy.AccuracySpec(width=WIDTH, height=HEIGHT, spps=[case.spp], samplers=[case.sampler])
    return frame_config(scene, WIDTH, HEIGHT, spec.case_options(case))


def retime(r: Renderer, scene: Scene, rows: list[accuracy.AccuracyRow]) -> tuple[list[accuracy.AccuracyRow],
                                                                                  accuracy.SweepImages]:  # fmt: skip
    """The rows with their times from TIMING_ROUNDS round-robin rounds (alternating direction) over
    all of them, and each row's first-seed image (rendered in the first round)."""
    cases = [accuracy.case_of(row) for row in rows]
    shadow: dict[int, list[float]] = {i: [] for i in range(len(cases))}
    denoise: dict[int, list[float]] = {i: [] for i in range(len(cases))}
    images = accuracy.SweepImages()
    for k in range(TIMING_ROUNDS):
        order = range(len(cases)) if k % 2 == 0 else range(len(cases) - 1, -1, -1)
        for i in order:
            r.configure(_config(scene, cases[i]))
            r.render(1)  # lavapipe compiles at first use
            if k == 0:
                images.shadow[cases[i]] = r.read_shadow()
            t = r.render(TIMING_FRAMES)
            shadow[i] += list(t.shadow_ms)
            denoise[i] += list(t.passes.get("denoise", np.zeros(TIMING_FRAMES)))
        print(f"  timing round {k + 1}/{TIMING_ROUNDS} done", file=sys.stderr, flush=True)
    out = []
    for i, row in enumerate(rows):
        s_ms, d_ms = np.array(shadow[i]), np.array(denoise[i])
        total = s_ms + d_ms
        out.append(
            replace(
                row,
                frames=len(total),
                shadow_ms=float(np.median(s_ms)),
                shadow_ms_p5=float(np.percentile(s_ms, 5)),
                shadow_ms_p95=float(np.percentile(s_ms, 95)),
                denoise_ms=float(np.median(d_ms)),
                time_ms=float(np.median(total)),
                time_ms_p5=float(np.percentile(total, 5)),
                time_ms_p95=float(np.percentile(total, 95)),
            )
        )
    return out, images


def write_view(view: str, scene: Scene, *, rows: list[accuracy.AccuracyRow], images: accuracy.SweepImages,
               reference: F64, regions: dict[str, npt.NDArray[np.bool_]], reference_error: float,
               stamp: dict[str, object]) -> None:  # fmt: skip
    """The view's CSV (provenance columns first) and figures."""
    raw = accuracy.AccuracySpec(width=WIDTH, height=HEIGHT, spps=SPPS, samplers=SAMPLERS)
    provenance = {**stamp, "view": view, "tuned": view == TUNED, "width": WIDTH, "height": HEIGHT,
                  "step": int(view.removeprefix("thesis-step")) if view.startswith("thesis") else 0,
                  "scene": scene.name, "triangles": scene.triangle_count, "accel": "bvh", "primary": "raster",
                  "intersect": raw.base.intersect, "origin": raw.base.origin,
                  "skips": "+".join(raw.base.resolved_skips()) or "-", "seed": raw.base.seed,
                  "reference_samples": REFERENCE_SAMPLES, "reference_error_rms": reference_error,
                  "timing": f"{TIMING_ROUNDS} round-robin rounds x (1 warm-up + {TIMING_FRAMES} frames)",
                  "penumbra_pixels": int(regions["penumbra"].sum()), "contact_pixels": int(regions["contact"].sum()),
                  "silhouette_pixels": int(regions["silhouette"].sum())}  # fmt: skip
    base = RESULTS / f"denoise-accuracy-{view}"
    write_csv([provenance | asdict(row) for row in rows], base.with_suffix(".csv"),
              EXTRA_COLUMNS + accuracy.ACCURACY_COLUMNS)  # fmt: skip
    budget = next(r.time_ms for r in rows if (r.sampler, r.spp, r.adaptive, r.denoise) == ("sobol", 16, 0, "none"))
    title = (f"{view} ({'tuned' if view == TUNED else 'not tuned on'}) {WIDTH}x{HEIGHT}, bvh, {SEEDS} seeds; "
             f"{stamp['device']} ({stamp['driver']}), commit {stamp['commit']}")  # fmt: skip
    accuracy_plots.write_figures(rows, images, reference, base, budget=budget, title=title)
    print(accuracy.equal_error_table(rows))


def retime_view(view: str) -> None:
    """Retimes a finished sweep's CSV (round-robin, as measure_accuracy does) and redraws its figures."""
    scene = VIEWS[view]()
    rows, _ = _load_rows(RESULTS / f"denoise-accuracy-{view}.csv")
    with Renderer() as r:
        upload(r, scene)
        surface = accuracy.render_surface(r, scene, accuracy.AccuracySpec(width=WIDTH, height=HEIGHT, spps=[1],
                                                                          samplers=["cone"]))  # fmt: skip
        ref = converged_reference(scene, surface.position, surface.normal, samples=REFERENCE_SAMPLES)
        regions = metrics.regions(ref.factor, surface.position, surface.normal, scene.triangles(), scene.light.center)
        rows, images = retime(r, scene, rows)
        stamp = _stamp(r)
    write_view(view, scene, rows=rows, images=images, reference=ref.factor, regions=regions,
               reference_error=ref.error_rms, stamp=stamp)  # fmt: skip


# ---- summary ----


def _load_rows(path: Path) -> tuple[list[accuracy.AccuracyRow], dict[str, str]]:
    names = {f for f in accuracy.AccuracyRow.__dataclass_fields__}
    with open(path) as fh:
        raw = list(csv.DictReader(fh))
    rows = []
    for d in raw:
        kwargs: dict[str, object] = {}
        for k in names:
            if k not in d:  # a column added after the file was written: the field's default
                continue
            kind = accuracy.AccuracyRow.__dataclass_fields__[k].type
            kwargs[k] = d[k] if kind == "str" else int(d[k]) if kind == "int" else float(d[k] or "nan")
        rows.append(accuracy.AccuracyRow(**kwargs))  # type: ignore[arg-type]
    return rows, raw[0]


SUMMARY_COLUMNS = ["view", "tuned", "target", "sampler", "spp", "denoise", "denoise_mu", "raw", "denoised", "ratio",
                   "threshold", "met", "detail", "device", "driver", "commit", "date"]  # fmt: skip


def default_mu(rows: list[accuracy.AccuracyRow], limit: float = 0.005) -> float:
    """The tuning rule: the smallest aaf strength whose RMS penumbra bias stays <= limit at every
    spp 4..64 of every sampler (the most filtering the bias target allows)."""
    ok = [mu for mu in sorted({r.denoise_mu for r in rows if r.denoise == "aaf"})
          if all(r.bias_penumbra <= limit for r in rows if r.denoise == "aaf" and r.denoise_mu == mu
                 and 4 <= r.spp <= 64)]  # fmt: skip
    return ok[0] if ok else math.nan


def nominal_mu(denoise: str) -> float:
    """The strength a denoiser's targets are judged at: the package default for aaf (tuned on the
    tuned view), SVGF's own for atrous."""
    return DEFAULT_MU if denoise == "aaf" else ATROUS_NOMINAL_MU


Where = dict[str, object]


def _entry(target: str, threshold: float, raw: float, den: float, *, where: Where, detail: str = "",
           absolute: bool = False) -> dict[str, object]:  # fmt: skip
    """One summary row: the denoised figure against the raw one (their ratio) or, `absolute`, alone."""
    ratio = den / raw if raw else math.nan
    value = den if absolute else ratio
    return {"target": target, "raw": raw, "denoised": den, "ratio": ratio, "threshold": threshold,
            "met": value <= threshold if math.isfinite(value) else "n/a", "detail": detail, **where}  # fmt: skip


def _equal_error(rows: list[accuracy.AccuracyRow]) -> list[dict[str, object]]:
    out = []
    for target in (0.02, 0.01):
        best_raw = accuracy.cheapest(rows, target, denoise="none")
        raw_ms = best_raw.time_ms if best_raw else math.nan
        for mode in ("aaf", "atrous"):
            every = [r for r in rows if r.denoise == mode]
            nominal = [r for r in every if r.denoise_mu == nominal_mu(mode)]
            for label, sel in (("any mu", every), (f"mu {nominal_mu(mode):g}", nominal)):
                best = accuracy.cheapest(sel, target)
                where: Where = {"denoise": mode}
                if best:
                    where |= {"sampler": best.sampler, "spp": best.spp, "denoise_mu": best.denoise_mu}
                detail = (f"best undenoised {best_raw.label if best_raw else 'none'}, best {mode} "
                          f"{best.label if best else 'none'}; time = shadow + denoise, ms")  # fmt: skip
                out.append(_entry(f"equal error: RMSE <= {target}, {mode} {label}", 0.25, raw_ms,
                                  best.time_ms if best else math.nan, where=where, detail=detail))  # fmt: skip
    return out


def view_summary(rows: list[accuracy.AccuracyRow], first: dict[str, str]) -> list[dict[str, object]]:
    """The denoiser's targets on one view's sweep."""
    out: list[dict[str, object]] = []
    if first["view"] == TUNED:
        out.append({"target": "default strength (tuning rule)", "denoise": "aaf", "denoise_mu": default_mu(rows),
                    "detail": "smallest mu with RMS penumbra bias <= 0.005 at spp 4..64 of every sampler; "
                    f"the package default is {DEFAULT_MU:g}"})  # fmt: skip
    out += _equal_error(rows)
    for r in rows:
        if r.denoise == "none" or r.denoise_mu != nominal_mu(r.denoise) or not 4 <= r.spp <= 64:
            continue
        where: Where = {"sampler": r.sampler, "spp": r.spp, "denoise": r.denoise, "denoise_mu": r.denoise_mu}
        ref_error = float(first["reference_error_rms"])
        detail = f"variance {r.variance_penumbra:.2e}; the reference's own RMS error {ref_error:.1e}"
        out.append(_entry("RMS penumbra bias", 0.005, math.nan, r.bias_penumbra, where=where, detail=detail,
                          absolute=True))  # fmt: skip
        if r.adaptive or r.spp > 16:
            continue
        raw_pen = accuracy.raw_at_equal_time(rows, r, "rmse_penumbra")
        out.append(_entry("equal time: penumbra RMSE", 0.5, raw_pen, r.rmse_penumbra, where=where,
                          detail=f"undenoised at {r.time_ms:.1f} ms, log-log interpolated"))  # fmt: skip
        raw_contact = accuracy.raw_at_equal_time(rows, r, "rmse_contact")
        out.append(_entry("equal time: contact-band RMSE", 1.0, raw_contact, r.rmse_contact, where=where,
                          detail=f"{first['contact_pixels']} contact pixels"))  # fmt: skip
        same = next(x for x in rows if (x.sampler, x.spp, x.adaptive, x.denoise) == (r.sampler, r.spp, 0, "none"))
        out.append(_entry("same spp: contact-band RMSE", 1.0, same.rmse_contact, r.rmse_contact, where=where,
                          detail="the filter alone, at no time cost"))  # fmt: skip
    return out


def cost_summary(cost: list[dict[str, str]]) -> list[dict[str, object]]:
    out: list[dict[str, object]] = []
    plain16 = next(float(c["shadow_ms"]) for c in cost if c["spp"] == "16" and c["variant"] == "plain")
    for c in cost:
        if c["variant"] == "plain":
            continue
        shadow, vs_plain = float(c["shadow_ms"]), float(c["shadow_ms_vs_plain"])
        out.append(
            {
                "target": f"shadow pass, {c['variant']}, vs plain",
                "spp": c["spp"],
                "raw": shadow / vs_plain,
                "denoised": shadow,
                "ratio": vs_plain,
                "detail": "the denoiser's share of the shadow pass",
            }
        )
        if c["spp"] == "16":
            mode = "aaf" if "aaf" in c["variant"] else "atrous"
            out.append(_entry("denoise pass vs spp-16 shadow pass", 0.5, plain16, float(c["denoise_ms"]),
                              where={"denoise": mode, "spp": 16}))  # fmt: skip
    stamp = {k: cost[0][k] for k in ("device", "driver", "commit", "date")}
    return [{"view": "thesis-step4", "tuned": True, **row, **stamp} for row in out]


def summarize(views: list[str]) -> Path:
    out: list[dict[str, object]] = []
    for view in views:
        path = RESULTS / f"denoise-accuracy-{view}.csv"
        if not path.exists():
            print(f"summary: no {path}; run `accuracy --view {view}` first", file=sys.stderr)
            continue
        rows, first = _load_rows(path)
        stamp = {k: first[k] for k in ("device", "driver", "commit", "date")}
        out += [{"view": view, "tuned": view == TUNED, **row, **stamp} for row in view_summary(rows, first)]
    cost_path = RESULTS / "denoise-cost.csv"
    if cost_path.exists():
        with open(cost_path) as fh:
            out += cost_summary(list(csv.DictReader(fh)))
    path = RESULTS / "denoise-summary.csv"
    write_csv(out, path, SUMMARY_COLUMNS)
    text = _markdown(out)

    def write(tmp: Path) -> None:
        tmp.write_text(text)

    atomic_write(path.with_suffix(".md"), write)
    print(text)
    return path


def _markdown(rows: list[dict[str, object]]) -> str:
    def cell(v: object) -> str:
        if isinstance(v, float):
            return "-" if math.isnan(v) else f"{v:.4g}"
        return str(v)

    cols = ["view", "target", "sampler", "spp", "denoise", "denoise_mu", "raw", "denoised", "ratio", "threshold",
            "met", "detail"]  # fmt: skip
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("cost")
    c.add_argument("--rounds", type=int, default=5)
    c.add_argument("--frames", type=int, default=5)
    a = sub.add_parser("accuracy")
    a.add_argument("--view", choices=list(VIEWS), required=True)
    a.add_argument("--samplers", default=",".join(SAMPLERS), help="a subset of " + ",".join(SAMPLERS))
    t = sub.add_parser("retime", help="retime a finished sweep's CSV and redraw its figures")
    t.add_argument("--view", choices=list(VIEWS), required=True)
    s = sub.add_parser("summary")
    s.add_argument("--views", default=",".join(VIEWS))
    sub.add_parser("all")
    args = ap.parse_args()
    RESULTS.mkdir(exist_ok=True)
    if args.what in ("cost", "all"):
        measure_cost(getattr(args, "rounds", 5), getattr(args, "frames", 5))
    if args.what == "accuracy":
        samplers = tuple(args.samplers.split(","))
        if not samplers or not set(samplers) <= set(SAMPLERS):
            ap.error(f"--samplers: a comma-separated subset of {','.join(SAMPLERS)}")
        measure_accuracy(args.view, samplers)
    if args.what == "retime":
        retime_view(args.view)
    if args.what == "all":
        for view in VIEWS:
            measure_accuracy(view)
    if args.what in ("summary", "all"):
        summarize(args.views.split(",") if args.what == "summary" else list(VIEWS))


if __name__ == "__main__":
    main()
