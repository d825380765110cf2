"""--accel auto: the mode a scene needs, from a cost model measured on lavapipe.

Shadow-pass cost per ray, in ns of pass time (both cores), fitted to committed runs at 640x480,
spp 3 (llvmpipe LLVM 15.0.6, Mesa 22.3.6):
- none:    M triangles x 4.63 ns: 5.09 ns a test (0.196 G tests/s), 91 % of the triangles tested on
           average as blocked rays stop early (results/bench-20261214T043122Z.csv, step 5);
- spheres: K objects x 4.28 ns + 15 triangle tests x 5.1 ns (results/bench-20261214T050508Z.csv:
  step 7 gives the per-object cost, steps 1 and 5 the per-ray tests; the model is within 6 %);
- bvh:     9.6 ns x M^0.325 (a power law through steps 1 and 10 of the same file; step 5 is
           measured 145 ns against 112 predicted), plus a one-off build of 0.324 us per triangle
           (153 ms at step 10, results/bench-20261214T051502Z.csv).
On another device the constants are not measured; only the ordering they imply is assumed. A
brute-force mode whose loops would pass the device's loop cap is never chosen (it is refused).
"""

from __future__ import annotations

from .scene import Scene

NS_PER_TRIANGLE_TEST = 5.1
NS_PER_SCENE_TRIANGLE_NONE = 4.63
NS_PER_SPHERE_TEST = 4.28
SPHERES_TESTS_PER_RAY = 15.0
BVH_NS_SCALE = 9.6
BVH_NS_EXPONENT = 0.325
BVH_BUILD_NS_PER_TRIANGLE = 324.0


def predicted_ms(scene: Scene, width: int, height: int, *, spp: int, frames: int, loop_cap: int) -> dict[str, float]:
    """Predicted shadow time for `frames` frames (plus the BVH build), per feasible mode."""
    rays = width * height * spp
    m, k = scene.triangle_count, len(scene.object_ranges)
    per_ray = {
        "none": m * NS_PER_SCENE_TRIANGLE_NONE,
        "spheres": k * NS_PER_SPHERE_TEST + SPHERES_TESTS_PER_RAY * NS_PER_TRIANGLE_TEST,
        "bvh": BVH_NS_SCALE * max(m - scene.enclosure_triangles, 1) ** BVH_NS_EXPONENT,
    }
    out = {mode: rays * ns * frames * 1e-6 for mode, ns in per_ray.items()}
    out["bvh"] += m * BVH_BUILD_NS_PER_TRIANGLE * 1e-6
    if loop_cap:  # the brute-force loops run spp x M (none) or spp x K (spheres) times at least
        if spp * m >= loop_cap:
            del out["none"]
        if spp * k >= loop_cap:
            del out["spheres"]
    return out


def choose_accel(scene: Scene, width: int, height: int, *, spp: int, frames: int, loop_cap: int) -> tuple[str, str]:
    """(chosen mode, the one-line note that reports it with every prediction)."""
    costs = predicted_ms(scene, width, height, spp=spp, frames=frames, loop_cap=loop_cap)
    mode = min(costs, key=lambda m: costs[m])
    listed = ", ".join(f"{m} {ms:.4g} ms" for m, ms in sorted(costs.items(), key=lambda kv: kv[1]))
    return (
        mode,
        f"auto: {scene.name} {width}x{height} -> {mode} (predicted shadow time over {frames} frame(s): {listed})",
    )
