"""float64 NumPy mirrors of the denoise pass's two filters (glsl/denoise_aaf.comp,
glsl/denoise_atrous.comp), written from the shaders' rules, for tests/device/test_denoise.py: the device
must agree with them on its own inputs, and the filters' invariants are checked on them with
inputs no scene can make (a constant 0.37, a noise field).

Images are (H, W[, C]) with row 0 at the top; `shift(a, dx, dy)[y, x] = a[y + dy, x + dx]`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hybrid_vk.constants import value
from hybrid_vk.native import FrameConfig

F64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]
MAX_RADIUS = value("HVK_AAF_MAX_RADIUS")
BORROW_RADIUS = value("HVK_AAF_BORROW_RADIUS")
LEVELS = value("HVK_ATROUS_LEVELS")


def shift(a: npt.NDArray[np.generic], dx: int, dy: int, fill: object) -> npt.NDArray[np.generic]:
    h, w = a.shape[:2]
    out = np.full_like(a, fill)
    if abs(dx) < w and abs(dy) < h:
        out[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)] = a[max(0, dy) : h - max(0, -dy),
                                                                            max(0, dx) : w - max(0, -dx)]  # fmt: skip
    return out


@dataclass(frozen=True)
class Guides:
    """The G-buffer and the frame's parameters the filters read, in float64 (as the device gets them)."""

    p: F64  # (H, W, 3)
    n: F64
    surface: Bool
    light: F64  # centre xyz, radius
    eye: F64
    forward: F64
    tan_half: float

    @staticmethod
    def of(cfg: FrameConfig, position: npt.ArrayLike, normal: npt.ArrayLike) -> Guides:
        pos, nrm = np.asarray(position), np.asarray(normal)
        f32 = np.float32
        eye = np.asarray(cfg.eye, dtype=f32).astype(np.float64)
        forward = np.asarray(cfg.target, dtype=np.float64) - np.asarray(cfg.eye, dtype=np.float64)
        light = np.array([*cfg.light_center, cfg.light_radius], dtype=f32).astype(np.float64)
        return Guides(pos[..., :3].astype(np.float64), nrm[..., :3].astype(np.float64), pos[..., 3] != 0, light, eye,
                      forward / np.linalg.norm(forward), float(np.tan(np.radians(cfg.fov_y_deg) / 2)))  # fmt: skip

    def shifted(self, dx: int, dy: int) -> tuple[F64, F64, Bool]:
        return shift(self.p, dx, dy, 0.0), shift(self.n, dx, dy, 0.0), shift(self.surface, dx, dy, False)


def plane_tolerance(g: Guides) -> F64:
    out: F64 = np.maximum(0.02 * 2.0 * g.tan_half * ((g.p - g.eye) @ g.forward), 1e-30)
    return out


def geometry_weight(g: Guides, tolerance: F64, pq: F64, nq: F64, sq: Bool) -> F64:
    x = np.clip(np.abs(np.einsum("hwc,hwc->hw", g.n, pq - g.p)) / tolerance, 0.0, 1.0)
    plane = 1.0 - x * x * (3.0 - 2.0 * x)
    out: F64 = np.where(sq, plane * np.maximum(np.einsum("hwc,hwc->hw", g.n, nq), 0.0) ** 128, 0.0)
    return out


# ---- AAF ----


def slope(g: Guides, aux: npt.ArrayLike) -> F64:
    t = np.asarray(aux, dtype=np.float64)[..., 3]
    d1 = np.linalg.norm(g.p - g.light[:3], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = t / np.maximum(np.maximum(d1 - t, 1e-6 * d1), 1e-30)
    out: F64 = np.where(t < 0, -1.0, s)
    return out


def smallest_slope(s: F64, axis: int) -> F64:
    out = np.full(s.shape, -1.0)
    for k in range(-BORROW_RADIUS, BORROW_RADIUS + 1):
        q = shift(s, k if axis == 0 else 0, k if axis == 1 else 0, -1.0)
        out = np.where((q >= 0) & ((out < 0) | (q < out)), q, out)
    return out


def filter_width(g: Guides, s2: F64, mu: float) -> F64:
    out: F64 = np.where(s2 < 0, 0.0, 0.5 * g.light[3] * s2 / (3.0 * mu))
    return out


def aaf_blur(g: Guides, v: F64, beta: F64, axis: int) -> F64:
    to_light = g.light[:3] - g.p
    d1 = np.linalg.norm(to_light, axis=-1, keepdims=True)
    lvec = np.where(d1 > 0, to_light / np.where(d1 > 0, d1, 1.0), 0.0)
    tol = plane_tolerance(g)
    active = g.surface & (beta > 0)
    with np.errstate(divide="ignore"):
        scale = -0.5 / (beta * beta)
    sum_w, acc = np.ones(v.shape), np.zeros(v.shape)
    for side in (-1, 1):
        alive = active.copy()
        for k in range(1, MAX_RADIUS + 1):
            dx, dy = (side * k, 0) if axis == 0 else (0, side * k)
            pq, nq, sq = g.shifted(dx, dy)
            inside = shift(np.ones(v.shape, dtype=bool), dx, dy, False)
            delta = pq - g.p
            across = delta - np.einsum("hwc,hwc->hw", delta, lvec)[..., None] * lvec
            r2 = np.einsum("hwc,hwc->hw", across, across)
            w = geometry_weight(g, tol, pq, nq, sq)
            alive &= inside & (r2 <= 9.0 * beta * beta) & (w > 0)
            if not alive.any():
                break
            wt = np.where(alive, w * np.exp(np.where(alive, r2 * scale, 0.0)), 0.0)
            acc += wt * (shift(v, dx, dy, 0.0) - v)
            sum_w += wt
    out: F64 = np.where(active, np.clip(v + acc / sum_w, 0.0, 1.0), v)
    return out


def aaf(g: Guides, shadow: npt.ArrayLike, aux: npt.ArrayLike, mu: float) -> F64:
    s2 = smallest_slope(smallest_slope(slope(g, aux), 0), 1)
    beta = filter_width(g, s2, mu)
    rows = aaf_blur(g, np.asarray(shadow, dtype=np.float64), beta, 0)
    return aaf_blur(g, rows, beta, 1)


# ---- a-trous ----

H = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0


def atrous_level(g: Guides, x: F64, var: F64, level: int, mu: float) -> tuple[F64, F64]:
    h, w = x.shape
    gv, gw = np.zeros((h, w)), np.zeros((h, w))
    for j in (-1, 0, 1):
        for i in (-1, 0, 1):
            k = (0.5 if i == 0 else 0.25) * (0.5 if j == 0 else 0.25)
            ok = shift(g.surface, i, j, False)
            gv += np.where(ok, k * shift(var, i, j, 0.0), 0.0)
            gw += np.where(ok, k, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        prefiltered = gv / gw
    run = g.surface & (prefiltered > 0)
    phi = (8.0 / mu) * np.sqrt(np.maximum(np.where(run, prefiltered, 0.0), 0.0) + 1e-10)
    tol = plane_tolerance(g)
    step = 1 << level
    sum_w, acc, acc_var = np.zeros((h, w)), np.zeros((h, w)), np.zeros((h, w))
    for j in range(-2, 3):
        for i in range(-2, 3):
            dx, dy = step * i, step * j
            inside = shift(np.ones((h, w), dtype=bool), dx, dy, False)
            y, yv = shift(x, dx, dy, 0.0), shift(var, dx, dy, 0.0)
            wt = np.full((h, w), H[i + 2] * H[j + 2])
            if i or j:
                pq, nq, sq = g.shifted(dx, dy)
                wt = wt * geometry_weight(g, tol, pq, nq, sq) * np.exp(-np.abs(y - x) / phi)
            wt = np.where(inside, wt, 0.0)
            acc += wt * (y - x)
            acc_var += wt * wt * yv
            sum_w += wt
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(run, np.clip(x + acc / sum_w, 0.0, 1.0), x)
        out_var = np.where(run, acc_var / (sum_w * sum_w), np.where(g.surface, 0.0, var))
    return out, out_var


def atrous(g: Guides, shadow: npt.ArrayLike, aux: npt.ArrayLike, mu: float) -> F64:
    x = np.asarray(shadow, dtype=np.float64)
    var = np.asarray(aux, dtype=np.float64)[..., 2]
    for level in range(LEVELS):
        x, var = atrous_level(g, x, var, level, mu)
    return x
