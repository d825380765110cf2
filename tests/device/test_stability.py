"""The stability suite (hybrid_vk/measure/stability.py) at its --quick sizes, each case with its
thresholds, under the validation layer. A case's rows with a threshold must all pass; the
assertions below also pin what each case must have measured, so a case that silently measures
nothing fails too."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from support import Cli

from hybrid_vk.measure import stability as st
from hybrid_vk.native import Renderer

# make sanitize (scripts/sanitize.sh) runs the cases whose host paths the others do not reach:
# degenerate meshes, the leak grid's exact edges, fresh processes, the verb itself. The rest render
# the same code paths with other parameters, and under ASan would take most of the run.
SANITIZE = pytest.mark.sanitize


def _rows(r: Renderer, case: str) -> list[st.Row]:
    rows = list(st.CASES[case](r, st.QUICK))
    for row in rows:
        print(st.format_row(row))
    failed = [row for row in rows if row.passed is False]
    assert not failed, failed
    return rows


def test_certainly_lit(renderer: Renderer) -> None:
    rows = _rows(renderer, "certainly-lit")
    rays = [row for row in rows if row.parameters.startswith("elevation")]
    robust = [row for row in rays if "origin ulp" in row.parameters]
    assert len(robust) == 8 and all(row.passed for row in robust)  # 4 elevations x 2 positions, 0 acne
    assert all(int(row.measured.split(" of ")[1].split()[0]) > 100 for row in robust)  # enough pixels tested
    # The fixed epsilon, 1e-4 of the scene's size, is too small once the scene sits at 1e4: acne.
    shifted_fixed = [row for row in rays if "shift 10000, origin fixed" in row.parameters]
    assert any(not row.measured.startswith("0 of") for row in shifted_fixed)
    # The certainly-lit skip gives the same image in all 16 configurations, and answers pixels
    # (at least where the light is not a sliver at 1e4).
    skip = [row for row in rows if row.parameters.startswith("lit skip")]
    assert len(skip) == 16 and all(row.passed for row in skip)
    assert all(int(row.measured.split()[0]) > 100 for row in skip if "shift 0," in row.parameters)
    # Shadow maps: every elevation, scale and shift, each technique on the certainly-lit floor and
    # PCF's acne proper on the floor alone; 0 required for hard and PCSS (and PCF alone) up to
    # the ray rows' translation limit.
    maps = [row for row in rows if row.parameters.startswith("map-")]
    transforms = len(st.MAP_ELEVATIONS) + len(st.SCALES) + len(st.SHIFTS)
    assert len(maps) == transforms * (len(st.MAP_TECHNIQUES) + 1)
    required = [row for row in maps if row.passed is not None]
    assert len(required) == (transforms - sum(t > st.SHIFT_REQUIRED for t in st.SHIFTS)) * 3
    assert all(row.passed for row in required)


@SANITIZE
def test_edge_leaks(renderer: Renderer) -> None:
    rows = _rows(renderer, "leaks")
    assert [row.passed for row in rows if row.parameters.startswith("watertight")] == [True, True]
    # Moller-Trumbore does leak through the same edges (measured 8 of 16384 at 128x128).
    assert any(not row.measured.startswith("0 of") for row in rows if row.parameters.startswith("mt"))


@SANITIZE
def test_watertight_without_fp64_does_not_leak(tmp_path: Path) -> None:
    """The fallback for devices without shaderFloat64 (forced by HYBRIDVK_DISABLE_FP64=1, read at
    device creation, hence a fresh process) leaks nowhere either."""
    code = (
        "from hybrid_vk.native import Renderer\n"
        "from hybrid_vk.measure import stability as st\n"
        "with Renderer(validation=2) as r:\n"
        "    assert not r.device.shader_float64\n"
        "    print(*st.count_leaks(r, 128, intersect='watertight', accel='bvh'), r.validation_messages()[0])\n"
    )
    env = dict(os.environ, HYBRIDVK_DISABLE_FP64="1")
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, check=False, timeout=300
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["0", "16384", "0"]


def test_contact(renderer: Renderer) -> None:
    rows = _rows(renderer, "contact")
    maps = [row for row in rows if row.parameters.startswith("map-")]
    assert len(maps) == len(st.MAP_TECHNIQUES) * (len(st.CONTACT_GAPS) + 1)  # reported, with no threshold
    rows = [row for row in rows if not row.parameters.startswith("map-")]
    smallest = {row.parameters.split()[-1]: row.measured for row in rows if "smallest" in row.parameters}
    assert float(smallest["ulp"]) <= st.CONTACT_ULP_GAP
    # The fixed offset (1e-4 of a scene of size ~17) lifts origins above gaps below ~1e-3.
    assert smallest["fixed"] == "none" or float(smallest["fixed"]) > float(smallest["ulp"])


def test_scale_invariance_and_envelope(renderer: Renderer) -> None:
    rows = _rows(renderer, "scale")
    scaled = [row for row in rows if row.case == "4 scale invariance"]
    assert len(scaled) == 2 * len(st.SCALES) and all(row.passed for row in scaled)
    assert sum(row.passed is True for row in rows if row.case == "4 translation") == 1  # robust at 1e2


def test_light_extremes(renderer: Renderer) -> None:
    rows = _rows(renderer, "light")
    # 5 lights, each plain and with each denoiser, 2 checks of the plain factor, 6 rows per map technique
    assert len(rows) == 5 * (1 + len(st.DENOISERS)) + 2 + 6 * len(st.MAP_TECHNIQUES) and all(row.passed for row in rows)


@SANITIZE
def test_degenerate_geometry(renderer: Renderer) -> None:
    rows = _rows(renderer, "degenerate")
    assert len(rows) == 10 and all(row.passed for row in rows)


def test_resolution_and_samples(renderer: Renderer) -> None:
    rows = _rows(renderer, "resolution")
    assert all(row.passed for row in rows[:3])  # 1x1, 1xN, Nx1 rendered
    assert rows[3].passed  # one past maxImageDimension2D: refused
    assert [row.passed for row in rows[-2:]] == [True, True]  # spp 1 and 1024 match the reference


@SANITIZE
def test_determinism(renderer: Renderer) -> None:
    rows = _rows(renderer, "determinism")
    assert [row.passed for row in rows] == [True, True]


@SANITIZE
def test_stability_cli_writes_csv(tmp_path: Path, cli: Cli) -> None:
    """`hybridvk stability --quick --cases ... --out` prints the table, writes the same rows as CSV,
    exits 0. Two cases only: every case's checks run in-process above; this is the verb's plumbing."""
    out = tmp_path / "stability.csv"
    # A guard against a hang, not a speed test (under `make sanitize`, ASan slows it several times).
    p = cli.run(["stability", "--quick", "--cases", "leaks,determinism", "--out", str(out)], tmp_path, timeout=900)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    assert {row["case"] for row in rows} == {"2 edge/vertex leaks", "8 determinism"}
    assert len(rows) >= 4 and {row["passed"] for row in rows} <= {"pass", "info"}
    assert p.stdout.strip().splitlines()[-1] == f"{len(rows)} checks, 0 failed"
    assert list(rows[0]) == st.CSV_COLUMNS


@SANITIZE
def test_stability_cli_bad_case_is_usage_error(tmp_path: Path, cli: Cli) -> None:
    p = cli.run(["stability", "--quick", "--cases", "leaks,nosuch"], tmp_path, timeout=60)
    assert p.returncode == 2 and p.stderr.startswith("hybridvk: error:") and "nosuch" in p.stderr


@SANITIZE
def test_stability_cli_bad_out_is_usage_error(tmp_path: Path, cli: Cli) -> None:
    p = cli.run(["stability", "--quick", "--out", str(tmp_path / "x.txt")], tmp_path, timeout=60)
    assert p.returncode == 2 and p.stderr.startswith("hybridvk: error:") and "Traceback" not in p.stderr
    assert not (tmp_path / "x.txt").exists()


@pytest.mark.parametrize("n", [8, 64])
def test_leak_grid_rays_are_exactly_on_edges(n: int) -> None:
    """The premise of the leak case, checked in exact integer arithmetic: every pixel's ray (as
    the shader forms it, direction (ndc.x, -ndc.y, -1)) passes through a grid corner, or lies in
    the plane of the eye and the edge or diagonal whose midpoint direction it is."""
    scene, _ = st.leak_scene(n)
    k = n // 2 + 1
    # Corner offsets from the eye times 4096 n are integers below 2^26: products stay exact in int64.
    rel = (scene.vertices[: k * k].astype(np.float64) - [0.0, 0.0, 2.0]) * (4096 * n)
    assert np.array_equal(rel, np.rint(rel))
    front = rel.astype(np.int64).reshape(k, k, 3)
    for r in range(n):
        for c in range(n):
            d = np.array([2 * c + 1 - n, -(2 * r + 1 - n), -n], dtype=np.int64)  # n * direction
            a = front[(r - r % 2) // 2, (c - c % 2) // 2]
            b = front[(r + r % 2) // 2, (c + c % 2) // 2]
            if r % 2 == 0 and c % 2 == 0:
                assert not np.cross(a, d).any()  # the ray passes through the corner
            else:
                assert int(np.dot(np.cross(a, b), d)) == 0  # the ray meets the edge/diagonal a-b
