"""The denoise pass (native/pass_denoise.cpp, glsl/denoise_aaf.comp, glsl/denoise_atrous.comp) and
the shadow pass's outputs for it: against float64 mirrors (the shadow pass's rays in
hybrid_vk.references.mirror, the filters in tests/denoise_mirror.py), their invariants, the plain
path left bit-identical, and the accuracy sweep's denoised rows."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from denoise_mirror import Guides, aaf, atrous, filter_width

from hybrid_vk import metrics
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import accuracy
from hybrid_vk.measure import stability as st
from hybrid_vk.native import HVK_ERROR_INVALID_ARGUMENT, FrameConfig, NativeError, Renderer
from hybrid_vk.references import mirror as ref
from hybrid_vk.references.converged import converged_reference
from hybrid_vk.reports import accuracy_plots
from hybrid_vk.scene import Camera, Light, Scene, thesis_scene

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
W, H = 64, 48
DENOISERS = ("aaf", "atrous")


def _frame(r: Renderer, cfg: FrameConfig) -> tuple[F32, F32, F32 | None, F32, F32]:
    """(factor the composite used, raw estimate, aux or None, position, normal)."""
    r.configure(cfg)
    r.render(1)
    position, normal = r.read_gbuffer()
    aux = r.read_shadow_aux() if cfg.denoise != "none" else None
    return r.read_shadow(), r.read_raw_shadow(), aux, position, normal


@pytest.fixture(scope="module")
def step2() -> Scene:
    return thesis_scene(2)


# ---- the plain path ----


def test_plain_frame_has_no_denoise_pass(renderer: Renderer, step2: Scene) -> None:
    upload(renderer, step2)
    shadow, raw, _, _, _ = _frame(renderer, frame_config(step2, W, H, spp=4, accel="bvh"))
    assert renderer.passes == ["raster", "shadow", "composite"]
    assert np.array_equal(shadow, raw)
    with pytest.raises(NativeError, match="denoiser only when one is on") as e:
        renderer.read_shadow_aux()
    assert e.value.status == HVK_ERROR_INVALID_ARGUMENT


@pytest.mark.parametrize("denoise", DENOISERS)
@pytest.mark.parametrize("variant", ["cone", "stratified", "sobol adaptive 4", "sobol lanes", "stratified lanes"])
def test_denoised_frame_keeps_the_raw_estimate_bit_identical(
    renderer: Renderer, step2: Scene, denoise: str, variant: str
) -> None:
    """The shadow pass's variant with the denoiser's outputs (closest hits for aaf) answers every
    ray as the plain pass does: the raw estimate is the plain frame's, bit for bit; the composite
    takes the denoised factor."""
    sampler = variant.split(maxsplit=1)[0]
    upload(renderer, step2)
    cfg = frame_config(step2, W, H, spp=8, accel="bvh", sampler=sampler, adaptive=4 if "adaptive" in variant else 0)
    if "lanes" in variant:  # sample lanes lay out per-ray walks
        cfg = replace(cfg, sample_lanes=True, traversal="ray")
    plain, _, _, _, _ = _frame(renderer, cfg)
    denoised, raw, aux, _, _ = _frame(renderer, replace(cfg, denoise=denoise))
    assert renderer.passes == ["raster", "shadow", "denoise", "composite"]
    assert np.array_equal(raw, plain)
    assert aux is not None
    assert np.array_equal(aux[..., 0] / np.maximum(aux[..., 1], 1), raw)  # blocked count / rays
    assert not np.array_equal(denoised, raw), "the filter changed nothing: is the composite reading it?"
    phong, ambient = renderer.read_shading()
    expected = np.rint(metrics.composite(denoised, phong, ambient) * 255.0)
    assert np.abs(renderer.read_final()[..., :3].astype(np.float64) - expected).max() <= 1.0


@pytest.mark.parametrize("denoise", ["aaf", "atrous"])
def test_sample_lanes_and_bundles_give_the_same_outputs(renderer: Renderer, step2: Scene, denoise: str) -> None:
    """The denoiser's inputs are the same however the rays are laid out or walked: one invocation a
    pixel, sample lanes, bundle traversal (whose nearest blocker comes from per-ray walks)."""
    upload(renderer, step2)
    cfg = frame_config(step2, W, H, spp=8, accel="bvh", sampler="sobol", denoise=denoise, traversal="ray")
    _, raw, aux, _, _ = _frame(renderer, cfg)
    for other in ({"sample_lanes": True}, {"traversal": "bundle"}):
        _, raw_other, aux_other, _, _ = _frame(renderer, replace(cfg, **other))
        assert aux is not None and aux_other is not None
        assert np.array_equal(aux, aux_other) and np.array_equal(raw, raw_other), other


# ---- the shadow pass's outputs against the float64 mirror ----


@pytest.mark.parametrize("sampler", ["cone", "sobol", "stratified"])
def test_outputs_match_the_float64_mirror(renderer: Renderer, step2: Scene, sampler: str) -> None:
    """Blocked count, rays, the half-set variance and the nearest blocker's distance, from the same
    segments traced in float64 (Moller-Trumbore both sides; closest hits in the mirror)."""
    spp = 8 if sampler != "stratified" else 6  # 6: strata in row order, halves a checkerboard
    upload(renderer, step2)
    cfg = frame_config(step2, W, H, spp=spp, accel="none", sampler=sampler, intersect="mt", origin="fixed",
                       seed=5, denoise="aaf")  # fmt: skip
    _, raw, aux, position, normal = _frame(renderer, cfg)
    assert aux is not None
    surface, origins, targets, behind = ref.frame_segments(cfg, position, normal, max_coordinate=0.0)
    blocked = ref.shadow_first_blockers(step2.triangles(), origins, targets, behind) != ref.UNBLOCKED
    traced = ~behind
    dirs = (targets - origins[:, None, :]).reshape(-1, 3)
    t, _ = ref.closest_hit(step2.triangles(), np.repeat(origins, spp, axis=0), dirs)
    dist = np.where(blocked & traced, (t * np.linalg.norm(dirs, axis=1)).reshape(-1, spp), np.inf).min(axis=1)
    if sampler == "stratified":
        sx, sy = ref.strata(spp)
        first = (sx + sy) % 2 == 0
    else:
        first = np.arange(spp) < spp // 2
    n_a, n_b = first.sum(), (~first).sum()
    a, b = blocked[:, first].mean(axis=1), blocked[:, ~first].mean(axis=1)
    variance = (a - b) ** 2 * n_a * n_b / spp**2

    same = blocked.sum(axis=1) == np.rint(raw[surface] * spp)  # knife-edge rays may differ in float32
    assert same.mean() > 0.995
    got = aux[surface]
    assert np.array_equal(got[same, 0], blocked.sum(axis=1)[same].astype(np.float32))
    assert (got[:, 1] == spp).all() and (aux[~surface] == [0, 0, 0, -1]).all()
    np.testing.assert_allclose(got[same, 2], variance[same], rtol=1e-5, atol=1e-7)
    has = same & np.isfinite(dist)
    assert has.sum() > 100
    assert (got[same & ~np.isfinite(dist), 3] == -1).all()
    np.testing.assert_allclose(got[has, 3], dist[has], rtol=1e-4, atol=1e-5 * step2.extent())


def test_atrous_asks_for_no_blocker_distance(renderer: Renderer, step2: Scene) -> None:
    upload(renderer, step2)
    _, _, aux, _, _ = _frame(renderer, frame_config(step2, W, H, spp=8, accel="bvh", denoise="atrous"))
    assert aux is not None and (aux[..., 3] == -1).all() and (aux[..., 0] > 0).any()


def test_variance_estimate_is_calibrated(renderer: Renderer) -> None:
    """The half-set variance against the spread over seeds, over the penumbra: right for independent
    (cone) samples; for Sobol points within a small factor, where p (1 - p) / N overstates it."""
    scene = thesis_scene(3)
    upload(renderer, scene)
    ratios = {}
    for sampler in ("cone", "sobol"):
        raws, estimates = [], []
        for seed in range(1, 9):
            _, raw, aux, _, _ = _frame(renderer, frame_config(scene, 96, 72, spp=16, accel="bvh", sampler=sampler,
                                                              seed=seed, denoise="atrous"))  # fmt: skip
            assert aux is not None
            raws.append(raw)
            estimates.append(aux[..., 2])
        stack = np.stack(raws).astype(np.float64)
        mean = stack.mean(axis=0)
        pen = (mean > 0.05) & (mean < 0.95)
        spread = stack.var(axis=0, ddof=1)[pen].mean()
        ratios[sampler] = (np.stack(estimates)[:, pen].mean() / spread, (mean * (1 - mean) / 16)[pen].mean() / spread)
    print(ratios)
    assert 0.8 < ratios["cone"][0] < 1.25 and 0.8 < ratios["cone"][1] < 1.25
    assert 0.5 < ratios["sobol"][0] < 3.0 and ratios["sobol"][1] > 2 * ratios["sobol"][0]


# ---- the filters against their float64 mirrors ----


@pytest.mark.parametrize("denoise", DENOISERS)
@pytest.mark.parametrize("mu", [1.0, 2.0])
def test_filters_match_their_float64_mirrors(renderer: Renderer, denoise: str, mu: float) -> None:
    scene = thesis_scene(3)
    upload(renderer, scene)
    cfg = frame_config(scene, 96, 72, spp=8, accel="bvh", sampler="sobol", denoise=denoise, denoise_mu=mu)
    denoised, raw, aux, position, normal = _frame(renderer, cfg)
    assert aux is not None
    mirror = (aaf if denoise == "aaf" else atrous)(Guides.of(cfg, position, normal), raw, aux, mu)
    diff = np.abs(denoised - mirror)
    print(f"{denoise} mu {mu}: max |device - mirror| {diff.max():.2e}, changed {(denoised != raw).mean():.1%}")
    assert (denoised != raw).mean() > 0.005
    assert diff.max() < 1e-4


def _mirror_inputs(r: Renderer, scene: Scene, **kw: object) -> tuple[Guides, F32]:
    upload(r, scene)
    cfg = frame_config(scene, 96, 72, spp=8, accel="bvh", denoise="aaf", **kw)  # type: ignore[arg-type]
    _, _, aux, position, normal = _frame(r, cfg)
    assert aux is not None
    return Guides.of(cfg, position, normal), aux


@pytest.mark.parametrize("value", [0.0, 0.37, 1.0])
def test_the_mirrors_keep_a_constant_input_constant(renderer: Renderer, value: float) -> None:
    """Every tap adds its difference to the centre: a constant comes out exactly as it went in,
    whatever the widths and edge stops (the mirror, on the device's guides and blocker distances)."""
    g, aux = _mirror_inputs(renderer, thesis_scene(3))
    constant = np.full(aux.shape[:2], value)
    aux = aux.copy()
    aux[..., 2] = np.where(g.surface, 0.01, 0.0)  # predicted noise everywhere: a-trous filters all of it
    for out in (aaf(g, constant, aux, 1.0), atrous(g, constant, aux, 1.0)):
        assert np.array_equal(out, constant)


def test_the_mirrors_stay_in_the_unit_range_on_noise(renderer: Renderer) -> None:
    g, aux = _mirror_inputs(renderer, thesis_scene(3))
    rng = np.random.default_rng(1)
    for noise in (rng.uniform(0, 1, aux.shape[:2]), (rng.uniform(0, 1, aux.shape[:2]) > 0.5).astype(float)):
        aux2 = aux.copy()
        aux2[..., 2] = 0.25
        for out in (aaf(g, noise, aux2, 0.5), atrous(g, noise, aux2, 0.5)):
            assert np.isfinite(out).all() and out.min() >= 0 and out.max() <= 1


def test_the_mirrors_widths_vanish_with_the_light(renderer: Renderer) -> None:
    """beta = sigma_l s2 / (3 mu), sigma_l = r / 2: linear in the light's radius, 0 for a point."""
    g, aux = _mirror_inputs(renderer, thesis_scene(3))
    s2 = np.where(aux[..., 3] >= 0, 0.5, -1.0)
    widths = [filter_width(replace(g, light=np.array([*g.light[:3], r])), s2, 2.0) for r in (0.35, 0.035, 0.0)]
    assert widths[0].max() > 0
    np.testing.assert_allclose(widths[1], widths[0] / 10)
    assert (widths[2] == 0).all()


# ---- invariants on the device ----


def _support(mask: npt.NDArray[np.bool_], radius: int) -> npt.NDArray[np.bool_]:
    """Pixels whose whole (2 radius + 1)^2 window lies in mask (outside the image counts as in)."""
    out = mask.copy()
    padded = np.pad(mask, radius, constant_values=True)
    h, w = mask.shape
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            out &= padded[radius + dy : radius + dy + h, radius + dx : radius + dx + w]
    return out


@pytest.mark.parametrize("denoise", DENOISERS)
@pytest.mark.parametrize(("light_y", "value"), [(5.0, 0.0), (-2.0, 1.0)])
def test_lit_and_umbra_regions_are_untouched(renderer: Renderer, denoise: str, light_y: float, value: float) -> None:
    """Where every pixel the filter can reach reads 0 (or 1), the denoised factor is exactly 0 (1):
    the floor lit from above, or with the light below it (all of it behind its tangent plane)."""
    scene = replace(_ledge_scene(), light=Light((0.0, light_y, 0.0), 0.4))
    upload(renderer, scene)
    denoised, raw, _, _, _ = _frame(renderer, frame_config(scene, 320, 240, spp=8, accel="bvh", denoise=denoise))
    reach = 32 + 5 if denoise == "aaf" else 2 * (1 + 2 + 4 + 8 + 16)  # taps and borrowed widths; 5 levels
    flat = _support(raw == value, reach)
    assert flat.sum() > 100 and (raw != value).any()
    assert (denoised[flat] == value).all()


def _ledge_scene() -> Scene:
    """A floor, a box floating above it, a light above the box: the top face is lit (0) with the
    floor's shadow around it in the image (a depth edge), the sides face away (1) from their own
    side of the light ball (normal edges to the floor and the top)."""
    floor = st._quad(6.0)
    box = st._box((-1.0, 0.6, -1.0), (1.0, 1.4, 1.0))
    camera = Camera((0.0, 4.0, 5.0), (0.0, 0.5, 0.0), (0.0, 1.0, 0.0), 45.0)
    return st._scene("ledge", [floor, box], camera, Light((0.0, 5.0, 0.0), 0.4))


@pytest.mark.parametrize("denoise", DENOISERS)
@pytest.mark.parametrize("mu", [0.25, 2.0])
def test_no_leak_across_depth_and_normal_edges(renderer: Renderer, denoise: str, mu: float) -> None:
    scene = _ledge_scene()
    upload(renderer, scene)
    cfg = frame_config(scene, 128, 96, spp=8, accel="bvh", denoise=denoise, denoise_mu=mu)
    denoised, raw, _, position, normal = _frame(renderer, cfg)
    p, n = position[..., :3], normal[..., :3]
    top = (position[..., 3] != 0) & (np.abs(p[..., 1] - 1.4) < 1e-4) & (n[..., 1] > 0.99)
    side = (position[..., 3] != 0) & (np.abs(n[..., 1]) < 0.01) & (p[..., 1] > 0.6 + 1e-4)
    floor = (position[..., 3] != 0) & (np.abs(p[..., 1]) < 1e-4)
    assert top.sum() > 200 and side.sum() > 200 and (floor & (raw > 0)).sum() > 200
    assert (raw[top] == 0).all() and (raw[side] == 1).all()
    assert (denoised[top] == 0).all(), "the floor's shadow leaked onto the lit top across the depth edge"
    assert (denoised[side] == 1).all(), "light leaked onto the sides across a normal edge"


def test_hard_shadows_stay_hard(renderer: Renderer, step2: Scene) -> None:
    """A point light (and one of 1e-6 of its distance, for aaf): the filter leaves the factor as it is."""
    c = np.asarray(step2.light.center)
    tiny = 1e-6 * float(np.linalg.norm(c - np.asarray(step2.camera.target)))
    for radius, denoisers in ((0.0, DENOISERS), (tiny, ("aaf",))):
        scene = replace(step2, light=Light(step2.light.center, radius))
        upload(renderer, scene)
        for denoise in denoisers:
            denoised, raw, _, _, _ = _frame(renderer, frame_config(scene, W, H, spp=4, accel="bvh", denoise=denoise))
            assert (raw > 0).any() and np.array_equal(denoised, raw), (radius, denoise)


def test_denoised_estimate_converges(renderer: Renderer, tmp_path: Path) -> None:
    """A consistent estimate: with more rays the denoised error falls (spp 256 below spp 16)."""
    scene = thesis_scene(3)
    upload(renderer, scene)
    renderer.configure(frame_config(scene, 96, 72, spp=1, accel="bvh"))
    renderer.render(1)
    position, normal = renderer.read_gbuffer()
    reference = converged_reference(scene, position, normal, samples=1024, cache_dir=tmp_path).factor
    for denoise in DENOISERS:
        errors = {}
        for spp in (16, 256):
            images = [_frame(renderer, frame_config(scene, 96, 72, spp=spp, accel="bvh", sampler="sobol", seed=s,
                                                    denoise=denoise))[0] for s in (1, 2)]  # fmt: skip
            errors[spp] = math.sqrt(np.mean([metrics.rmse(e, reference) ** 2 for e in images]))
        print(denoise, errors)
        assert errors[256] < 0.5 * errors[16], (denoise, errors)


def test_stability_scale_case_for_the_denoisers(renderer: Renderer) -> None:
    rows = list(st.CASES["scale-denoised"](renderer, st.QUICK))
    for row in rows:
        print(st.format_row(row))
    assert len(rows) == len(st.SCALES) * len(st.DENOISERS) and all(row.passed for row in rows)


# ---- configuration ----


@pytest.mark.parametrize("mu", [0.0, -1.0, math.nan, math.inf])
def test_bad_strength_is_refused(renderer: Renderer, step2: Scene, mu: float) -> None:
    upload(renderer, step2)
    cfg = frame_config(step2, W, H, accel="bvh", denoise="aaf", denoise_mu=mu)
    with pytest.raises(NativeError, match="denoise strength") as e:
        renderer.check(cfg)
    assert e.value.status == HVK_ERROR_INVALID_ARGUMENT
    renderer.check(replace(cfg, denoise="none"))  # no denoiser: the strength is not read


def test_unknown_denoiser_is_refused(renderer: Renderer, step2: Scene) -> None:
    upload(renderer, step2)
    with pytest.raises(NativeError, match="unknown denoise 'svgf'"):
        renderer.check(frame_config(step2, W, H, accel="bvh", denoise="svgf"))


# ---- the accuracy sweep ----


def test_accuracy_sweep_has_denoised_rows(renderer: Renderer, tmp_path: Path) -> None:
    scene = thesis_scene(2)
    upload(renderer, scene)
    spec = accuracy.AccuracySpec(width=48, height=36, spps=[4, 8], samplers=["cone"], adaptives=[0],
                                 denoisers=accuracy.denoisers(["none", "aaf", "atrous"], [2.0]), seeds=2,
                                 frames=2)  # fmt: skip
    surface = accuracy.render_surface(renderer, scene, spec)
    reference = converged_reference(scene, surface.position, surface.normal, samples=256, cache_dir=tmp_path).factor
    rows, images = accuracy.run_accuracy(renderer, scene, spec, surface=surface, reference=reference)
    assert [(r.denoise, r.spp) for r in rows] == [("none", 4), ("none", 8), ("aaf", 4), ("aaf", 8), ("atrous", 4),
                                                  ("atrous", 8)]  # fmt: skip
    for r in rows:
        assert r.time_ms >= r.shadow_ms * 0.999 if r.denoise != "none" else r.time_ms == r.shadow_ms
        assert (r.denoise_ms > 0) == (r.denoise != "none")
        for value in (r.rmse, r.rmse_penumbra, r.rmse_lit, r.rmse_silhouette, r.flip, r.bias_penumbra):
            assert math.isfinite(value), r
    assert {r.denoise for r in accuracy.pareto_front(rows)} <= {"none", "aaf", "atrous"}
    paths = accuracy_plots.write_figures(rows, images, reference, tmp_path / "acc", budget=rows[1].time_ms,
                                         title="test")  # fmt: skip
    assert [p.name for p in paths][-1] == "acc-denoise-strip.png" and all(p.stat().st_size > 0 for p in paths)
    assert "+ aaf" in accuracy.equal_error_table(rows, (0.5,))


# ---- region masks ----


def test_contact_band_and_silhouettes_on_a_known_case() -> None:
    """A floor at y = 0 and a triangle at height h above it; the light 10 above the floor: floor
    points under the triangle are a contact band exactly when h <= 0.05 of their distance (10)."""
    xs = np.linspace(-1, 1, 9)
    grid = np.stack(np.meshgrid(xs, xs), axis=-1)
    position = np.zeros((9, 9, 4))
    position[..., 0], position[..., 2], position[..., 3] = grid[..., 0], grid[..., 1], 1.0
    normal = np.zeros((9, 9, 4))
    normal[..., 1] = 1.0
    position[0, 0, 3] = 0.0  # no surface in the corner
    floor = np.array([[[-5, 0, -5], [5, 0, 5], [5, 0, -5]], [[-5, 0, -5], [-5, 0, 5], [5, 0, 5]]], dtype=float)
    for h, expect in ((0.4, True), (0.6, False)):
        tri = np.array([[[-0.3, h, -0.3], [0.3, h, -0.3], [0.0, h, 0.3]]])
        band = metrics.contact_band(position, normal, np.concatenate([floor, tri]), [0.0, 10.0, 0.0])
        assert band[4, 4] == expect and not band[0, 8] and not band[0, 0]
    edges = metrics.silhouettes(position, normal)
    assert edges[0, 1] and edges[1, 1] and not edges[4, 4]  # beside the hole, not in the open
