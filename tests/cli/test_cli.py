"""The CLI end to end, in subprocesses with the validation layer on (HYBRIDVK_VALIDATION=2: any
message makes the command fail). Bad input must give one line on stderr and exit code 2."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from support import Cli

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure.bench import CSV_COLUMNS_TEMPLATE, PASS_COLUMNS
from hybrid_vk.native import Renderer
from hybrid_vk.scene import thesis_scene


def write_obj(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--res", "640x"], "640x"),
        (["--res", "0x480"], "0x480"),
        (["--res", "-1x2"], "-1x2"),
        (["--res", "abc"], "abc"),
        (["--res", "320x240,"], "''"),
        (["--res", "20000x100"], "maxImageDimension2D"),
        (["--steps", "0"], "--steps 0"),
        (["--steps", "1000"], "--steps 1000"),
        (["--steps", "x"], "'x'"),
        (["--spp", "0"], "--spp 0"),
        (["--spp", "-3"], "--spp -3"),
        (["--frames", "0"], "--frames 0"),
        (["--accel", "kdtree"], "kdtree"),
        (["--skips", "everything"], "everything"),
        (["--sampler", "halton"], "halton"),
        (["--spp", "4", "--adaptive", "4"], "adaptive first round 4 must be below spp 4"),
        (["--intersect", "exact"], "exact"),
        (["--origin", "random"], "random"),
        (["--primary", "magic"], "magic"),
        (["--seed", "-1"], "--seed -1"),
        (["--device", "no-such-gpu"], "no-such-gpu"),
        (["--device", "99"], "99"),
        (["--mesh", "missing.obj"], "missing.obj"),
        (["--bogus"], "--bogus"),
    ],
)
def test_bench_rejects_bad_input(tmp_path: Path, args: list[str], needle: str, cli: Cli) -> None:
    out = tmp_path / "out"
    p = cli.run(["bench", "--frames", "1", "--warmup", "0", "--steps", "1", "--res", "16x12", "--out", str(out),
                  *args], tmp_path)  # fmt: skip
    cli.usage_error(p, needle)
    assert not out.exists() or not any(out.iterdir()), "nothing may be written on bad input"


@pytest.mark.parametrize(
    ("name", "content", "needle"),
    [
        ("empty.obj", "", "empty"),
        ("garbage.obj", "\x00\x01 not a mesh \xff\n" * 20, "garbage.obj"),
        ("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        ("inf.obj", "v 0 0 0\nv 1 0 inf\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        ("truncated.stl", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0", "truncated.stl"),
        ("points.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         "property float z\nend_header\n0 0 0\n", "points.ply"),
    ],
)  # fmt: skip
def test_bad_mesh_files(tmp_path: Path, name: str, content: str, needle: str, cli: Cli) -> None:
    mesh = write_obj(tmp_path / name, content)
    out = tmp_path / "out"
    p = cli.run(["bench", "--mesh", str(mesh), "--res", "16x12", "--frames", "1", "--out", str(out)], tmp_path)
    cli.usage_error(p, needle)
    assert not out.exists()


def test_render_rejects_wrong_suffix(tmp_path: Path, cli: Cli) -> None:
    cli.usage_error(cli.run(["render", "--res", "16x12", "--shadow-out", "s.png"], tmp_path), "s.png")
    cli.usage_error(cli.run(["render", "--res", "16x12,32x24"], tmp_path), "one resolution")


def test_scene_rejects_bad_export(tmp_path: Path, cli: Cli) -> None:
    cli.usage_error(cli.run(["scene", "--step", "1", "--export", str(tmp_path / "s.txt")], tmp_path), ".txt")
    assert not (tmp_path / "s.txt").exists()


def test_bench_writes_csv_plot_and_table(tmp_path: Path, cli: Cli) -> None:
    out = tmp_path / "res"
    p = cli.run(["bench", "--res", "32x24,48x36", "--steps", "2", "--frames", "3", "--warmup", "1", "--out",
                  str(out)], tmp_path)  # fmt: skip
    assert p.returncode == 0, p.stderr
    csvs = sorted(out.glob("bench-*.csv"))
    pngs = sorted(out.glob("bench-*.png"))
    assert len(csvs) == 1 and len(pngs) == 1
    assert not list(out.glob(".*")), "no temporary files may remain"
    with open(csvs[0]) as fh:
        rows = list(csv.DictReader(fh))
    # the template with the raster frame's three passes, in frame order, where the pass columns go
    i = CSV_COLUMNS_TEMPLATE.index(PASS_COLUMNS)
    want = [*CSV_COLUMNS_TEMPLATE[:i], "raster_ms", "shadow_ms", "composite_ms", *CSV_COLUMNS_TEMPLATE[i + 1 :]]
    assert list(rows[0].keys()) == want
    assert len(rows) == 2 * 2 * 2  # resolutions x steps x accel
    for r in rows:
        assert r["device"] and r["driver"] and r["commit"] and r["date"]
        assert r["heap"] == "keep"  # HYBRIDVK_HEAP unset (hybrid_vk/heap.py)
        assert float(r["fps"]) > 0 and float(r["frame_ms_p5"]) <= float(r["frame_ms"]) <= float(r["frame_ms_p95"])
        assert int(r["shadow_rays"]) == int(r["width"]) * int(r["height"]) * 3  # the camera sees walls everywhere
        assert int(r["ray_triangle_tests"]) > 0
    none = {(r["width"], r["step"]): r for r in rows if r["accel"] == "none"}
    for r in rows:
        if r["accel"] == "spheres":  # the cull can only remove tests
            assert int(r["ray_triangle_tests"]) < int(none[(r["width"], r["step"])]["ray_triangle_tests"])
    table = p.stdout.strip().splitlines()
    assert table[0].split()[:3] == ["res", "step", "triangles"] and len(table) == 1 + len(rows)


def test_bench_compare_thesis(tmp_path: Path, cli: Cli) -> None:
    args = [
        "--res",
        "320x240",
        "--steps",
        "1",
        "--accel",
        "spheres",
        "--frames",
        "1",
        "--warmup",
        "0",
        "--compare-thesis",
    ]
    p, _ = cli.bench(tmp_path, args)
    assert "422.2" in p.stdout  # the thesis's 320x240 / 24 triangles / spheres figure
    (comparison,) = tmp_path.glob("bench-*-thesis.csv")
    with open(comparison) as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["ratio"]) == pytest.approx(float(row["fps"]) / 422.2, rel=1e-4)


def test_render_outputs(tmp_path: Path, cli: Cli, renderer: Renderer) -> None:
    p = cli.run(["render", "--res", "40x30", "--step", "2", "--spp", "4", "--out", "f.png", "--shadow-out", "s.npy",
                  "--gbuffer-out", "g.npz"], tmp_path)  # fmt: skip
    assert p.returncode == 0, p.stderr
    shadow = np.load(tmp_path / "s.npy")
    assert shadow.shape == (30, 40) and shadow.dtype == np.float32
    assert np.all((shadow >= 0) & (shadow <= 1)) and np.all(np.isin(shadow * 4, np.arange(5)))
    g = np.load(tmp_path / "g.npz")
    assert g["position"].shape == (30, 40, 3) and g["normal"].shape == (30, 40, 3) and g["hit"].dtype == bool
    assert g["hit"].all()
    # Row 0 is the top row: the camera looks down into the room, so the bottom row sees the floor
    # (y = 0) and the top row sees the back wall well above the camera's feet.
    assert np.allclose(g["position"][-1, :, 1], 0.0, atol=1e-4)
    assert (g["position"][0, :, 1] > 3.0).all()
    import matplotlib.image

    img = matplotlib.image.imread(tmp_path / "f.png")
    assert img.shape[:2] == (30, 40)
    # The files hold the library's own frame of the same configuration (the default options and
    # scene seed), rendered here in-process: the factor bit for bit, the image as PNG bytes.
    scene = thesis_scene(2, seed=1)
    upload(renderer, scene)
    renderer.configure(frame_config(scene, 40, 30, spp=4))
    renderer.render(1)
    assert np.array_equal(shadow, renderer.read_shadow())
    final = renderer.read_final()[..., :3]
    expected = tmp_path / "expected.png"
    matplotlib.image.imsave(expected, final, format="png")
    assert np.array_equal(img, matplotlib.image.imread(expected))
    assert len(np.unique(img[..., :3].reshape(-1, 3), axis=0)) > 8  # shaded, not one flat colour


def test_scene_export(tmp_path: Path, cli: Cli) -> None:
    assert cli.run(["scene", "--step", "3", "--export", "s.npz"], tmp_path).returncode == 0
    assert cli.run(["scene", "--step", "3", "--export", "s.obj"], tmp_path).returncode == 0
    z = np.load(tmp_path / "s.npz")
    assert z["vertices"].dtype == np.float32 and z["vertices"].shape[1] == 3
    assert z["faces"].dtype == np.int32 and z["faces"].shape == (12 + 216, 3)
    scene = thesis_scene(3)  # the file holds the scene the tool renders, value for value
    for key in ("vertices", "faces", "albedo", "object_ranges"):
        assert np.array_equal(z[key], getattr(scene, key)), key
    camera, light = scene.camera, scene.light
    expected = {
        "camera_eye": camera.eye, "camera_target": camera.target, "camera_up": camera.up,
        "camera_fov_y_deg": camera.fov_y_deg, "light_center": light.center, "light_radius": light.radius,
    }  # fmt: skip
    for key, want in expected.items():
        assert np.array_equal(z[key], np.asarray(want, dtype=np.float32)), key
    import trimesh

    m = trimesh.load(tmp_path / "s.obj", force="mesh", process=False)
    assert np.array_equal(np.asarray(m.faces), scene.faces) and np.allclose(m.vertices, z["vertices"], atol=1e-6)


def test_info(tmp_path: Path, cli: Cli) -> None:
    p = cli.run(["info"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "maxStorageBufferRange" in p.stdout and "driver:" in p.stdout and "<- chosen" in p.stdout
    assert "host heap: keep (" in p.stdout
    p = cli.run(["info"], tmp_path, {"HYBRIDVK_HEAP": "system"})
    assert p.returncode == 0 and "host heap: system (" in p.stdout


def test_help_everywhere(tmp_path: Path, cli: Cli) -> None:
    for verb in ([], ["bench"], ["render"], ["scene"], ["info"]):
        p = cli.run([*verb, "--help"], tmp_path)
        assert p.returncode == 0 and "usage:" in p.stdout


def test_bench_bvh_records_build_and_skips(tmp_path: Path, cli: Cli, renderer: Renderer) -> None:
    _, rows = cli.bench(tmp_path, ["--res", "32x24", "--steps", "5", "--accel", "spheres,bvh", "--frames", "2"])
    bvh = [r for r in rows if r["accel"] == "bvh"]
    spheres = {r["step"]: r for r in rows if r["accel"] == "spheres"}
    assert len(bvh) == 5
    for r in bvh:
        assert r["skips"] == "backfaces+enclosure+lightbackfaces+occluded" and float(r["bvh_build_ms"]) > 0
        # The row, from the CLI's own process, holds the library's figures for the same
        # configuration (the default options and scene seed) made here in-process.
        scene = thesis_scene(int(r["step"]), seed=1)
        upload(renderer, scene)
        renderer.configure(frame_config(scene, 32, 24, accel="bvh"))
        stats = renderer.scene_stats()
        assert int(r["occluded_objects"]) == stats.occluded_objects
        assert (int(r["bvh_nodes"]), int(r["bvh_depth"])) == (stats.bvh_nodes, stats.bvh_depth)
        assert int(r["ray_triangle_tests"]) < int(spheres[r["step"]]["ray_triangle_tests"])
    # Steps 4 and 5 have boxes hidden behind others at this size: the skip's count is not always 0.
    assert max(int(r["occluded_objects"]) for r in bvh) > 0
    assert all(r["skips"] == "-" and r["bvh_build_ms"] == "" and r["occluded_objects"] == "" for r in spheres.values())


def test_bench_marks_a_refused_configuration(tmp_path: Path, old_lavapipe: dict[str, str], cli: Cli) -> None:
    # On lavapipe 22.3, brute force at step 8 (52 500 triangles x 3 spp) passes the loop cap: refused.
    args = ["--res", "16x12", "--steps", "8", "--accel", "none", "--frames", "1", "--warmup", "0"]
    p, table = cli.bench(tmp_path, args, old_lavapipe)
    rows = {r["step"]: r for r in table}
    assert all(rows[str(k)]["status"] == "ok" for k in range(1, 8))
    assert rows["8"]["sampler"] == "cone" and rows["8"]["accel_requested"] == "none"  # the same identity columns
    assert rows["8"]["status"].startswith("refused: ") and "65535" in rows["8"]["status"] and rows["8"]["fps"] == ""
    warnings = [ln for ln in p.stderr.splitlines() if ln.startswith("hybridvk: warning:")]
    assert len(warnings) == 1 and "step 8 none: refused" in warnings[0]
    assert "Traceback" not in p.stderr


def test_bench_auto_records_its_choice(tmp_path: Path, cli: Cli) -> None:
    p, rows = cli.bench(
        tmp_path, ["--res", "32x24", "--steps", "2", "--accel", "auto", "--frames", "1", "--warmup", "0"]
    )
    notes = [ln for ln in p.stderr.splitlines() if ln.startswith("hybridvk: auto: thesis-step")]
    assert len(notes) == 2
    # The note names the choice and lists every prediction cheapest first: the row records that mode.
    # (At 32x24 one frame weighs the builds, so bvh or the grid may win; the model decides.)
    chosen = {m for ln in notes for m in re.findall(r"-> (\w+) \(", ln)}
    listed_first = {m for ln in notes for m in re.findall(r"frame\(s\): (\w+) ", ln)}
    assert len(chosen) == 1 and chosen == listed_first and chosen <= {"bvh", "grid"}
    assert [(r["accel_requested"], r["accel"]) for r in rows] == [("auto", *chosen)] * 2
    assert {r["sampler"] for r in rows} == {"cone"} and {r["adaptive"] for r in rows} == {"0"}


def test_bench_records_intersect_and_origin(tmp_path: Path, cli: Cli) -> None:
    """The robust rules are the default; the thesis's are one flag away; both land in the CSV."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    _, robust = cli.bench(tmp_path / "a", ["--res", "16x12", "--steps", "1", "--accel", "bvh", "--frames", "1"])
    _, thesis = cli.bench(tmp_path / "b", ["--res", "16x12", "--steps", "1", "--accel", "bvh", "--frames", "1",
                                       "--intersect", "mt", "--origin", "fixed"])  # fmt: skip
    assert [(r["intersect"], r["origin"], r["status"]) for r in robust] == [("watertight", "ulp", "ok")]
    assert [(r["intersect"], r["origin"], r["status"]) for r in thesis] == [("mt", "fixed", "ok")]


def test_failed_device_creation_is_quiet(tmp_path: Path) -> None:
    code = "from hybrid_vk.native import NativeError, Renderer\ntry:\n    Renderer(device=99)\n"
    code += "except NativeError as e:\n    print(e)"
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=False)
    assert p.returncode == 0 and "out of range" in p.stdout
    assert p.stderr == "", p.stderr  # no "Exception ignored in __del__"


def test_bad_validation_variable(tmp_path: Path, cli: Cli) -> None:
    p = cli.run(["render", "--res", "8x8"], tmp_path, {"HYBRIDVK_VALIDATION": "yes"})
    assert (
        p.returncode == 2 and p.stderr.strip() == "hybridvk: error: bad HYBRIDVK_VALIDATION 'yes': expected 0, 1 or 2"
    )


def test_bad_heap_variable(tmp_path: Path, cli: Cli) -> None:
    p = cli.run(["render", "--res", "8x8"], tmp_path, {"HYBRIDVK_HEAP": "forever"})
    assert (
        p.returncode == 2
        and p.stderr.strip() == "hybridvk: error: bad HYBRIDVK_HEAP 'forever': expected keep or system"
    )
    assert not list(tmp_path.glob("*.png"))  # nothing half-written


def test_seeds_mean_one_thing(tmp_path: Path, cli: Cli) -> None:
    """--seed seeds the light samples only, --scene-seed places the boxes."""

    def render(name: str, *args: str) -> tuple[np.ndarray, np.ndarray]:
        p = cli.run(["render", "--res", "64x48", "--step", "3", "--accel", "bvh", *args,
                     "--shadow-out", f"{name}.npy", "--gbuffer-out", f"{name}.npz"], tmp_path)  # fmt: skip
        assert p.returncode == 0, p.stderr
        return np.load(tmp_path / f"{name}.npy"), np.load(tmp_path / f"{name}.npz")["position"]

    shadow_a, position_a = render("a")
    shadow_b, position_b = render("b", "--seed", "2")
    assert np.array_equal(position_a, position_b)  # the same scene
    assert not np.array_equal(shadow_a, shadow_b)  # other light samples
    _, position_c = render("c", "--scene-seed", "2")
    assert not np.array_equal(position_a, position_c)  # other boxes
    (tmp_path / "out").mkdir()
    _, rows = cli.bench(tmp_path / "out", ["--res", "16x12", "--steps", "1", "--frames", "1", "--seed", "3",
                                           "--scene-seed", "4"])  # fmt: skip
    assert (rows[0]["seed"], rows[0]["scene_seed"]) == ("3", "4")


def test_a_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    command = " ".join([*Cli.command, "info"]) + " | head -1"
    p = subprocess.run(["bash", "-c", f"set -o pipefail; {command}"], cwd=tmp_path, capture_output=True, text=True,
                       check=False, timeout=120)  # fmt: skip
    assert p.stdout.startswith("device 0:") and p.stderr == "", p.stderr
    assert p.returncode == 0


def test_concurrent_runs_keep_every_result(tmp_path: Path, cli: Cli) -> None:
    out = tmp_path / "out"
    runs = [cli.start(["bench", "--res", "16x12", "--steps", "1", "--frames", "1", "--warmup", "0", "--out",
                       str(out)], tmp_path) for _ in range(3)]  # fmt: skip
    written = []
    for p in runs:
        _, stderr = p.communicate(timeout=300)
        assert p.returncode == 0, stderr
        (line,) = [ln for ln in stderr.splitlines() if ln.startswith("wrote ")]
        written += line.removeprefix("wrote ").split(", ")
    csvs = [Path(w) for w in written if w.endswith(".csv")]
    assert len(set(csvs)) == 3 and all(c.is_file() for c in csvs)  # three files, each named where it is
    assert sorted(out.glob("bench-*.csv")) == sorted(csvs) and len(list(out.glob("*.png"))) == 3
