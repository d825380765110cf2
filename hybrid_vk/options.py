"""How a frame is rendered, apart from its scene and resolution: every ray option, in one type.

RayOptions is what `frame_config` (frame.py) turns into a FrameConfig, what a bench sweep and an
accuracy sweep vary, and what identifies a CSV row (`identity`); the CLI defines its flags once
(cli.add_ray_options) for every verb that renders. A new option is a field here, a flag there, and
its FrameConfig field (native.py).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

# Skips on by default per mode: none and spheres are the thesis's baselines and run as it did; bvh
# skips the enclosure (measured faster; the others are exact but measured slower by default:
# docs/decisions.md, "Default skips"), and so does rayquery, whose structure leaves it out as the
# BVH does (the certainly-lit skip has no bounds to test there). Both cull the back faces of closed
# meshes in the raster pass (results/backfaces.csv: 0.70x the raster pass at step 10; it changes
# only pixels where a back face ties the front one within the depth buffer's resolution) and leave
# out the objects the host proves hidden (results/occluded-skip-ab.csv: 0.60x the raster pass and
# 0.89x the frame at step 10; bit-identical). bvh's shadow tree also leaves out the faces of closed
# meshes that the whole light ball lies behind (native/light_backfaces.hpp; exact); grid, whose
# references run over the same faces, skips as bvh does.
DEFAULT_SKIPS: dict[str, tuple[str, ...]] = {
    "none": (),
    "spheres": (),
    "bvh": ("enclosure", "backfaces", "occluded", "lightbackfaces"),
    "rayquery": ("enclosure", "backfaces", "occluded"),
    "grid": ("enclosure", "backfaces", "occluded", "lightbackfaces"),
}


# How each mode's shadow rays walk its structure by default: only bvh has a choice, and there
# bundles (one walk per subgroup bundle, exact) measured faster at thesis steps 1-7 and even at 10
# (results/bundle-traversal-light-backfaces*.csv, 640x480 spp 3: 0.76x, 0.51x, 0.84x, 1.00x the
# per-ray pass at steps 1, 5, 7, 10, where at step 10 most bundles overflow; docs/results.md).
DEFAULT_TRAVERSAL: dict[str, str] = {"bvh": "bundle"}


def default_traversal(accel: str) -> str:
    return DEFAULT_TRAVERSAL.get(accel, "ray")


def default_skips(accel: str) -> tuple[str, ...]:
    """The mode's default skips. `horizon` is exact for every scene: a light point behind the
    receiver's tangent plane counts as blocked in every pass (shadow.comp), so a light ball wholly
    behind it is factor 1 whether or not rays are cast."""
    return DEFAULT_SKIPS.get(accel, ())


@dataclass(frozen=True)
class RayOptions:
    spp: int = 3  # shadow rays per pixel
    accel: str = "none"  # native.ACCEL_MODES
    primary: str = "raster"  # native.PRIMARY_MODES: raster pass or primary rays
    seed: int = 1  # seeds the light samples (and, until the scene seed is its own, the scene)
    skips: tuple[str, ...] | None = None  # native.SKIPS; None: the accel mode's defaults
    sampler: str = "cone"  # native.SAMPLERS
    # Robust by default: 0 leaks through edges, no acne at any scale; "mt"/"fixed" are the thesis's
    # rules, kept for comparison (docs/decisions.md, "Watertight intersection").
    intersect: str = "watertight"  # native.INTERSECTS
    origin: str = "ulp"  # native.ORIGINS
    adaptive: int = 0  # 0: off; else rays cast first, more only where they disagree (< spp)
    shadows: str = "rays"  # native.SHADOWS: rays, or a cube shadow map (map-hard, map-pcf, map-pcss)
    map_size: int = 1024  # texels along a cube face (256..4096; the native side checks)
    map_taps: int = 16  # PCF and blocker-search taps (1..64)
    denoise: str = "none"  # native.DENOISE_MODES: a denoise pass between shadow and composite
    denoise_mu: float = 2.0  # the denoiser's strength (> 0): larger is narrower, less bias, more noise
    # native.TRAVERSALS: --accel bvh's shadow rays walk the tree each, or once a bundle; None: the mode's default
    traversal: str | None = None

    def resolved_skips(self) -> tuple[str, ...]:
        return default_skips(self.accel) if self.skips is None else self.skips

    def resolved_traversal(self) -> str:
        """The traversal applied: as asked, else the accel mode's default."""
        return default_traversal(self.accel) if self.traversal is None else self.traversal


# The options that say what a row measured (CSV columns, in this order). accel and skips are not
# among them: a row reports the mode chosen beside the one asked for (auto) and the skips applied.
IDENTITY = (
    "shadows", "primary", "sampler", "intersect", "origin", "adaptive", "traversal", "spp", "seed", "map_size",
    "map_taps", "denoise", "denoise_mu",
)  # fmt: skip


def identity(options: RayOptions) -> dict[str, object]:
    values = {**asdict(options), "traversal": options.resolved_traversal()}  # as applied
    return {name: values[name] for name in IDENTITY}
