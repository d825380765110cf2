"""The error metrics on cases with known answers, and the composite against the device's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_vk import metrics
from hybrid_vk.frame import frame_config, upload
from hybrid_vk.measure import accuracy
from hybrid_vk.native import Renderer
from hybrid_vk.scene import Scene


def _reference() -> np.ndarray:
    ref = np.array([[0.0, 0.25, 0.5], [1.0, np.nan, 0.75]])
    return ref


def test_rmse_psnr_bias_on_known_errors() -> None:
    ref = _reference()
    est = np.nan_to_num(ref, nan=0.9) + np.array([[0.1, -0.1, 0.1], [-0.1, 5.0, 0.1]])  # the NaN pixel is ignored
    assert metrics.rmse(est, ref) == pytest.approx(0.1)
    assert metrics.psnr(0.1) == pytest.approx(20.0)
    assert metrics.psnr(0.0) == math.inf
    assert metrics.bias(est, ref) == pytest.approx(0.02)
    pen = metrics.penumbra(ref)
    assert pen.tolist() == [[False, True, True], [False, False, True]]
    assert metrics.rmse(est, ref, pen) == pytest.approx(0.1)


def test_bias_variance_separates_a_known_bias_from_noise() -> None:
    rng = np.random.default_rng(3)
    ref = rng.uniform(0.2, 0.8, size=(40, 50))
    k, sigma, b = 16, 0.05, 0.03
    estimates = ref + b + rng.normal(0.0, sigma, size=(k, *ref.shape))
    bias2, variance = metrics.bias_variance(estimates, ref)
    assert variance == pytest.approx(sigma**2, rel=0.05)
    assert bias2 == pytest.approx(b**2, rel=0.1)
    # bias^2 + variance is the mean square error of one estimate.
    mse = np.mean([metrics.rmse(e, ref) ** 2 for e in estimates])
    assert bias2 + variance == pytest.approx(mse, rel=0.02)
    with pytest.raises(ValueError):
        metrics.bias_variance(estimates[:1], ref)


def test_loglog_slope_and_pareto_front() -> None:
    spp = np.array([1, 2, 4, 8, 16])
    assert metrics.loglog_slope(spp, 0.3 * spp**-0.75) == pytest.approx(-0.75)
    assert math.isnan(metrics.loglog_slope([1], [1]))

    def row(sampler: str, ms: float, rmse: float) -> accuracy.AccuracyRow:
        return accuracy.AccuracyRow(sampler=sampler, spp=1, adaptive=0, seeds=2, frames=1, shadow_ms=ms,
                                    shadow_ms_p5=ms, shadow_ms_p95=ms, rays_cast=0, rmse=rmse, psnr=0.0,
                                    rmse_penumbra=rmse, bias=0.0, bias2=0.0, variance=0.0, flip=0.0,
                                    penumbra_flat=0.0)  # fmt: skip

    rows = [row("a", 1.0, 0.5), row("b", 2.0, 0.6), row("c", 3.0, 0.1), row("d", 0.5, 0.9), row("thesis", 4.0, 0.2)]
    assert [r.sampler for r in accuracy.pareto_front(rows)] == ["d", "a", "c"]
    assert accuracy.cheapest(rows, 0.2) is rows[2]
    table = accuracy.equal_error_table(rows, targets=(0.2, 0.05))
    assert "1.3x cheaper than the thesis sampler" in table  # 4.0 ms / 3.0 ms
    assert "RMSE <= 0.05: no configuration reaches it" in table


def test_flip_is_zero_for_identical_images_and_grows_with_error() -> None:
    rng = np.random.default_rng(1)
    image = rng.uniform(0, 1, size=(32, 48, 3)).astype(np.float32)
    assert metrics.flip(image, image) == pytest.approx(0.0, abs=1e-6)
    small = metrics.flip(image, np.clip(image + 0.02, 0, 1).astype(np.float32))
    large = metrics.flip(image, np.clip(image + 0.2, 0, 1).astype(np.float32))
    assert 0.0 < small < large


def test_composite_matches_the_device(renderer: Renderer, step_scenes: dict[int, Scene]) -> None:
    """metrics.composite rebuilds composite.comp's image from the shading targets, so the reference
    shadow factor can be composited exactly as the device would have."""
    scene = step_scenes[3]
    upload(renderer, scene)
    renderer.configure(frame_config(scene, 64, 48, spp=4, accel="bvh"))
    renderer.render(1)
    phong, ambient = renderer.read_shading()
    assert np.isfinite(phong).all() and np.isfinite(ambient).all()
    shadow = renderer.read_shadow()
    rebuilt = metrics.composite(shadow, phong, ambient)
    final = renderer.read_final()[..., :3].astype(np.float64) / 255.0
    assert np.abs(rebuilt - final).max() <= 0.5 / 255.0 + 1e-6
    # composite.comp reads one colour where the factor is 0 or 1, both where it lies between: all three seen
    surface = renderer.read_gbuffer()[0][..., 3] > 0
    assert (shadow[surface] == 0).any() and (shadow[surface] == 1).any()
    assert ((shadow[surface] > 0) & (shadow[surface] < 1)).any()
    # The shading targets differ where there is light to lose: a shadow factor can change the image.
    assert (np.abs(phong - ambient)[..., :3].max(axis=-1) > 0.05).mean() > 0.5
