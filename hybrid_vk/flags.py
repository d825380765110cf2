"""The command line's ray-option flags, defined once (one per RayOptions field): render and bench
take one value of each; accuracy sweeps some of them (a list each) and takes one value of the rest.

A new ray option is a RayOptions field (options.py) and one Flag here.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .native import DENOISE_MODES, INTERSECTS, ORIGINS, PRIMARY_MODES, SAMPLERS, SHADOWS, SKIPS, TRAVERSALS
from .options import DEFAULT_SKIPS, RayOptions

MAX_SPP = 4096


class UsageError(Exception):
    """Bad command-line input; exit code 2."""


# ---- argument types: each raises UsageError naming the bad value ----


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


class one_of:
    """One of `allowed`; its choices show in --help."""

    def __init__(self, allowed: Sequence[str], what: str) -> None:
        self.allowed, self.what = list(allowed), what

    def __call__(self, text: str) -> str:
        if text not in self.allowed:
            raise UsageError(f"bad {self.what} {text!r}: choose from {', '.join(self.allowed)}")
        return text


def spp_list(text: str) -> list[int]:
    """'1,2,4' or a geometric run '1,2,4,...,256' (the ratio of the two values before '...')."""
    parts = [p.strip() for p in text.split(",")]
    if "..." in parts:
        i = parts.index("...")
        if i < 2 or i != len(parts) - 2:
            raise UsageError(f"--spp {text!r}: write a geometric run as a,b,...,z")
        head = [int_in(1, MAX_SPP, "--spp")(p) for p in parts[:i]]
        end = int_in(1, MAX_SPP, "--spp")(parts[-1])
        ratio = head[-1] // head[-2]
        if ratio < 2 or head[-2] * ratio != head[-1]:
            raise UsageError(f"--spp {text!r}: the values before '...' must grow by an integer ratio >= 2")
        values = head
        while values[-1] * ratio <= end:
            values.append(values[-1] * ratio)
        if values[-1] != end:
            raise UsageError(f"--spp {text!r}: {end} is not in the run {head[-2]}, {head[-1]}, ...")
    else:
        values = [int_in(1, MAX_SPP, "--spp")(p) for p in parts]
    if sorted(set(values)) != values:
        raise UsageError(f"--spp {text!r}: values must increase")
    return values


def int_list(lo: int, hi: int, what: str) -> Callable[[str], list[int]]:
    def parse(text: str) -> list[int]:
        return [int_in(lo, hi, what)(p.strip()) for p in text.split(",")]

    return parse


def positive_float(what: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise UsageError(f"bad {what} {text!r}: expected a number") from None
        if not (v > 0.0 and math.isfinite(v)):
            raise UsageError(f"bad {what} {text!r}: must be finite and > 0")
        return v

    return parse


def float_list(what: str) -> Callable[[str], list[float]]:
    def parse(text: str) -> list[float]:
        return list(dict.fromkeys(positive_float(what)(p.strip()) for p in text.split(",")))

    return parse


def traversal(text: str) -> str | None:
    if text == "auto":
        return None
    return one_of(list(TRAVERSALS), "--traversal")(text)


def skips(text: str) -> tuple[str, ...] | None:
    if text == "auto":
        return None
    if text == "none":
        return ()
    return tuple(choices(list(SKIPS), "--skips")(text))


def samplers(text: str) -> list[str]:
    chosen = choices([*SAMPLERS, "all"], "--sampler")(text)
    return list(SAMPLERS) if "all" in chosen else chosen


@dataclass(frozen=True)
class Flag:
    """One RayOptions field on the command line: its one-value form, and the swept form of the
    fields accuracy sweeps."""

    field: str
    help: str
    parse: Callable[[str], object]
    metavar: str | None = None  # default: the choices of a one_of flag, {a,b,c}
    sweep: Callable[[str], object] | None = None  # the list form, for a sweep
    sweep_default: object = None
    sweep_help: str = ""

    @property
    def flag(self) -> str:
        return "--" + self.field.replace("_", "-")


FLAGS = (
    Flag("spp", "shadow rays per pixel (default 3)", int_in(1, MAX_SPP, "--spp"), sweep=spp_list,
         sweep_default=[1, 2, 4, 8, 16, 32, 64, 128, 256],
         sweep_help="rays per pixel: a list, or a run such as 1,2,4,...,256 (the default)"),
    Flag("sampler", "where shadow rays end (default cone): cone, stratified, sobol (over the light's cone: unbiased); "
         "volume (in the ball), surface, thesis (one shared 1024-point table): biased",
         one_of(list(SAMPLERS), "--sampler"), sweep=samplers, sweep_default=list(SAMPLERS),
         sweep_help="samplers, comma-separated, or 'all' (the default)"),
    Flag("adaptive", "cast N rays first and the rest only where they disagree (0: off; N < --spp)",
         int_in(0, MAX_SPP - 1, "--adaptive"), metavar="N", sweep=int_list(0, MAX_SPP - 1, "--adaptive"),
         sweep_default=[0, 4, 16],
         sweep_help="adaptive first rounds to sweep, 0 = off (default 0,4,16; skipped where not below spp)"),
    Flag("seed", "seeds the light samples (default 1); --scene-seed places the boxes", int_in(0, 2**32 - 1, "--seed")),
    Flag("primary", "primary visibility: raster pass or primary rays in compute (default raster)",
         one_of(list(PRIMARY_MODES), "--primary")),
    Flag("intersect", "ray-triangle test: watertight (default; Woop et al., with conservative BVH boxes) or mt "
         "(Moller-Trumbore, the thesis's)", one_of(list(INTERSECTS), "--intersect")),
    Flag("origin", "shadow-ray origin: ulp (default; ulps of the position, Waechter-Binder) or fixed (1e-4 of the "
         "scene size along the normal, the thesis's rule)", one_of(list(ORIGINS), "--origin")),
    Flag("traversal", "how --accel bvh's shadow rays walk the tree: bundle (one walk per subgroup's bundle of "
         "coherent rays, its leaves a candidate list; exact), ray (one walk each), or auto (default: bundle for "
         "bvh, where it measured faster or equal; ray for the other modes)",
         traversal, metavar="{auto," + ",".join(TRAVERSALS) + "}"),
    Flag("shadows", "how the shadow factor is made: rays (default) or a cube shadow map from the light's centre, "
         "looked up hard, with PCF or with PCSS (biased: measured against the reference, never converged)",
         one_of(list(SHADOWS), "--shadows"), sweep=choices(list(SHADOWS), "--shadows"), sweep_default=["rays"],
         sweep_help=f"shadow techniques to sweep, comma-separated: {', '.join(SHADOWS)} (default rays)"),
    Flag("map_size", "a shadow map's texels along a cube face (256..4096, default 1024)",
         int_in(256, 4096, "--map-size"),
         metavar="N", sweep=int_list(256, 4096, "--map-size"), sweep_default=[256, 512, 1024, 2048, 4096],
         sweep_help="map sizes each map technique sweeps (default 256,512,1024,2048,4096)"),
    Flag("map_taps", "PCF and PCSS blocker-search taps (1..64, default 16)", int_in(1, 64, "--map-taps"),
         metavar="N", sweep=int_list(1, 64, "--map-taps"), sweep_default=[4, 16, 64],
         sweep_help="taps map-pcf and map-pcss sweep (default 4,16,64)"),
    Flag("denoise", "a denoise pass between shadow and composite (rays only): none (default), aaf (axis-aligned "
         "filter, Mehta et al. 2012) or atrous (SVGF's a-trous wavelet, Schied et al. 2017); biased",
         one_of(list(DENOISE_MODES), "--denoise"), sweep=choices(list(DENOISE_MODES), "--denoise"),
         sweep_default=["none"], sweep_help=f"denoisers to sweep: {', '.join(DENOISE_MODES)} (default none)"),
    Flag("denoise_mu", "the denoiser's strength (> 0, default 2): larger is narrower, less bias, more noise",
         positive_float("--denoise-mu"), metavar="MU", sweep=float_list("--denoise-mu"), sweep_default=[2.0],
         sweep_help="strengths each denoiser sweeps (default 2)"),
    Flag("skips", f"work skips: 'auto' (bvh and grid: {','.join(DEFAULT_SKIPS['bvh'])}; rayquery: "
         f"{','.join(DEFAULT_SKIPS['rayquery'])}; none and spheres: none, as the thesis), 'none', or a list of "
         f"{','.join(SKIPS)} (lit: spheres, bvh and grid only; lightbackfaces: bvh and grid only)", skips),
)  # fmt: skip
FIELDS = {f.field for f in FLAGS} | {"accel"}  # accel: each verb's own flag (a list, one, or auto)


def add_ray_options(p: argparse.ArgumentParser, *, swept: Sequence[str] = ()) -> None:
    """Every ray-option flag on `p`, with RayOptions' defaults; the `swept` fields take lists."""
    defaults = RayOptions()
    for f in FLAGS:
        if f.field in swept:
            assert f.sweep is not None, f"{f.field} has no swept form"
            p.add_argument(f.flag, dest=f.field, type=f.sweep, default=f.sweep_default, help=f.sweep_help)
        else:
            metavar = f.metavar or ("{" + ",".join(f.parse.allowed) + "}" if isinstance(f.parse, one_of) else None)
            p.add_argument(f.flag, dest=f.field, type=f.parse, default=getattr(defaults, f.field), metavar=metavar,
                           help=f.help)  # fmt: skip


def ray_options(args: argparse.Namespace, *, accel: str, swept: Sequence[str] = ()) -> RayOptions:
    """The RayOptions the flags say (the swept fields keep their defaults: a sweep sets them)."""
    values = {f.field: getattr(args, f.field) for f in FLAGS if f.field not in swept}
    return RayOptions(accel=accel, **values)
