"""--accel auto: the mode a scene needs, from a cost model measured on lavapipe.

Shadow-pass cost per ray, in ns of pass time (both cores), fitted by scripts/fit_cost_model.py to
results/cost-model.csv: 640x480, spp 3, the defaults (cone sampler, watertight intersection with
its fp64 tie-break, ulp origins, bvh with bundle traversal skipping the enclosure); llvmpipe
LLVM 15.0.6, Mesa 25.0.7 (see that file's commit column). M triangles, K objects:
- none:     M x NS_PER_SCENE_TRIANGLE_NONE;
- spheres:  K x NS_PER_SPHERE_TEST + SPHERES_FIXED_NS for the triangles of the objects a ray enters;
- bvh, rayquery, grid: exp(cubic in ln(M - 12)), the room's 12 triangles being outside the structure,
  beyond the calibrated range continued with its end slope (a power law); plus a one-off build
  linear in the triangle count. Bundle traversal makes bvh's curve flat to step 4, steep to step 9,
  then flat again (its bundles overflow into per-ray walks): no power law follows it within 50 %.
On another device the constants are not measured; only the ordering they imply is assumed (rerun
the script there). A mode the device refuses (a brute-force mode past its loop cap, the grid on a
capped driver, ray queries without the extension) is never chosen: the library's own check says which.
"""

from __future__ import annotations

import math

from .frame import frame_config
from .native import HVK_ERROR_UNSUPPORTED, NativeError, Renderer
from .options import RayOptions
from .scene import Scene

NS_PER_SCENE_TRIANGLE_NONE = 4.09
NS_PER_SPHERE_TEST = 1.848
SPHERES_FIXED_NS = 78.05
BVH_LOG_NS = (-0.00687511, 0.180246, -1.12666, 5.0371)
BVH_TRIANGLE_RANGE = (24.0, 472392.0)
BVH_BUILD_NS_PER_TRIANGLE = 575.5
RAY_QUERY_LOG_NS = (0.000561401, -0.0411204, 0.911135, 1.34344)
RAY_QUERY_TRIANGLE_RANGE = (24.0, 472392.0)
RAY_QUERY_BUILD_NS_PER_TRIANGLE = 161.3
GRID_LOG_NS = (-0.00104816, 0.0258951, 0.0237039, 2.95001)
GRID_TRIANGLE_RANGE = (24.0, 472392.0)
GRID_BUILD_NS_PER_TRIANGLE = 45.42


def structure_ns(coeffs: tuple[float, ...], triangles: int, calibrated: tuple[float, float]) -> float:
    """ns per ray of a structure over `triangles` triangles: exp(polynomial in ln triangles), highest
    power first; outside `calibrated` the tangent line in log-log at the nearer end (below it, never
    falling)."""
    lo, hi = (math.log(v) for v in calibrated)
    x = math.log(max(triangles, 1))
    end = min(max(x, lo), hi)
    value = sum(c * end ** (len(coeffs) - 1 - i) for i, c in enumerate(coeffs))
    slope = sum((len(coeffs) - 1 - i) * c * end ** (len(coeffs) - 2 - i) for i, c in enumerate(coeffs[:-1]))
    if x < lo:  # a smaller scene never costs more (the cubic may fall at its low end, where the cost is flat)
        slope = max(slope, 0.0)
    return math.exp(value + slope * (x - end))


def predicted_ms(scene: Scene, width: int, height: int, *, spp: int, frames: int) -> dict[str, float]:
    """Predicted shadow time for `frames` frames (plus the structure's build), per mode."""
    rays = width * height * spp
    m, k = scene.triangle_count, len(scene.object_ranges)
    inside = max(m - scene.enclosure_triangles, 1)
    per_ray = {
        "none": m * NS_PER_SCENE_TRIANGLE_NONE,
        "spheres": k * NS_PER_SPHERE_TEST + SPHERES_FIXED_NS,
        "bvh": structure_ns(BVH_LOG_NS, inside, BVH_TRIANGLE_RANGE),
        "rayquery": structure_ns(RAY_QUERY_LOG_NS, inside, RAY_QUERY_TRIANGLE_RANGE),
        "grid": structure_ns(GRID_LOG_NS, inside, GRID_TRIANGLE_RANGE),
    }
    out = {mode: rays * ns * frames * 1e-6 for mode, ns in per_ray.items()}
    out["bvh"] += inside * BVH_BUILD_NS_PER_TRIANGLE * 1e-6
    out["rayquery"] += inside * RAY_QUERY_BUILD_NS_PER_TRIANGLE * 1e-6
    out["grid"] += inside * GRID_BUILD_NS_PER_TRIANGLE * 1e-6
    return out


def choose_accel(
    renderer: Renderer, scene: Scene, width: int, height: int, options: RayOptions, *, frames: int
) -> tuple[str, str]:
    """(chosen mode, the one-line note that reports it with every prediction): the cheapest of the
    modes the library accepts for this configuration (Renderer.check: a brute-force mode past the
    device's loop cap is refused there). `scene` must be the renderer's current scene."""
    costs = predicted_ms(scene, width, height, spp=options.spp, frames=frames)
    refused = []
    for mode in list(costs):
        try:
            renderer.check(frame_config(scene, width, height, options, accel=mode))
        except NativeError as e:
            if e.status != HVK_ERROR_UNSUPPORTED:
                raise
            refused.append(mode)
            del costs[mode]
    if not costs:
        raise NativeError(HVK_ERROR_UNSUPPORTED, f"auto: the device refuses every mode for {scene.name}")
    mode = min(costs, key=lambda m: costs[m])
    listed = ", ".join(f"{m} {ms:.4g} ms" for m, ms in sorted(costs.items(), key=lambda kv: kv[1]))
    not_run = f"; refused by the device: {', '.join(refused)}" if refused else ""
    return (
        mode,
        f"auto: {scene.name} {width}x{height} -> {mode} (predicted shadow time over {frames} frame(s): {listed}"
        f"{not_run})",
    )
