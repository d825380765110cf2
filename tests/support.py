"""What several test files share: the CLI runner (the `cli` fixture, conftest.py, gives a Cli), one frame's
images, degenerate triangle soups, and the stability suite's ray rows with bvh frames changed."""

from __future__ import annotations

import csv
import dataclasses
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
import trimesh

from hybrid_vk.frame import frame_config
from hybrid_vk.measure import stability as st
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, Renderer
from hybrid_vk.references import mirror as ref
from hybrid_vk.scene import Scene

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

# Shadow factors must agree exactly with the float64 mirror on this fraction of pixels: 3 of 3072
# may be knife-edge.
MIN_SHADOW_MATCH = 0.999
# A test is only meaningful where sample points matter: penumbra pixels (0 < factor < 1) must be
# ten times the allowed mismatch, so a wrong hash or sampler cannot hide inside the allowance.
MIN_PENUMBRA = 10 * (1 - MIN_SHADOW_MATCH)


def cli_env(extra_env: dict[str, str] | None = None) -> dict[str, str]:
    """The CLI's environment in tests: the validation layer with synchronization validation (any
    message fails the command), and the run's shader cache (tests/conftest.py)."""
    return {**os.environ, "HYBRIDVK_VALIDATION": "2", **(extra_env or {})}


class Cli:
    """Runs `hybridvk` in a subprocess. cwd should be a scratch folder, so that the installed package
    is imported, not the source tree."""

    command = (sys.executable, "-m", "hybrid_vk.cli")

    def run(self, args: list[str], cwd: Path, extra_env: dict[str, str] | None = None,
            timeout: float = 300) -> subprocess.CompletedProcess[str]:  # fmt: skip
        return subprocess.run([*self.command, *args], cwd=cwd, env=cli_env(extra_env), capture_output=True,
                              check=False, text=True, timeout=timeout)  # fmt: skip

    def start(self, args: list[str], cwd: Path, extra_env: dict[str, str] | None = None) -> subprocess.Popen[str]:
        return subprocess.Popen([*self.command, *args], cwd=cwd, env=cli_env(extra_env), text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip

    def bench(self, tmp_path: Path, args: list[str], extra_env: dict[str, str] | None = None
              ) -> tuple[subprocess.CompletedProcess[str], list[dict[str, str]]]:  # fmt: skip
        """Runs `hybridvk bench ARGS --out tmp_path`, which must succeed; returns it and its CSV's rows."""
        p = self.run(["bench", *args, "--out", str(tmp_path)], tmp_path, extra_env)
        assert p.returncode == 0, p.stderr
        (path,) = tmp_path.glob("bench-*Z.csv")  # not the -thesis.csv beside it
        with open(path) as fh:
            return p, list(csv.DictReader(fh))

    @staticmethod
    def usage_error(p: subprocess.CompletedProcess[str], needle: str) -> None:
        """Bad input: exit 2 and one line on stderr naming the problem, nothing on stdout."""
        assert p.returncode == 2, (p.returncode, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1, p.stderr
        assert lines[0].startswith("hybridvk: error:"), p.stderr
        assert needle in lines[0], p.stderr
        assert "Traceback" not in p.stderr
        assert p.stdout == ""


def shadow_and_position(
    r: Renderer,
    scene: Scene,
    accel: str,
    primary: str = "raster",
    *,
    skips: tuple[str, ...] = (),
    res: tuple[int, int] = (64, 48),
    seed: int = 3,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """One frame (spp 3) of `scene`, already uploaded: its shadow factor and G-buffer position."""
    r.configure(frame_config(scene, *res, spp=3, accel=accel, primary=primary, seed=seed, skips=skips))
    r.render(1)
    return r.read_shadow(), r.read_gbuffer()[0]


def icosphere_scene() -> Scene:
    """A user mesh: a closed subdivided icosphere (642 vertices), cut by place_mesh into objects."""
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return place_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64), name="icosphere")


def differing(a: npt.NDArray[np.float32], b: npt.NDArray[np.float32]) -> float:
    return float(np.mean(a != b))


def _random_triangles(rng: np.random.Generator, n: int, scale: float = 1.0) -> npt.NDArray[np.float32]:
    centres = rng.uniform(-1, 1, size=(n, 1, 3))
    return (centres + scale * rng.normal(size=(n, 3, 3))).astype(np.float32)


def degenerate_triangles() -> dict[str, npt.NDArray[np.float32]]:
    rng = np.random.default_rng(5)
    coplanar = _random_triangles(rng, 3000, 0.05)
    coplanar[..., 2] = 0.25
    huge_among_tiny = _random_triangles(rng, 3000, 1e-3)
    huge_among_tiny[0] = [[-1e3, -1e3, 0.5], [1e3, -1e3, 0.5], [0, 1e3, 0.5]]
    return {
        "one point": np.full((2000, 3, 3), 0.5, dtype=np.float32),
        "coplanar": coplanar,
        "huge among tiny": huge_among_tiny,
        "one triangle": _random_triangles(rng, 1),
    }


@dataclass(frozen=True)
class Frame:
    shadow: F32  # (H, W)
    position: F32  # (H, W, 4), w = 1 on a surface
    normal: F32  # (H, W, 4)


def render_frame(r: Renderer, cfg: FrameConfig) -> Frame:
    r.configure(cfg)
    r.render(1)
    position, normal = r.read_gbuffer()
    return Frame(r.read_shadow(), position, normal)


def f32(x: float) -> float:
    return float(np.float32(x))


@dataclass(frozen=True)
class ShadowReference:
    factor: F64  # (H, W), 0 where no surface
    surface: npt.NDArray[np.bool_]  # (H, W)
    origins: F64  # (P, 3)
    targets: F64  # (P, spp, 3)
    blockers: npt.NDArray[np.int64]  # (P, spp) first blocking triangle, -1 if none, -2 behind the receiver


def mirror_shadow(scene: Scene, cfg: FrameConfig, frame: Frame) -> ShadowReference:
    # The device receives the light and the offset as float32: frame_segments gives the reference the same values.
    surface, origins, targets, behind = ref.frame_segments(
        cfg, frame.position, frame.normal, max_coordinate=scene.max_coordinate()
    )
    blockers = ref.shadow_first_blockers(scene.triangles(), origins, targets, behind)
    factor = np.zeros(surface.shape)
    factor[surface] = ref.adaptive_fraction(blockers != ref.UNBLOCKED, cfg.adaptive)
    return ShadowReference(factor, surface, origins, targets, blockers)


def as_shader_float(factor: F64, spp: int) -> F32:
    """The factor as shadow.comp stores it: float32(blocked count) / float32(spp)."""
    return np.rint(factor * spp).astype(np.float32) / np.float32(spp)


def check_against_mirror(scene: Scene, cfg: FrameConfig, frame: Frame, label: str) -> ShadowReference:
    expected = mirror_shadow(scene, cfg, frame)
    match = frame.shadow == as_shader_float(expected.factor, cfg.spp)
    penumbra = float(((expected.factor > 0) & (expected.factor < 1)).mean())
    differ = int((~match).sum())
    print(f"{label}: {differ} of {match.size} pixels differ ({match.mean():.5f} match), penumbra {penumbra:.4f}")
    assert penumbra >= MIN_PENUMBRA, f"{label}: too little penumbra ({penumbra:.4f}) for the test to mean anything"
    assert match.mean() >= MIN_SHADOW_MATCH, f"{label}: only {match.mean():.5f} of pixels match the reference"
    return expected


def with_light_backfaces(cfg: FrameConfig, on: bool) -> FrameConfig:
    """`cfg` with the light-backface skip added to its skips, or taken out of them."""
    others = tuple(s for s in cfg.skips if s != "lightbackfaces")
    return dataclasses.replace(cfg, skips=(*others, "lightbackfaces") if on else others)


# The stability suite's cases whose rows come from shadow rays (and so from a bvh walk).
STABILITY_RAY_ROWS = {"contact": st.contact_rays, "scale": st.case_scale, "certainly-lit": st.certainly_lit_rays}


def stability_rows(
    r: Renderer, case: str, monkeypatch: pytest.MonkeyPatch, change: Callable[[FrameConfig], FrameConfig]
) -> list[st.Row]:
    """The case's ray rows (quick sizes) with every bvh frame of it `change`d."""
    plain = st.frame_config

    def changed(*args: object, **kw: object) -> FrameConfig:
        cfg = plain(*args, **kw)  # type: ignore[arg-type]
        return change(cfg) if cfg.accel == "bvh" else cfg

    monkeypatch.setattr(st, "frame_config", changed)
    try:
        return list(STABILITY_RAY_ROWS[case](r, st.QUICK))
    finally:
        monkeypatch.setattr(st, "frame_config", plain)
