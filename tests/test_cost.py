"""--accel auto: the cost model reproduces the measurements it was fitted to, never picks a mode
the loop cap makes wrong, and picks the cheapest of the rest."""

from __future__ import annotations

import pytest

from hybrid_vk.cost import choose_accel, predicted_ms
from hybrid_vk.scene import thesis_scene

CAP = 65535
RAYS = 640 * 480 * 3


@pytest.mark.parametrize(
    ("step", "mode", "measured_ms", "tolerance"),
    [
        (5, "none", 8346.2, 0.05),  # results/bench-20261214T043122Z.csv
        (1, "spheres", 76.0, 0.10),  # results/bench-20261214T050508Z.csv
        (5, "spheres", 731.6, 0.10),
        (7, "spheres", 5761.6, 0.10),
        (1, "bvh", 24.6, 0.15),
        (10, "bvh", 611.6 + 153.0, 0.15),  # shadow pass + build (results/bench-20261214T051502Z.csv)
    ],
)
def test_model_matches_its_calibration_runs(step: int, mode: str, measured_ms: float, tolerance: float) -> None:
    predicted = predicted_ms(thesis_scene(step), 640, 480, spp=3, frames=1, loop_cap=0)[mode]
    assert predicted == pytest.approx(measured_ms, rel=tolerance)


def modes(step: int, loop_cap: int) -> set[str]:
    return set(predicted_ms(thesis_scene(step), 64, 48, spp=3, frames=1, loop_cap=loop_cap))


def test_loop_cap_excludes_brute_force() -> None:
    assert modes(7, CAP) == {"none", "spheres", "bvh"}
    assert modes(8, CAP) == {"spheres", "bvh"}  # 3 x 52 500 triangles pass the cap
    assert modes(10, CAP) == {"bvh"}  # 3 x 39 367 objects too
    assert modes(10, 0) == {"none", "spheres", "bvh"}  # a device without a cap


@pytest.mark.parametrize("step", [1, 4, 9])
def test_choice_is_the_cheapest(step: int) -> None:
    scene = thesis_scene(step)
    mode, note = choose_accel(scene, 320, 240, spp=3, frames=20, loop_cap=CAP)
    costs = predicted_ms(scene, 320, 240, spp=3, frames=20, loop_cap=CAP)
    assert mode == min(costs, key=lambda m: costs[m])
    assert all(m in note for m in costs) and f"-> {mode} (" in note
    # On lavapipe even the 36-triangle scene wants the BVH: measured 2.3x the cull at step 1.
    assert mode == "bvh"


def test_a_single_frame_of_a_tiny_scene_weighs_the_build() -> None:
    scene = thesis_scene(1)
    one_pixel = predicted_ms(scene, 1, 1, spp=1, frames=1, loop_cap=CAP)
    assert one_pixel["bvh"] > one_pixel["spheres"]  # 36 triangles' build outweighs one ray's saving
    assert choose_accel(scene, 1, 1, spp=1, frames=1, loop_cap=CAP)[0] == "spheres"
