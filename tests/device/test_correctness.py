"""The GPU passes against the independent float64 CPU reference (hybrid_vk/references/mirror.py).

The shadow comparisons feed the reference the GPU's own G-buffer, so both sides trace the same
segments to the same light samples; the shader works in float32, so only knife-edge segments
(grazing a triangle edge within float32 rounding) may legitimately disagree. Shadow factors are
multiples of 1/spp, so they are compared exactly, never within a tolerance.
"""

from __future__ import annotations

import shutil
import subprocess
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
import trimesh
from support import MIN_SHADOW_MATCH, as_shader_float, check_against_mirror, f32, render_frame

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.mesh import place_mesh
from hybrid_vk.native import FrameConfig, Renderer
from hybrid_vk.references import mirror as ref
from hybrid_vk.scene import Scene, thesis_scene

STEPS = (1, 2, 3, 4)
ACCELS = ("none", "spheres")
PRIMARIES = ("raster", "ray")
WIDTH, HEIGHT, SPP = 64, 48, 3
SEED = 7  # not frame_config's default 1, so a seed that is ignored or mis-bound shows
F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


def _config(
    scene: Scene,
    accel: str = "none",
    primary: str = "raster",
    *,
    width: int = WIDTH,
    height: int = HEIGHT,
    spp: int = SPP,
    seed: int = SEED,
    sampler: str = "volume",
    adaptive: int = 0,
    origin: str = "fixed",
    intersect: str = "mt",
) -> FrameConfig:
    return frame_config(scene, width, height, spp=spp, accel=accel, primary=primary, seed=seed, sampler=sampler,
                        origin=origin, intersect=intersect, adaptive=adaptive)  # fmt: skip


# --- 1. The hash ------------------------------------------------------------------------------

_MASK = 0xFFFFFFFF


def _pcg4d_python(v: tuple[int, ...]) -> tuple[int, int, int, int]:
    """rng.glsl's pcg4d transcribed into plain Python ints, independent of NumPy."""
    x, y, z, w = ((a * 1664525 + 1013904223) & _MASK for a in v)
    x = (x + y * w) & _MASK
    y = (y + z * x) & _MASK
    z = (z + x * y) & _MASK
    w = (w + y * z) & _MASK
    x, y, z, w = (a ^ (a >> 16) for a in (x, y, z, w))
    x = (x + y * w) & _MASK
    y = (y + z * x) & _MASK
    z = (z + x * y) & _MASK
    w = (w + y * z) & _MASK
    return x, y, z, w


# Pinned outputs (from _pcg4d_python, and the paper's listing compiled as C below): a change to
# any implementation shows here.
_PINNED_PCG4D = [
    ((0, 0, 0, 0), (251852841, 760645481, 850445371, 3542436074)),
    ((1, 2, 3, 4), (908250390, 4044648920, 3775961919, 45698095)),
    ((_MASK, _MASK, _MASK, _MASK), (2538526866, 3222658151, 2677364576, 2713428488)),
]


@pytest.mark.parametrize(("v", "pinned"), _PINNED_PCG4D)
def test_pcg4d_pinned_values(v: tuple[int, int, int, int], pinned: tuple[int, int, int, int]) -> None:
    assert _pcg4d_python(v) == pinned
    assert tuple(int(h) for h in ref.pcg4d(*v)) == pinned


# Jarzynski & Olano 2020 ("Hash Functions for GPU Rendering", JCGT 9(3)), its pcg4d listing as C:
# uint32_t wraps as GLSL's uint does. The pinned values' third source, apart from both Pythons.
_PCG4D_C = r"""
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char** argv) {
    uint32_t v[4];
    for (int i = 0; i < 4; ++i) v[i] = (uint32_t)strtoul(argv[1 + i], 0, 10);
    for (int i = 0; i < 4; ++i) v[i] = v[i] * 1664525u + 1013904223u;
    v[0] += v[1] * v[3]; v[1] += v[2] * v[0]; v[2] += v[0] * v[1]; v[3] += v[1] * v[2];
    for (int i = 0; i < 4; ++i) v[i] ^= v[i] >> 16u;
    v[0] += v[1] * v[3]; v[1] += v[2] * v[0]; v[2] += v[0] * v[1]; v[3] += v[1] * v[2];
    printf("%u %u %u %u\n", v[0], v[1], v[2], v[3]);
    return argc == 5 ? 0 : 1;
}
"""


def test_pcg4d_pinned_values_from_the_papers_listing(tmp_path: Path) -> None:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    (tmp_path / "pcg4d.c").write_text(_PCG4D_C)
    subprocess.run([cc, "-O0", "-o", str(tmp_path / "pcg4d"), str(tmp_path / "pcg4d.c")], check=True, timeout=60)
    for v, pinned in _PINNED_PCG4D:
        out = subprocess.run([str(tmp_path / "pcg4d"), *map(str, v)], capture_output=True, text=True, check=True)
        assert tuple(int(h) for h in out.stdout.split()) == pinned, v


def test_pcg4d_matches_python_ints_without_warnings() -> None:
    rng = np.random.default_rng(5)
    lanes = rng.integers(0, 1 << 32, size=(4, 200), dtype=np.uint64)
    lanes[:, :4] = [[0, 1, _MASK, 1 << 31]] * 4  # edges of the range too
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # wrap-around must be silent, as in GLSL
        got = np.stack(ref.pcg4d(*lanes))
    assert got.dtype == np.uint32
    want = np.array([_pcg4d_python(tuple(int(a) for a in col)) for col in lanes.T], dtype=np.uint64).T
    assert np.array_equal(got, want)


def _half_space_scene(axis: int) -> Scene:
    """The empty room plus one quad through the light's centre, normal to world ``axis``, spanning
    the room. The camera sees only the plane's near side, so a segment is blocked exactly when its
    light sample lies beyond the plane."""
    base = thesis_scene(1)
    lo, hi = base.vertices[:8].min(axis=0), base.vertices[:8].max(axis=0)
    a, b = (k for k in range(3) if k != axis)
    quad = np.empty((4, 3), dtype=np.float32)
    quad[:, axis] = base.light.center[axis]
    quad[:, a] = [lo[a], hi[a], hi[a], lo[a]]
    quad[:, b] = [lo[b], lo[b], hi[b], hi[b]]
    vertices = np.concatenate([base.vertices[:8], quad])
    faces = np.concatenate([base.faces[:12], [[8, 9, 10], [8, 10, 11]]]).astype(np.int32)
    albedo = np.concatenate([base.albedo[:12], np.full((2, 3), 0.5, dtype=np.float32)])
    ranges = np.array([[0, 12], [12, 2]], dtype=np.uint32)
    return replace(base, name=f"half-space-{axis}", vertices=vertices, faces=faces, albedo=albedo, object_ranges=ranges)


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_hash_observed_on_gpu(renderer: Renderer, axis: int, spp: int) -> None:
    """Each sample's blocked bit is a function of one hash lane, so the image shows the hash.

    sample_ball's offset is (s cos phi, s sin phi, z) with z = 1 - 2 u.y and phi = 2 pi u.z. The
    eye (0, 2.6, 1.6) is on the low-x, low-y, high-z side of the light's centre (0.8, 4.2, -2), so:
    x-plane: blocked iff cos(phi) > 0 (u.z < 1/4 or u.z > 3/4); y-plane: iff sin(phi) > 0
    (0 < u.z < 1/2); z-plane: iff z < 0 (u.y > 1/2, the top bit of h.y). Exactly on the plane has
    probability 2^-24 a sample.
    """
    scene = _half_space_scene(axis)
    eye, center = np.asarray(scene.camera.eye), np.asarray(scene.light.center)
    assert list(np.sign(eye - center)) == [-1, -1, 1]  # the sides the predicates assume
    upload(renderer, scene)
    cfg = _config(scene, spp=spp, seed=0xDEADBEEF)  # high seed bits matter too
    frame = render_frame(renderer, cfg)
    rows, cols, samples = np.meshgrid(np.arange(HEIGHT), np.arange(WIDTH), np.arange(spp), indexing="ij")
    _, hy, hz, _ = ref.pcg4d(cols, rows, samples, cfg.seed)
    uz = (hz >> np.uint32(8)).astype(np.float64) * 2.0**-24
    beyond = [(uz < 0.25) | (uz > 0.75), (uz > 0.0) & (uz < 0.5), hy >= np.uint32(1 << 31)][axis]
    expected = as_shader_float(beyond.mean(axis=2), spp)
    assert (frame.position[..., 3] != 0).all()
    match = frame.shadow == expected
    print(f"axis {axis} spp {spp}: {int((~match).sum())} pixels differ, mean factor {frame.shadow.mean():.3f}")
    assert 0.3 < frame.shadow.mean() < 0.7  # about half the samples are blocked: the bits vary
    assert match.mean() >= MIN_SHADOW_MATCH


# --- 2, 3. Shadow factor vs the reference; accel modes agree -----------------------------------


@pytest.mark.parametrize("primary", PRIMARIES)
@pytest.mark.parametrize("accel", ACCELS)
@pytest.mark.parametrize("step", STEPS)
def test_shadow_matches_reference(
    renderer: Renderer, step_scenes: dict[int, Scene], step: int, accel: str, primary: str
) -> None:
    scene = step_scenes[step]
    upload(renderer, scene)
    cfg = _config(scene, accel, primary)
    check_against_mirror(scene, cfg, render_frame(renderer, cfg), f"step {step} {accel}/{primary}")


@pytest.mark.sanitize
@pytest.mark.parametrize("primary", PRIMARIES)
@pytest.mark.parametrize("step", STEPS)
def test_accel_modes_identical(renderer: Renderer, step_scenes: dict[int, Scene], step: int, primary: str) -> None:
    """The sphere cull is conservative and keeps buffer order, so it may change nothing at all,
    neither the shadow image nor (for --primary ray, which traces with it too) the G-buffer."""
    scene = step_scenes[step]
    upload(renderer, scene)
    none = render_frame(renderer, _config(scene, "none", primary))
    spheres = render_frame(renderer, _config(scene, "spheres", primary))
    assert np.array_equal(none.shadow, spheres.shadow)
    assert np.array_equal(none.position, spheres.position)
    assert np.array_equal(none.normal, spheres.normal)


# --- 4. Primary visibility vs a float64 ray cast -----------------------------------------------

PRIMARY_SIZE = (128, 96)  # finer than the shadow tests: more silhouette pixels to be wrong on
# Position tolerances as fractions of scene.extent() (~12.4 for the room). One pixel spans
# ~4e-3 of it here, so either bound fails any camera error of a small fraction of a pixel. The
# float32 rounding they allow for: coordinates up to ~extent/2 have an ulp of ~5e-9 * extent;
# the worst measured errors are ~8e-6 (raster, grazing floor at 256x192) and ~2e-6 (ray).
# Raster interpolates across the triangle with a float32 view_proj, ray solves Moller-Trumbore
# per pixel in float32; the latter is allowed 10x less.
POSITION_TOL = {"raster": 1e-4, "ray": 1e-5}
# Measured agreement: 100% of pixels for steps 1-4 at 128x96 (both primaries); at 256x192 one
# raster silhouette pixel in 49152 hits a different surface. 99.9% leaves room for ~12 such.
MIN_POSITION_MATCH = 0.999
# Where positions agree, the normal must be bit-identical to the hit face's (facing the eye):
# the GPU stores the uploaded float32 normal or its exact negation. At a box edge the two sides
# may pick different faces at the same point (measured: 1 pixel in ~6000), hence not 100%.
MIN_NORMAL_MATCH = 0.995


@pytest.mark.parametrize("primary", PRIMARIES)
@pytest.mark.parametrize("step", STEPS)
def test_gbuffer_matches_ray_cast(renderer: Renderer, step_scenes: dict[int, Scene], step: int, primary: str) -> None:
    scene = step_scenes[step]
    upload(renderer, scene)
    width, height = PRIMARY_SIZE
    cfg = _config(scene, "none", primary, width=width, height=height)
    frame = render_frame(renderer, cfg)
    dirs = ref.camera_rays(cfg.eye, cfg.target, cfg.up, cfg.fov_y_deg, width=width, height=height)
    _, tri, position = ref.primary_reference(scene.triangles(), cfg.eye, dirs)
    both = (frame.position[..., 3] != 0) & (tri >= 0)
    assert both.mean() > 0.99  # the closed room: every primary ray hits something
    error = np.linalg.norm(frame.position[..., :3] - position, axis=-1) / scene.extent()
    agree = both & (error <= POSITION_TOL[primary])
    face = scene.face_normals()[np.maximum(tri, 0)].astype(np.float64)
    toward_eye = np.einsum("hwc,hwc->hw", face, np.asarray(cfg.eye) - position) >= 0
    face = np.where(toward_eye[..., None], face, -face).astype(np.float32)
    normal_ok = np.all(frame.normal[..., :3] == face, axis=-1)
    fraction = agree.sum() / both.sum()
    tol = POSITION_TOL[primary]
    worst = error[agree].max()
    print(
        f"step {step} {primary}: positions agree on {fraction:.5f} (tol {tol:g} x extent, worst agreeing {worst:.2e})"
    )
    print(f"step {step} {primary}: normals exact on {normal_ok[agree].mean():.5f} of agreeing pixels")
    assert fraction >= MIN_POSITION_MATCH
    assert normal_ok[agree].mean() >= MIN_NORMAL_MATCH


# --- 5. Triangle-test counts ---------------------------------------------------------------------

# Counts are sums over all rays, so a knife-edge ray changes them by at most a few triangle counts;
# measured: exactly equal (none) for steps 1-4.
COUNT_RTOL = 1e-4
# The device pads each bounding sphere by ~1e-5 of the scene's coordinates, which lets a few
# grazing segments through that the exact cull rejects (measured: +12 tests in 115 734, step 1).
SPHERE_COUNT_RTOL = 1e-3


@pytest.mark.parametrize("step", STEPS)
def test_count_tests_match_reference(renderer: Renderer, step_scenes: dict[int, Scene], step: int) -> None:
    scene = step_scenes[step]
    upload(renderer, scene)
    cfg = _config(scene, "none")
    frame = render_frame(renderer, cfg)
    expected = check_against_mirror(scene, cfg, frame, f"step {step} counts")
    counts = renderer.count_tests()
    tests, rays = counts.triangle_tests, counts.shadow_rays
    assert counts.truncated_pixels == 0 and counts.rays_cast == rays  # none/spheres: no skips
    assert rays == int(expected.surface.sum()) * cfg.spp
    want = ref.count_tests_none(expected.blockers, scene.triangle_count)
    assert tests <= rays * scene.triangle_count
    print(f"step {step} none: {tests} tests on the device, {want} in the reference, {rays} rays")
    assert abs(tests - want) <= COUNT_RTOL * want

    renderer.configure(replace(cfg, accel="spheres"))
    renderer.render(1)
    culled_counts = renderer.count_tests()
    culled, culled_rays = culled_counts.triangle_tests, culled_counts.shadow_rays
    want_culled = ref.count_tests_spheres(
        expected.blockers, expected.origins, expected.targets, scene.object_spheres(), scene.object_ranges
    )
    print(f"step {step} spheres: {culled} tests on the device, {want_culled} with exact culls")
    assert culled_rays == rays
    assert culled <= tests  # the cull only ever skips tests
    assert want_culled <= culled <= want_culled * (1 + SPHERE_COUNT_RTOL)  # padding only adds tests


# --- 6. A user mesh ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def torus_scene() -> Scene:
    """A tilted torus: it shadows itself through its hole, and place_mesh cuts it into objects."""
    c, s = np.cos(np.radians(60.0)), np.sin(np.radians(60.0))
    tilt = np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])  # 60 degrees about x
    mesh = trimesh.creation.torus(1.0, 0.35, major_sections=24, minor_sections=12, transform=tilt)
    return place_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64), name="torus")


@pytest.mark.parametrize("primary", PRIMARIES)
def test_user_mesh_shadow(renderer: Renderer, torus_scene: Scene, primary: str) -> None:
    upload(renderer, torus_scene)
    assert len(torus_scene.object_ranges) > 2  # the cull has several mesh objects to skip
    cfg = _config(torus_scene, "none", primary)
    none = render_frame(renderer, cfg)
    expected = check_against_mirror(torus_scene, cfg, none, f"torus none/{primary}")
    spheres = render_frame(renderer, replace(cfg, accel="spheres"))
    assert np.array_equal(none.shadow, spheres.shadow)
    # The one-call form of the reference gives the same factors as the pieces used above.
    one_call = ref.shadow_factor_reference(
        torus_scene.triangles(),
        none.position,
        none.normal,
        spp=cfg.spp,
        seed=cfg.seed,
        center=tuple(f32(c) for c in cfg.light_center),
        radius=f32(cfg.light_radius),
        offset=f32(cfg.shadow_offset),
        sampler=cfg.sampler,
    )
    assert np.array_equal(one_call, expected.factor)


# --- 7. Sanity of every mode -------------------------------------------------------------------


@pytest.mark.sanitize
@pytest.mark.parametrize("primary", PRIMARIES)
@pytest.mark.parametrize("accel", ACCELS)
def test_outputs_finite_and_in_range(
    renderer: Renderer, step_scenes: dict[int, Scene], accel: str, primary: str
) -> None:
    scene = step_scenes[2]
    upload(renderer, scene)
    frame = render_frame(renderer, _config(scene, accel, primary, width=16, height=12, spp=5))
    assert frame.shadow.shape == (12, 16)
    for image in (frame.shadow, frame.position, frame.normal):
        assert np.isfinite(image).all()
    assert ((frame.shadow >= 0) & (frame.shadow <= 1)).all()
    assert np.array_equal(frame.shadow, as_shader_float(frame.shadow.astype(np.float64), 5))  # k / spp
    assert np.isin(frame.position[..., 3], [0.0, 1.0]).all()
    final = renderer.read_final()
    assert final.dtype == np.uint8
    assert final.shape == (12, 16, 4)
    assert (final[..., 3] == 255).all()


@pytest.mark.parametrize("step", [1, 2, 3])
@pytest.mark.parametrize("sampler", ["surface", "cone", "thesis", "stratified", "sobol"])
@pytest.mark.parametrize("accel", ["none", "bvh"])
def test_samplers_match_reference(
    renderer: Renderer, step_scenes: dict[int, Scene], step: int, sampler: str, accel: str
) -> None:
    """Every sampler's sample points, rebuilt in float64 from the same hash, block the same rays."""
    scene = step_scenes[step]
    upload(renderer, scene)
    cfg = _config(scene, accel, sampler=sampler)
    check_against_mirror(scene, cfg, render_frame(renderer, cfg), f"step {step} {sampler} {accel}")


@pytest.mark.parametrize("sampler", ["cone", "stratified", "sobol"])
def test_adaptive_matches_reference(renderer: Renderer, step_scenes: dict[int, Scene], sampler: str) -> None:
    """Adaptive sampling: 4 rays first, 16 where they disagree; the same rule in float64 gives the
    same image, and the counting pass casts exactly the rays the rule implies."""
    scene = step_scenes[3]
    upload(renderer, scene)
    # No horizon skip, so that every surface pixel casts rays and the count below is exact.
    cfg = replace(_config(scene, "bvh", spp=16, sampler=sampler, adaptive=4), skips=("enclosure",))
    frame = render_frame(renderer, cfg)
    expected = check_against_mirror(scene, cfg, frame, f"step 3 {sampler} adaptive 4 of 16")
    first = expected.blockers[:, :4] != ref.UNBLOCKED
    stopped = first.all(axis=1) | ~first.any(axis=1)
    assert 0.05 < stopped.mean() < 0.995, "the first round should settle some pixels and not all"
    counts = renderer.count_tests()
    cast = int(np.where(stopped, 4, 16).sum())
    mismatched = int((frame.shadow != as_shader_float(expected.factor, cfg.spp)).sum())
    assert abs(counts.rays_cast - cast) <= 12 * mismatched, (counts.rays_cast, cast)
    assert counts.shadow_rays == 16 * int(expected.surface.sum())


def test_cone_samples_lie_on_the_visible_cap() -> None:
    """Each cone sample is on the sphere, on the side facing the origin, inside the cone."""
    rng = np.random.default_rng(2)
    origins = rng.uniform(-5, 5, size=(8, 8, 3))
    center, radius = np.array([0.3, 4.0, -1.0]), 0.35
    pts = ref.cone_samples(origins, 8, 8, 16, 9, center=center, radius=radius)
    o = origins[:, :, None, :]
    assert np.allclose(np.linalg.norm(pts - center, axis=-1), radius, rtol=1e-9, atol=1e-12)
    to_center = center - o
    dist = np.linalg.norm(to_center, axis=-1)
    to_point = pts - o
    cos_angle = (to_point * to_center).sum(-1) / (np.linalg.norm(to_point, axis=-1) * dist)
    cos_cone = np.sqrt(1 - (radius / dist) ** 2)
    assert (cos_angle >= cos_cone - 1e-12).all()
    # The near side: never farther than the tangent distance.
    assert (np.linalg.norm(to_point, axis=-1) <= np.sqrt(dist**2 - radius**2) + 1e-9).all()


# --- 8. Robust modes: watertight test, ulp origins -----------------------------------------------

ROBUST_MODES = [("mt", "ulp"), ("watertight", "fixed"), ("watertight", "ulp")]


@pytest.mark.parametrize("accel", ["none", "bvh"])
@pytest.mark.parametrize("modes", ROBUST_MODES)
@pytest.mark.parametrize("step", [1, 2, 3])
def test_robust_modes_match_reference(
    renderer: Renderer, step_scenes: dict[int, Scene], step: int, modes: tuple[str, str], accel: str
) -> None:
    """The ulp origin rule, rebuilt in float32 by the reference, and the watertight test (whose hits
    differ from the float64 Moller-Trumbore reference only on knife edges) match pixel for pixel."""
    intersect, origin = modes
    scene = step_scenes[step]
    upload(renderer, scene)
    cfg = _config(scene, accel, intersect=intersect, origin=origin)
    check_against_mirror(scene, cfg, render_frame(renderer, cfg), f"step {step} {intersect}/{origin} {accel}")


@pytest.mark.parametrize("primary", PRIMARIES)
@pytest.mark.parametrize("step", STEPS)
def test_watertight_bvh_equals_none(renderer: Renderer, step_scenes: dict[int, Scene], step: int, primary: str) -> None:
    """Conservative boxes (Ize's scaled far distance plus the host's padding) cull nothing the
    watertight test would hit: the BVH gives the brute-force image, G-buffer included."""
    scene = step_scenes[step]
    upload(renderer, scene)
    cfg = _config(scene, "none", primary, intersect="watertight", origin="ulp")
    none = render_frame(renderer, replace(cfg, skips=()))
    bvh = render_frame(renderer, replace(cfg, accel="bvh", skips=()))
    assert np.array_equal(none.shadow, bvh.shadow)
    if primary == "ray":
        assert np.array_equal(none.position, bvh.position)


@pytest.mark.parametrize("step", STEPS)
def test_watertight_equals_mt_except_knife_edges(renderer: Renderer, step_scenes: dict[int, Scene], step: int) -> None:
    """The two triangle tests decide alike except where a segment grazes an edge within float32
    rounding: on the thesis scenes at most MIN_SHADOW_MATCH's allowance of pixels may differ."""
    scene = step_scenes[step]
    upload(renderer, scene)
    mt = render_frame(renderer, _config(scene, "bvh"))
    wt = render_frame(renderer, _config(scene, "bvh", intersect="watertight"))
    differ = int((mt.shadow != wt.shadow).sum())
    print(f"step {step}: watertight vs mt: {differ} of {mt.shadow.size} pixels differ")
    assert differ <= (1 - MIN_SHADOW_MATCH) * mt.shadow.size


@pytest.mark.parametrize("spp", [1, 2, 8, 16, 64, 12])
def test_strata_are_a_permutation_with_spread_prefixes(spp: int) -> None:
    """Each stratum gets exactly one sample; for a power of two every 2^k-sample prefix also takes
    one stratum of each 2^k-cell coarsening (no two samples of a prefix bunch together)."""
    sx, sy = ref.strata(spp)
    nx, ny = ref.strata_x(spp), spp // ref.strata_x(spp)
    assert sorted(zip(sx.tolist(), sy.tolist(), strict=True)) == [(x, y) for x in range(nx) for y in range(ny)]
    if spp & (spp - 1) == 0 and spp >= 4:
        first = set(zip((sx[:4] * 2 // nx).tolist(), (sy[:4] * 2 // ny).tolist(), strict=True))
        assert first == {(0, 0), (0, 1), (1, 0), (1, 1)}, "the first 4 samples must cover the four quadrants"


@pytest.mark.parametrize("accel", ["none", "spheres", "bvh"])
@pytest.mark.parametrize(("sampler", "spp"), [("cone", 3), ("sobol", 16), ("volume", 5)])
def test_sample_lanes_change_nothing_but_the_layout(
    renderer: Renderer, step_scenes: dict[int, Scene], accel: str, sampler: str, spp: int
) -> None:
    """A pixel's rays in neighbouring lanes, summed through shared memory: the same image, the same
    triangle tests and rays, pixel for pixel (64x48 is not a multiple of the workgroup in x)."""
    scene = step_scenes[3]
    upload(renderer, scene)
    # sample lanes are a layout of the per-ray walk (bundle traversal refuses them)
    cfg = replace(_config(scene, accel, width=61, height=47, spp=spp, sampler=sampler), skips=("enclosure", "horizon"),
                  traversal="ray")  # fmt: skip
    results = []
    for lanes in (False, True):
        renderer.configure(replace(cfg, sample_lanes=lanes))
        renderer.render(1)
        results.append((renderer.read_shadow(), renderer.count_shadow()))  # one counting pass: every total
    assert np.array_equal(results[0][0], results[1][0])
    (_, off), (_, on) = results
    same = ("triangle_tests", "shadow_rays", "rays_cast", "truncated_pixels", "box_tests")
    assert [getattr(off, f) for f in same] == [getattr(on, f) for f in same]
    assert accel != "bvh" or off.walk_slots != on.walk_slots  # the lanes hold other rays: the layout changed
    assert ((results[0][0] > 0) & (results[0][0] < 1)).any()


@pytest.mark.parametrize("accel", ["none", "spheres", "bvh"])
@pytest.mark.parametrize("primary", PRIMARIES)
def test_triangle_fetch_changes_nothing_but_where_corners_are_read(
    renderer: Renderer, step_scenes: dict[int, Scene], accel: str, primary: str
) -> None:
    scene = step_scenes[3]
    upload(renderer, scene)
    cfg = _config(scene, accel, primary)
    frames = [render_frame(renderer, replace(cfg, triangle_fetch=where)) for where in ("storage", "texel")]
    assert np.array_equal(frames[0].shadow, frames[1].shadow)
    assert np.array_equal(frames[0].position, frames[1].position)
    assert ((frames[0].shadow > 0) & (frames[0].shadow < 1)).any()
