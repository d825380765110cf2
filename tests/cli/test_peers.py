"""The side-by-side with CPU peers (hybrid_vk.measure.peers, scripts/bench_peers.py): the rays the peers get
are the shader's rays, the disagreement measures count what they say, and, where the optional
extra `peers` is installed, each peer answers those rays as the float64 reference does."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

import hybrid_vk
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import peers
from hybrid_vk.native import FrameConfig, Renderer
from hybrid_vk.references.mirror import (
    camera_rays,
    closest_hit,
    first_hit,
    frame_segments,
    shadow_first_blockers,
    shadow_segments,
)
from hybrid_vk.scene import Scene, thesis_scene

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_peers.py"


F32 = npt.NDArray[np.float32]


def _gbuffer_and_shadow(renderer: Renderer, scene: Scene, width: int, height: int) -> tuple[FrameConfig, F32, F32, F32]:
    """One exact frame (accel bvh, no skips): its config, G-buffer position and normal, shadow image."""
    upload(renderer, scene)
    cfg = frame_config(scene, width, height, accel="bvh", skips=())
    renderer.configure(cfg)
    renderer.render(1)
    position, normal = renderer.read_gbuffer()
    return cfg, position, normal, renderer.read_shadow()


def test_segment_rays_reproduce_the_shadow_image(renderer: Renderer) -> None:
    scene = thesis_scene(2)
    cfg, position, normal, shadow = _gbuffer_and_shadow(renderer, scene, 40, 30)
    surface, origins, targets, behind = frame_segments(cfg, position, normal, max_coordinate=scene.max_coordinate())
    rays = peers.segment_rays(origins, targets)
    assert rays.origins.dtype == rays.vectors.dtype == np.float32 and len(rays) == len(origins) * cfg.spp
    # The float32 segments, as a peer gets them, traced in float64: the device's image, pixel for pixel,
    # in (pixel, sample) order.
    flags = (first_hit(scene.triangles(), rays.origins, rays.vectors, 1.0) >= 0) | behind.reshape(-1)
    assert np.array_equal(
        flags.reshape(len(origins), -1), shadow_first_blockers(scene.triangles(), origins, targets, behind) != -1
    )
    factors = peers.pixel_factors(flags, cfg.spp)
    assert 0.05 < float(np.mean(factors > 0)) < 0.95  # shadowed and lit pixels both exist
    assert np.array_equal(factors.astype(np.float32), np.asarray(shadow)[surface])


def test_camera_rays_meet_the_gbuffer(renderer: Renderer) -> None:
    scene = thesis_scene(1)
    cfg, position, _, _ = _gbuffer_and_shadow(renderer, scene, 32, 24)
    rays = peers.camera_segment_rays(
        cfg.eye, camera_rays(cfg.eye, cfg.target, cfg.up, cfg.fov_y_deg, width=32, height=24)
    )
    t, _ = closest_hit(scene.triangles(), rays.origins, rays.vectors)
    tolerance = 1e-3 * scene.extent()
    assert peers.primary_mismatch(t, rays, position, tolerance) == 0.0
    moved = np.array(position, copy=True)
    moved[:12, :, 1] += 2 * tolerance  # the top half of the image displaced: exactly half disagrees
    assert peers.primary_mismatch(t, rays, moved, tolerance) == 0.5
    missed = np.where(np.arange(len(t)) % 4 == 0, np.inf, t)
    assert peers.primary_mismatch(missed, rays, position, tolerance) == 0.25


def test_disagreement_measures() -> None:
    assert peers.flag_disagreement([True, False, True, False], [True, True, True, False]) == 0.25
    f = peers.pixel_factors([True, False, False, True, True, True], 3)
    assert np.allclose(f, [1 / 3, 1.0])
    third = float(np.float32(1 / 3))  # the device's factor, rounded to float32: the same sample count
    assert peers.factor_disagreement([0.0, 1 / 3, 2 / 3], [0.0, third, 1.0], 3) == pytest.approx(1 / 3)
    with pytest.raises(ValueError, match="shapes"):
        peers.flag_disagreement([True], [True, False])
    with pytest.raises(ValueError, match="shapes"):
        peers.factor_disagreement([], [], 3)


def test_unknown_peer_is_one_line() -> None:
    with pytest.raises(peers.PeerUnavailable, match="unknown peer 'povray'"):
        peers.make_tracer("povray", np.zeros((3, 3)), np.zeros((1, 3)), threads=1)


def _available(name: str) -> bool:
    try:
        peers.check_available(name)
    except peers.PeerUnavailable:
        return False
    return True


@pytest.mark.parametrize("name", peers.PEERS)
def test_peer_answers_as_the_reference(renderer: Renderer, name: str) -> None:
    if not _available(name):
        pytest.skip(f"optional extra 'peers' ({name}) not installed here")
    scene = thesis_scene(2)
    cfg, position, normal, _ = _gbuffer_and_shadow(renderer, scene, 24, 18)
    _, origins, targets = shadow_segments(position, normal, spp=cfg.spp, seed=cfg.seed, center=cfg.light_center,
                                          radius=cfg.light_radius, offset=cfg.shadow_offset)  # fmt: skip
    rays = peers.segment_rays(origins, targets)
    tracer = peers.make_tracer(name, scene.vertices, scene.faces, threads=2)
    assert tracer.build_ms > 0 and tracer.threads >= 1 and tracer.version
    occ = tracer.occlusion(rays)
    flags = occ.read(occ.run())
    expected = first_hit(scene.triangles(), rays.origins, rays.vectors, 1.0) >= 0
    assert 0 < expected.sum() < len(expected)
    assert peers.flag_disagreement(flags, expected) <= 1e-3  # knife-edge ties only
    primary = peers.camera_segment_rays(
        cfg.eye, camera_rays(cfg.eye, cfg.target, cfg.up, cfg.fov_y_deg, width=24, height=18)
    )
    hit = tracer.closest(primary)
    t = hit.read(hit.run())
    t_ref, _ = closest_hit(scene.triangles(), primary.origins, primary.vectors)
    assert np.allclose(t, t_ref, rtol=1e-4)


def _script(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    # The package as this test imported it (installed, or a source tree on PYTHONPATH), not
    # whatever tree holds the script.
    root = str(Path(hybrid_vk.__file__).resolve().parents[1])
    pythonpath = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
    env = dict(os.environ, HYBRIDVK_VALIDATION="2", PYTHONPATH=pythonpath)
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          check=False, timeout=300)  # fmt: skip


def test_script_writes_checked_rows(tmp_path: Path, renderer: Renderer) -> None:
    available = [n for n in peers.PEERS if _available(n)]
    p = _script(["--steps", "1,2", "--base-step", "1", "--res", "24x18", "--reps", "2", "--skips", "none",
                 "--out", str(tmp_path), "--peers", ",".join(available) or "none"], tmp_path)  # fmt: skip
    assert p.returncode == 0, p.stderr
    (path,) = tmp_path.glob("peers-*.csv")
    with open(path) as fh:
        all_rows = list(csv.DictReader(fh))
    ours_modes = ["hybridvk", *(["hybridvk rayquery"] if renderer.device.ray_query else []), "hybridvk grid"]
    tools = [*ours_modes, *available]
    assert [(r["step"], r["tool"]) for r in all_rows] == [(step, t) for step in ("1", "2") for t in tools]
    # each tool's FPS over its own at the base step, from the same interleaved rounds
    by_step = {step: {r["tool"]: r for r in all_rows if r["step"] == step} for step in ("1", "2")}
    for t in tools:
        assert float(by_step["1"][t]["fps_vs_base_step"]) == 1.0
        assert float(by_step["2"][t]["fps_vs_base_step"]) == pytest.approx(
            float(by_step["2"][t]["fps"]) / float(by_step["1"][t]["fps"]), rel=1e-5
        )  # the CSV's 6 digits
    assert int(by_step["2"]["hybridvk"]["triangles"]) > int(by_step["1"]["hybridvk"]["triangles"])
    for step in ("1", "2"):  # every pixel sees the room
        rows = [r for r in all_rows if r["step"] == step]
        ours = rows[0]
        assert int(ours["shadow_rays"]) == 24 * 18 * 3 and int(ours["rays_cast"]) == int(ours["shadow_rays"])
        assert float(ours["pixels_vs_reference"]) == 0.0 and float(ours["mrays_per_s"]) > 0
        assert ours["device"] and ours["driver"] and ours["commit"] and ours["date"]
        for row in rows[1 : len(ours_modes)]:  # our other accel modes: the same rays, the same answers
            assert float(row["pixels_vs_reference"]) == 0.0 and float(row["pixels_vs_ours"]) == 0.0, row
            assert int(row["rays_cast"]) == int(ours["rays_cast"]) and float(row["fps"]) > 0
            assert float(row["build_ms"]) > 0
        for row in rows[len(ours_modes) :]:
            assert float(row["segments_vs_reference"]) == 0.0 and float(row["pixels_vs_ours"]) == 0.0, row
            assert float(row["build_ms"]) > 0 and float(row["fps"]) > 0 and row["version"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["--peers", "povray"], "bad --peers"), (["--steps", "0"], "bad --steps"), (["--res", "10"], "bad resolution"),
     (["--check-pairs", "-1"], "bad --check-pairs"), (["--base-step", "0"], "bad --base-step")],
)  # fmt: skip
def test_script_usage_errors_are_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    p = _script([*args, "--out", str(tmp_path)], tmp_path)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines() == [p.stderr.strip()] and needle in p.stderr and "Traceback" not in p.stderr
    assert not list(tmp_path.glob("peers-*.csv"))
