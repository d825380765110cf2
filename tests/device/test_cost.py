"""--accel auto: the cost model reproduces the measurements it was fitted to, never picks a mode
the device refuses (the loop cap: tests/device/test_loop_cap.py), and picks the cheapest of the rest."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from hybrid_vk.cost import BUILD_FIT_MIN_MS, STRUCTURES, choose_accel, predicted_ms
from hybrid_vk.frame import upload
from hybrid_vk.native import Renderer
from hybrid_vk.options import RayOptions
from hybrid_vk.scene import thesis_scene

CALIBRATION = Path(__file__).resolve().parents[2] / "results" / "cost-model.csv"


def calibration_rows() -> list[dict[str, str]]:
    with open(CALIBRATION, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("row", calibration_rows(), ids=lambda row: f"{row['accel']}-step{row['step']}")
def test_model_matches_its_calibration_runs(row: dict[str, str]) -> None:
    """cost.py's constants are the fit to the committed runs (scripts/fit_cost_model.py): every
    run's shadow pass is predicted within 25 %, and a structure's build within 25 % where it is long
    enough to matter. The bound is the machine's: three fits at one commit measured bvh's step-4
    pass at 31, 31 and 52 ms."""
    scene, mode = thesis_scene(int(row["step"])), row["accel"]
    w, h, spp = int(row["width"]), int(row["height"]), int(row["spp"])
    predicted = predicted_ms(scene, w, h, spp=spp, frames=1)[mode]
    measured = float(row["shadow_ms"])
    if mode in STRUCTURES:
        build = STRUCTURES[mode].build_ms(scene.triangle_count - scene.enclosure_triangles)
        predicted -= build
        if float(row["build_ms"]) > BUILD_FIT_MIN_MS:
            assert build == pytest.approx(float(row["build_ms"]), rel=0.25)
    assert predicted == pytest.approx(measured, rel=0.25)


def test_structure_cost_continues_smoothly_past_its_calibration() -> None:
    """Beyond the calibrated triangle counts the cubic gives way to its tangent in log-log: no
    jump at the ends, a cost that keeps growing with the scene, and below the range one that never
    grows as the scene shrinks."""
    bvh = STRUCTURES["bvh"]
    lo, hi = (int(v) for v in bvh.triangle_range)
    at_end = bvh.ns_per_ray(hi)
    assert bvh.ns_per_ray(hi + 1) == pytest.approx(at_end, rel=1e-5)
    assert bvh.ns_per_ray(hi * 10) > at_end
    assert bvh.ns_per_ray(lo - 1) == pytest.approx(bvh.ns_per_ray(lo), rel=0.05)
    assert 0 < bvh.ns_per_ray(1) <= bvh.ns_per_ray(lo)


@pytest.mark.parametrize(("step", "cheapest"), [(1, "bvh"), (4, "bvh"), (9, "grid")])
def test_choice_is_the_cheapest(renderer: Renderer, step: int, cheapest: str) -> None:
    scene = thesis_scene(step)
    upload(renderer, scene)
    mode, note = choose_accel(renderer, scene, 320, 240, RayOptions(), frames=20)
    costs = predicted_ms(scene, 320, 240, spp=3, frames=20)
    if renderer.device.loop_iteration_cap == 0:  # nothing refused (a capped device: test_loop_cap.py)
        assert "refused" not in note
        assert mode == min(costs, key=lambda m: costs[m])
    assert all(m in note for m in costs) and f"-> {mode} (" in note
    # On lavapipe even the 36-triangle scene wants the BVH (measured 2.3x the cull at step 1), and
    # the grid wins from step 6 (results/cost-model.csv: 102.7 against 112.3 ms at step 6; 0.65x the
    # BVH's pass at step 7 and 1.19x at 5 in results/grid-vs-bvh-receiver-skip.csv).
    assert mode == cheapest


def test_a_single_frame_of_a_tiny_scene_weighs_the_build(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    one_pixel = predicted_ms(scene, 1, 1, spp=1, frames=1)
    assert one_pixel["bvh"] > one_pixel["spheres"]  # 36 triangles' build outweighs one ray's saving
    upload(renderer, scene)
    assert choose_accel(renderer, scene, 1, 1, RayOptions(spp=1), frames=1)[0] == "spheres"
