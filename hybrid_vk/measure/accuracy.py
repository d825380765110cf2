"""The speed-accuracy sweep of `hybridvk accuracy`: every (sampler, spp, adaptive, denoiser) of the
rays, and every (map size, taps) of each shadow-map technique, rendered with several seeds, timed,
and scored against the converged reference.

Timing and error come from the same configurations: the first seed's frames are timed (a warm-up
frame, then the median of `frames`); every seed's image is scored. All rows of one sweep share one
G-buffer (the raster pass depends on neither the sampler nor the shadow technique), so they are
scored on the same pixels. A row's time is its technique's, frame by frame (`time_ms`): the shadow
pass, plus the map pass for a shadow map, plus the denoise pass for a denoised row. A denoised
configuration's shadow pass is the variant that writes the denoiser's inputs (with the AAF filter,
closest-hit traversal), so that cost is charged to it too. A denoiser and a shadow map are biased
techniques: their rows carry the bias (over seeds) beside the error, by region.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from .. import metrics
from ..frame import frame_config
from ..native import Renderer
from ..options import RayOptions
from ..scene import Scene

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

ACCURACY_COLUMNS = [
    "device", "driver", "width", "height", "step", "scene", "scene_seed", "triangles", "accel", "primary", "intersect",
    "origin", "skips",
    "shadows", "sampler", "spp", "adaptive", "map_size", "map_taps", "denoise", "denoise_mu", "seed", "seeds", "frames",
    "time_ms", "time_ms_p5", "time_ms_p95", "shadow_ms", "shadow_ms_p5", "shadow_ms_p95", "map_ms",
    "map_faces_skipped", "denoise_ms", "rays_cast",
    "rmse", "psnr", "rmse_penumbra", "rmse_lit", "rmse_umbra", "rmse_contact", "rmse_silhouette",
    "bias", "bias2", "variance", "bias_penumbra", "variance_penumbra", "flip", "penumbra_flat",
    "reference_samples", "reference_error_rms", "penumbra_pixels", "commit", "date",
]  # fmt: skip

ERROR_TARGETS = (0.05, 0.02, 0.01)  # RMSE thresholds of the equal-error table
MAP_TECHNIQUES = ("map-hard", "map-pcf", "map-pcss")
# The shadow-map grid a sweep of the map techniques covers unless told otherwise (map-hard has no
# taps: one comparison).
MAP_SIZES = (256, 512, 1024, 2048, 4096)
MAP_TAPS = (4, 16, 64)


# The ray options a sweep varies, a list each; every other field of RayOptions is the sweep's
# `base`, whose seed is the first of the `seeds` consecutive sample seeds of each configuration.
SWEPT = ("spp", "sampler", "adaptive", "shadows", "map_size", "map_taps", "denoise", "denoise_mu")
RAW = ("none", math.nan)  # the denoiser of an undenoised row: none, no strength


def denoisers(modes: Sequence[str], mus: Sequence[float]) -> list[tuple[str, float]]:
    """The (denoise, denoise_mu) pairs of a sweep: none once (if asked), every other mode at every
    strength."""
    out: list[tuple[str, float]] = []
    for m in dict.fromkeys(modes):
        out.extend([RAW] if m == "none" else [(m, float(mu)) for mu in mus])
    return out


@dataclass(frozen=True)
class AccuracySpec:
    width: int
    height: int
    spps: Sequence[int]
    samplers: Sequence[str]
    adaptives: Sequence[int] = (0,)
    denoisers: Sequence[tuple[str, float]] = (RAW,)  # (denoise, denoise_mu) pairs of the rays: denoisers()
    seeds: int = 4  # seeds base.seed .. base.seed + seeds - 1 of each configuration, for error statistics
    frames: int = 3
    base: RayOptions = field(default_factory=lambda: RayOptions(accel="bvh"))
    shadows: Sequence[str] = ("rays",)  # rays and/or MAP_TECHNIQUES
    map_sizes: Sequence[int] = MAP_SIZES  # swept by each map technique
    map_taps: Sequence[int] = MAP_TAPS  # swept by map-pcf and map-pcss

    @property
    def accel(self) -> str:
        return self.base.accel

    def case_options(self, case: Case) -> RayOptions:
        """The options one case of the sweep renders with (every seed's, but the seed)."""
        if case.shadows == "rays":
            mu = self.base.denoise_mu if case.denoise == "none" else case.denoise_mu
            return replace(self.base, shadows="rays", spp=case.spp, sampler=case.sampler, adaptive=case.adaptive,
                           denoise=case.denoise, denoise_mu=mu)  # fmt: skip
        return replace(self.base, shadows=case.shadows, adaptive=0, map_size=case.map_size, map_taps=case.map_taps,
                       denoise="none")  # fmt: skip


@dataclass(frozen=True)
class Case:
    """One configuration of a sweep: rays (sampler, spp, adaptive, denoiser) or a shadow map (size,
    taps). An undenoised row's denoise_mu is -1 (a key must equal itself; the CSV says nan)."""

    shadows: str = "rays"
    sampler: str = "cone"
    spp: int = 1
    adaptive: int = 0
    map_size: int = 0
    map_taps: int = 0
    denoise: str = "none"
    denoise_mu: float = -1.0

    @property
    def label(self) -> str:
        if self.shadows != "rays":
            return f"{self.shadows} {self.map_size}" + (f" {self.map_taps} taps" if self.shadows != "map-hard" else "")
        adaptive = f" adaptive {self.adaptive}" if self.adaptive else ""
        denoise = "" if self.denoise == "none" else f" + {self.denoise} mu {self.denoise_mu:g}"
        return f"{self.sampler} spp {self.spp}{adaptive}{denoise}"


@dataclass(frozen=True)
class Surface:
    """The raster pass's view of the scene, shared by every row: G-buffer and composite colours."""

    position: F32
    normal: F32
    phong: F32
    ambient: F32


@dataclass(frozen=True)
class AccuracyRow:
    """One configuration (a Case): its times and its errors."""

    sampler: str  # "-" for a shadow map (then spp and adaptive are 0)
    spp: int
    adaptive: int
    seeds: int
    frames: int
    shadow_ms: float  # median of `frames` timed frames, first seed
    shadow_ms_p5: float
    shadow_ms_p95: float
    rays_cast: int  # first seed; below spp x surface pixels where adaptive sampling or the horizon skip saved rays
    rmse: float  # RMS over seeds and surface pixels
    psnr: float
    rmse_penumbra: float  # the same over pixels with 0 < reference < 1
    bias: float  # mean signed error
    bias2: float  # squared bias and variance of one estimate (from the spread over seeds)
    variance: float
    flip: float  # mean FLIP of each seed's composite against the reference's composite
    penumbra_flat: float  # penumbra pixels answered exactly 0 or 1 (adaptive sampling's misses show here)
    shadows: str = "rays"  # rays, or a shadow-map technique
    map_size: int = 0  # 0 with rays
    map_taps: int = 0
    map_ms: float = 0.0  # the map pass's median (0 with rays)
    map_faces_skipped: str = "-"  # cube faces not rendered ("-": none, or rays)
    denoise: str = "none"
    denoise_mu: float = math.nan  # nan: no denoiser
    denoise_ms: float = 0.0  # median denoise pass, first seed (0: none)
    time_ms: float = math.nan  # median of shadow + map + denoise over the timed frames: the row's cost
    time_ms_p5: float = math.nan
    time_ms_p95: float = math.nan
    rmse_lit: float = math.nan  # metrics.regions: where the reference is 0, 1; a contact band; silhouettes
    rmse_umbra: float = math.nan
    rmse_contact: float = math.nan
    rmse_silhouette: float = math.nan
    bias_penumbra: float = math.nan  # RMS over penumbra pixels of the per-pixel bias (over seeds)
    variance_penumbra: float = math.nan  # mean over penumbra pixels of one estimate's variance

    def __post_init__(self) -> None:
        if math.isnan(self.time_ms):  # rows made with the shadow pass alone: the time is its
            object.__setattr__(self, "time_ms", self.shadow_ms)
            object.__setattr__(self, "time_ms_p5", self.shadow_ms_p5)
            object.__setattr__(self, "time_ms_p95", self.shadow_ms_p95)

    @property
    def case(self) -> Case:
        if self.shadows != "rays":
            return Case(self.shadows, "-", 0, 0, self.map_size, self.map_taps)
        mu = -1.0 if self.denoise == "none" else self.denoise_mu
        return Case(sampler=self.sampler, spp=self.spp, adaptive=self.adaptive, denoise=self.denoise, denoise_mu=mu)

    @property
    def label(self) -> str:
        return self.case.label

    @property
    def method(self) -> str:
        """The sampler, and the denoiser with its strength (or the map technique): one series of a plot."""
        if self.shadows != "rays":
            return self.shadows
        return self.sampler + ("" if self.denoise == "none" else f" + {self.denoise} mu {self.denoise_mu:g}")

    @property
    def family(self) -> str:
        """What a table groups rows by: the sampler for undenoised rays, "+ " and the denoiser for
        denoised ones, else the map technique."""
        if self.shadows != "rays":
            return self.shadows
        return self.sampler if self.denoise == "none" else f"+ {self.denoise}"


@dataclass
class SweepImages:
    """The first seed's shadow image of each row, keyed by its Case, for the strips."""

    shadow: dict[Case, F32] = field(default_factory=dict)

    def of(self, row: AccuracyRow) -> F32:
        return self.shadow[row.case]


def case_of(row: AccuracyRow) -> Case:
    return row.case


def cases(spec: AccuracySpec) -> list[Case]:
    """The sweep's configurations in order: for rays (sampler, denoiser, adaptive, spp), an adaptive
    first round below spp; for each map technique (size, taps), map-hard by size alone."""
    out: list[Case] = []
    for shadows in spec.shadows:
        if shadows == "rays":
            out += [
                Case(sampler=sampler, spp=spp, adaptive=adaptive, denoise=denoise,
                     denoise_mu=-1.0 if denoise == "none" else mu)
                for sampler in spec.samplers
                for denoise, mu in spec.denoisers
                for adaptive in spec.adaptives
                for spp in spec.spps
                if adaptive == 0 or adaptive < spp
            ]  # fmt: skip
        elif shadows == "map-hard":
            out += [Case(shadows, "-", 0, 0, size, 1) for size in spec.map_sizes]
        else:
            out += [Case(shadows, "-", 0, 0, size, taps) for taps in spec.map_taps for size in spec.map_sizes]
    return out


def render_surface(renderer: Renderer, scene: Scene, spec: AccuracySpec) -> Surface:
    renderer.configure(frame_config(scene, spec.width, spec.height, spec.base, spp=1))
    renderer.render(1)
    position, normal = renderer.read_gbuffer()
    phong, ambient = renderer.read_shading()
    return Surface(position, normal, phong, ambient)


def score(
    estimates: Sequence[F32], reference: F64, surface: Surface, reference_rgb: F32,
    regions: dict[str, npt.NDArray[np.bool_]] | None = None,
) -> dict[str, float]:  # fmt: skip
    """Metrics of one configuration from its per-seed images: RMS-over-seeds errors (over all
    surface pixels and over each of `regions`, metrics.regions), FLIP of each seed's composite
    averaged, and bias^2 / variance from the spread across seeds (also over the penumbra)."""
    pen = metrics.penumbra(reference)
    mse = float(np.mean([metrics.rmse(e, reference) ** 2 for e in estimates]))

    def region_rmse(mask: npt.NDArray[np.bool_]) -> float:
        return math.sqrt(float(np.mean([metrics.rmse(e, reference, mask) ** 2 for e in estimates])))

    by_region = {f"rmse_{name}": region_rmse(mask) for name, mask in (regions or {}).items() if name != "penumbra"}
    several = len(estimates) > 1
    bias2, variance = metrics.bias_variance(np.stack(estimates), reference) if several else (math.nan,) * 2
    bias2_pen, variance_pen = metrics.bias_variance(np.stack(estimates), reference, pen) if several else (math.nan,) * 2
    flat = float(np.mean([np.isin(e[pen], (0.0, 1.0)).mean() for e in estimates])) if pen.any() else math.nan
    flip = [metrics.flip(reference_rgb, metrics.composite(e, surface.phong, surface.ambient)) for e in estimates]
    return {
        "rmse": math.sqrt(mse),
        "psnr": metrics.psnr(math.sqrt(mse)),
        "rmse_penumbra": region_rmse(pen),
        **by_region,
        # An estimate of bias^2 can fall below 0 by chance where the bias is far below the noise.
        "bias_penumbra": math.sqrt(max(bias2_pen, 0.0)) if several else math.nan,
        "variance_penumbra": variance_pen,
        "bias": float(np.mean([metrics.bias(e, reference) for e in estimates])),
        "bias2": bias2,
        "variance": variance,
        "flip": float(np.mean(flip)),
        "penumbra_flat": flat,
    }


def run_accuracy(
    renderer: Renderer,
    scene: Scene,
    spec: AccuracySpec,
    *,
    surface: Surface,
    reference: F64,
    on_case: Callable[[str], None] | None = None,
    on_done: Callable[[], None] | None = None,
    regions: dict[str, npt.NDArray[np.bool_]] | None = None,
) -> tuple[list[AccuracyRow], SweepImages]:
    """The sweep's rows and first-seed images; `regions` (metrics.regions of this reference and
    surface) are computed here unless given."""
    reference_rgb = metrics.composite(reference, surface.phong, surface.ambient)
    if regions is None:
        regions = metrics.regions(reference, surface.position, surface.normal, scene.triangles(), scene.light.center)
    images = SweepImages()
    rows: list[AccuracyRow] = []
    for case in cases(spec):
        if on_case is not None:
            on_case(case.label)
        estimates: list[F32] = []
        shadow_ms = map_ms = denoise_ms = np.array([math.nan])
        rays_cast, skipped = 0, "-"
        options = spec.case_options(case)
        first = spec.base.seed
        for seed in range(first, first + spec.seeds):
            cfg = frame_config(scene, spec.width, spec.height, options, seed=seed)
            renderer.configure(cfg)
            renderer.render(1)  # the first frame of a configuration includes lavapipe's shader compile
            if seed == first:
                t = renderer.render(spec.frames)
                shadow_ms = t.shadow_ms
                map_ms = t.passes.get("map", np.zeros_like(shadow_ms))
                denoise_ms = t.passes.get("denoise", np.zeros_like(shadow_ms))
                rays_cast = renderer.count_tests().rays_cast
                if case.shadows != "rays":
                    skipped = renderer.scene_stats().skipped_faces
            estimates.append(renderer.read_shadow())  # the denoised factor when a denoiser is on
        images.shadow[case] = estimates[0]
        total = shadow_ms + map_ms + denoise_ms
        rows.append(
            AccuracyRow(
                shadows=case.shadows,
                sampler=case.sampler,
                spp=case.spp,
                adaptive=case.adaptive,
                map_size=case.map_size,
                map_taps=case.map_taps,
                seeds=spec.seeds,
                frames=spec.frames,
                shadow_ms=float(np.median(shadow_ms)),
                shadow_ms_p5=float(np.percentile(shadow_ms, 5)),
                shadow_ms_p95=float(np.percentile(shadow_ms, 95)),
                map_ms=float(np.median(map_ms)),
                map_faces_skipped=skipped,
                rays_cast=rays_cast,
                denoise=case.denoise,
                denoise_mu=math.nan if case.denoise == "none" else case.denoise_mu,
                denoise_ms=float(np.median(denoise_ms)),
                time_ms=float(np.median(total)),
                time_ms_p5=float(np.percentile(total, 5)),
                time_ms_p95=float(np.percentile(total, 95)),
                **score(estimates, reference, surface, reference_rgb, regions),
            )
        )
        if on_done is not None:
            on_done()
    return rows, images


def cheapest(
    rows: Sequence[AccuracyRow], target: float, family: str | None = None, *, denoise: str | None = None
) -> AccuracyRow | None:
    """The fastest row with RMSE <= target, of `family` (a sampler's undenoised rays, "+ aaf", a map
    technique) and of `denoise` (a mode, or "any" for every denoised row) where given, or None."""
    ok = [
        r for r in rows
        if r.rmse <= target and (family is None or r.family == family) and _denoised_as(r, denoise)
    ]  # fmt: skip
    return min(ok, key=lambda r: r.time_ms, default=None)


def _denoised_as(row: AccuracyRow, denoise: str | None) -> bool:
    return denoise is None or row.denoise == denoise or (denoise == "any" and row.denoise != "none")


def _families(rows: Sequence[AccuracyRow]) -> list[str]:
    return list(dict.fromkeys(r.family for r in rows))


def equal_error_table(rows: Sequence[AccuracyRow], targets: Sequence[float] = ERROR_TARGETS) -> str:
    """For each RMSE target: the cheapest configuration overall and per sampler, denoiser or map
    technique, how many times cheaper the best is than the thesis's sampler, and each denoiser's
    cheapest against the best undenoised configuration."""
    families = _families(rows)
    lines = ["equal error: the cheapest shadow technique reaching RMSE <= target (time: shadow + map + denoise pass)"]
    for target in targets:
        best = cheapest(rows, target)
        if best is None:
            lines.append(f"  RMSE <= {target}: no configuration reaches it")
            continue
        versus = ""
        if "thesis" in families:
            thesis = cheapest(rows, target, "thesis")
            versus = (
                "; the thesis sampler never reaches it"
                if thesis is None
                else f"; {thesis.time_ms / best.time_ms:.1f}x cheaper than the thesis sampler ({thesis.label})"
            )
        lines.append(f"  RMSE <= {target}: {best.label}, {best.time_ms:.1f} ms, RMSE {best.rmse:.4f}{versus}")
        raw = cheapest(rows, target, denoise="none")
        for family in families:
            r = cheapest(rows, target, family)
            ratio = ""
            if family.startswith("+ ") and r is not None and raw is not None:
                ratio = f", {r.time_ms / raw.time_ms:.2f}x the best undenoised time"
            lines.append(f"      {family:<11} " + ("never" if r is None else f"{r.label}, {r.time_ms:.1f} ms{ratio}"))
    return "\n".join(lines)


def equal_time_table(rows: Sequence[AccuracyRow], budgets: Sequence[float]) -> str:
    """For each time budget: the lowest RMSE of each sampler, denoiser or map technique within it."""
    lines = ["equal time: the lowest RMSE within a time budget (shadow + map + denoise pass)"]
    for budget in budgets:
        lines.append(f"  budget {budget:.1f} ms:")
        for family in _families(rows):
            best = min(
                (r for r in rows if r.family == family and r.time_ms <= budget), key=lambda r: r.rmse, default=None
            )
            lines.append(
                f"      {family:<11} " + ("none fits" if best is None else f"RMSE {best.rmse:.4f} ({best.label})")
            )
    return "\n".join(lines)


def time_budgets(rows: Sequence[AccuracyRow]) -> list[float]:
    """Budgets for the equal-time table: the plain cone sampler's times at spp 4, 16 and 64 where
    run, else the quartiles of all times."""
    cone = {r.spp: r.time_ms for r in rows if r.family == "cone" and r.adaptive == 0}
    budgets = [cone[s] for s in (4, 16, 64) if s in cone]
    if budgets:
        return budgets
    times = sorted(r.time_ms for r in rows)
    return [times[len(times) // 4], times[len(times) // 2], times[3 * len(times) // 4]]


def series(rows: Sequence[AccuracyRow]) -> dict[tuple[str, int, str, float], list[AccuracyRow]]:
    """The rays' rows by (sampler, adaptive, denoise, denoise_mu), each in spp order: the curves of
    a sweep."""
    out: dict[tuple[str, int, str, float], list[AccuracyRow]] = {}
    for r in rows:
        if r.shadows == "rays":
            c = r.case
            out.setdefault((c.sampler, c.adaptive, c.denoise, c.denoise_mu), []).append(r)
    return {k: sorted(v, key=lambda r: r.spp) for k, v in out.items()}


def series_slopes(rows: Sequence[AccuracyRow]) -> dict[tuple[str, int, str, float], float]:
    """Fitted log(penumbra RMSE) vs log(spp) slope of each series (denoised ones too)."""
    return {
        key: metrics.loglog_slope([r.spp for r in sel], [r.rmse_penumbra for r in sel])
        for key, sel in series(rows).items()
    }


def convergence_slopes(rows: Sequence[AccuracyRow]) -> dict[tuple[str, int], float]:
    """Fitted log(penumbra RMSE) vs log(spp) slope of each undenoised (sampler, adaptive) of the rays."""
    return {(k[0], k[1]): v for k, v in series_slopes(rows).items() if k[2] == "none"}


def at_time(rows: Sequence[AccuracyRow], time_ms: float, attr: str) -> float:
    """`attr` of a series (rows of one sampler, adaptive and denoiser) at `time_ms`, interpolated
    log-log between the two rows around it (nan outside the rows' times)."""
    pts = sorted((r.time_ms, float(getattr(r, attr))) for r in rows)
    for (t0, e0), (t1, e1) in itertools.pairwise(pts):
        if t0 <= time_ms <= t1 and min(t0, t1, e0, e1) > 0:
            f = 0.0 if t1 == t0 else math.log(time_ms / t0) / math.log(t1 / t0)
            return math.exp(math.log(e0) + f * (math.log(e1) - math.log(e0)))
    return math.nan


def raw_at_equal_time(rows: Sequence[AccuracyRow], row: AccuracyRow, attr: str) -> float:
    """`attr` of the undenoised rays of row's sampler and adaptive round at row's time."""
    raw = [r for r in rows if r.family == row.sampler and r.adaptive == row.adaptive]
    return at_time(raw, row.time_ms, attr)


def pareto_front(rows: Sequence[AccuracyRow]) -> list[AccuracyRow]:
    """Rows that no other row beats in both time and RMSE, fastest first."""
    front: list[AccuracyRow] = []
    for r in sorted(rows, key=lambda r: (r.time_ms, r.rmse)):
        if not front or r.rmse < front[-1].rmse:
            front.append(r)
    return front
