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
from dataclasses import dataclass

from .frame import frame_config
from .native import HVK_ERROR_UNSUPPORTED, NativeError, Renderer
from .options import RayOptions
from .scene import Scene

NS_PER_SCENE_TRIANGLE_NONE = 4.09
NS_PER_SPHERE_TEST = 1.848
SPHERES_FIXED_NS = 78.05
# Builds shorter than this are mostly fixed cost and too short to sway a choice: the fit of a
# build's per-triangle cost and its check (tests/device/test_cost.py) use the longer ones where a
# mode has any.
BUILD_FIT_MIN_MS = 10.0


@dataclass(frozen=True)
class StructureModel:
    """A structure's cost over the triangles inside it: per ray, exp(polynomial in ln triangles),
    highest power first, fitted over `triangle_range`; and a one-off build."""

    log_ns: tuple[float, ...]
    triangle_range: tuple[float, float]
    build_ns_per_triangle: float

    def ns_per_ray(self, triangles: int) -> float:
        """Outside the calibrated range, the tangent line in log-log at the nearer end (below it,
        never falling)."""
        lo, hi = (math.log(v) for v in self.triangle_range)
        x = math.log(max(triangles, 1))
        end = min(max(x, lo), hi)
        c, n = self.log_ns, len(self.log_ns)
        value = sum(c[i] * end ** (n - 1 - i) for i in range(n))
        slope = sum((n - 1 - i) * c[i] * end ** (n - 2 - i) for i in range(n - 1))
        if x < lo:  # a smaller scene never costs more (the cubic may fall at its low end, where the cost is flat)
            slope = max(slope, 0.0)
        return math.exp(value + slope * (x - end))

    def build_ms(self, triangles: int) -> float:
        return triangles * self.build_ns_per_triangle * 1e-6


# The modes with a structure, as scripts/fit_cost_model.py prints them.
STRUCTURES: dict[str, StructureModel] = {
    "bvh": StructureModel(log_ns=(-0.00742591, 0.190101, -1.153, 5.30693), triangle_range=(24, 472392),
                          build_ns_per_triangle=860.0),
    "rayquery": StructureModel(log_ns=(0.000561401, -0.0411204, 0.911135, 1.34344), triangle_range=(24, 472392),
                               build_ns_per_triangle=160.6),
    "grid": StructureModel(log_ns=(-0.00170734, 0.0388457, -0.0465332, 3.24433), triangle_range=(24, 472392),
                           build_ns_per_triangle=74.72),
}  # fmt: skip


def predicted_ms(scene: Scene, width: int, height: int, *, spp: int, frames: int) -> dict[str, float]:
    """Predicted shadow time for `frames` frames (plus the structure's build), per mode."""
    rays = width * height * spp
    m, k = scene.triangle_count, len(scene.object_ranges)
    inside = max(m - scene.enclosure_triangles, 1)
    per_ray = {"none": m * NS_PER_SCENE_TRIANGLE_NONE, "spheres": k * NS_PER_SPHERE_TEST + SPHERES_FIXED_NS}
    out = {mode: rays * ns * frames * 1e-6 for mode, ns in per_ray.items()}
    for mode, model in STRUCTURES.items():
        out[mode] = rays * model.ns_per_ray(inside) * frames * 1e-6 + model.build_ms(inside)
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
