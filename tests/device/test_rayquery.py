"""--accel rayquery: the driver's acceleration structure, traced with ray queries. Its triangle test
is not ours, so its answers are measured against the float64 mirror with the same sample points
(at least MIN_SHADOW_MATCH of pixels equal), not assumed; the rest of the frame is ours and the
same. Refused, in one line, where the device has no ray queries."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import trimesh
from support import MIN_SHADOW_MATCH, Cli, check_against_mirror, render_frame

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import HVK_ERROR_INVALID_ARGUMENT, FrameConfig, NativeError, Renderer
from hybrid_vk.scene import Scene


@pytest.fixture
def rq(renderer: Renderer) -> Renderer:
    if not renderer.device.ray_query:
        pytest.skip(f"{renderer.device.name} ({renderer.device.driver}) has no ray queries")
    return renderer


def _config(scene: Scene, **overrides: object) -> FrameConfig:
    return frame_config(scene, 64, 48, accel="rayquery", seed=7, **overrides)


@pytest.mark.parametrize("primary", ["raster", "ray"])
@pytest.mark.parametrize("step", [1, 2, 3, 4])
def test_shadow_agrees_with_the_mirror(rq: Renderer, step_scenes: dict[int, Scene], step: int, primary: str) -> None:
    scene = step_scenes[step]
    upload(rq, scene)
    cfg = _config(scene, primary=primary)
    check_against_mirror(scene, cfg, render_frame(rq, cfg), f"step {step} rayquery/{primary}")


@pytest.mark.parametrize("primary", ["raster", "ray"])
def test_user_mesh_agrees_with_the_mirror(rq: Renderer, primary: str) -> None:
    mesh = trimesh.creation.torus(1.0, 0.35, major_sections=24, minor_sections=12)
    scene = place_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64), name="torus")
    upload(rq, scene)
    cfg = _config(scene, primary=primary)
    check_against_mirror(scene, cfg, render_frame(rq, cfg), f"torus rayquery/{primary}")


def test_bvh_and_rayquery_agree(rq: Renderer, step_scenes: dict[int, Scene]) -> None:
    scene = step_scenes[4]
    upload(rq, scene)
    cfg = _config(scene)
    ray_query = render_frame(rq, cfg)
    bvh = render_frame(rq, dataclasses.replace(cfg, accel="bvh"))
    differ = float(np.mean(ray_query.shadow != bvh.shadow))
    print(f"step 4: rayquery and bvh differ on {differ:.5f} of pixels")
    assert differ <= 1 - MIN_SHADOW_MATCH
    assert np.array_equal(ray_query.position, bvh.position)  # the raster G-buffer is the same pass


@pytest.mark.parametrize("primary", ["raster", "ray"])
def test_the_upload_order_changes_nothing_but_the_structure(
    rq: Renderer, step_scenes: dict[int, Scene], primary: str
) -> None:
    """Morton, leaf and index order give the driver different trees over the same triangles: the
    same any-hit answers and the same closest hits."""
    scene = step_scenes[3]
    upload(rq, scene)
    frames = [
        render_frame(rq, dataclasses.replace(_config(scene, primary=primary), as_order=order))
        for order in ("morton", "leaf", "index")
    ]
    for f in frames[1:]:
        assert np.array_equal(f.shadow, frames[0].shadow)
        assert np.array_equal(f.position, frames[0].position)


def test_the_enclosure_skip_changes_nothing(rq: Renderer, step_scenes: dict[int, Scene]) -> None:
    scene = step_scenes[2]
    upload(rq, scene)
    skipped = render_frame(rq, _config(scene, skips=("enclosure",)))
    assert rq.scene_stats().enclosure_skip_applied == 1
    tested = render_frame(rq, _config(scene, skips=()))
    assert np.array_equal(skipped.shadow, tested.shadow)


def test_structures_are_built_and_counted(rq: Renderer, step_scenes: dict[int, Scene]) -> None:
    scene = step_scenes[3]
    upload(rq, scene)
    rq.configure(_config(scene))
    rq.render(1)
    stats = rq.scene_stats()
    assert stats.as_build_ms > 0 and stats.as_bytes > 0
    counts = rq.count_tests()
    assert counts.shadow_rays == counts.rays_cast > 0 and counts.truncated_pixels == 0


def test_the_lit_skip_is_refused(rq: Renderer, step_scenes: dict[int, Scene]) -> None:
    scene = step_scenes[1]
    upload(rq, scene)
    with pytest.raises(NativeError, match="needs bounds to test") as e:
        rq.configure(_config(scene, skips=("enclosure", "lit")))
    assert e.value.status == HVK_ERROR_INVALID_ARGUMENT


@pytest.mark.parametrize("verb", [["bench", "--steps", "1"], ["render"], ["accuracy", "--spp", "1"]])
def test_refused_in_one_line_without_ray_queries(tmp_path: Path, cli: Cli, verb: list[str]) -> None:
    out = ["--out", str(tmp_path / "out")] if verb[0] != "render" else []
    p = cli.run([*verb, "--res", "8x6", "--accel", "rayquery", *out], tmp_path, {"HYBRIDVK_DISABLE_RAY_QUERY": "1"})
    cli.usage_error(p, "has no ray queries")
    assert not (tmp_path / "out").exists()


def test_refused_on_the_old_driver(tmp_path: Path, cli: Cli, old_lavapipe: dict[str, str]) -> None:
    p = cli.run(["render", "--res", "8x6", "--accel", "rayquery"], tmp_path, old_lavapipe)
    cli.usage_error(p, "Mesa 22.3")


def test_bench_rows_name_the_structure(tmp_path: Path, cli: Cli, rq: Renderer) -> None:
    _, rows = cli.bench(tmp_path, ["--res", "16x12", "--steps", "2", "--accel", "bvh,rayquery", "--frames", "1"])
    by_mode = {(r["step"], r["accel"]): r for r in rows}
    for step in ("1", "2"):
        row = by_mode[(step, "rayquery")]
        assert row["status"] == "ok" and row["skips"] == "backfaces+enclosure+occluded"
        assert float(row["as_build_ms"]) > 0 and row["ray_triangle_tests"] == ""  # the driver's tests: not ours
        assert by_mode[(step, "bvh")]["as_build_ms"] == ""
