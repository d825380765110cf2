"""Independent float64 CPU reference of what the GPU passes compute, for the correctness tests.

Everything here is brute force NumPy in float64, written from the shader sources' rules rather
than from the native code, so an agreement between the two is evidence, not an echo:

* ``pcg4d`` is the integer hash of glsl/common/rng.glsl, bit for bit;
* ``light_samples`` rebuilds every light sample point of shadow.comp from that hash, for each
  sampler of glsl/common/samplers.glsl;
* ``first_hit`` / ``closest_hit`` are Moller-Trumbore with exactly the rules of
  glsl/common/intersect.glsl (det == 0 misses, u in [0, 1], v >= 0, u + v <= 1, 0 < t < tmax);
* ``shadow_factor_reference`` and ``count_tests_*`` follow shadow.comp and the accel modes' trace
  (glsl/common/accel_*.glsl);
* ``ulp_origins`` is origin.glsl's ulp rule in float32, bit for bit (its offsets are a few ulps,
  so only the shader's own roundings reproduce them);
* ``camera_rays`` / ``primary_reference`` follow frame_params (native/camera.cpp) and primary.comp.

Arrays in, arrays out, no state. Rows are image rows with row 0 at the top, columns are x.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from .native import FrameConfig

F64 = npt.NDArray[np.float64]
U32 = npt.NDArray[np.uint32]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]

# Ray-triangle pairs evaluated per NumPy step: each temporary is CHUNK_PAIRS float64s (2 MiB),
# big enough to amortise NumPy's per-call overhead, small enough that the couple of dozen live
# temporaries of one step stay around 50 MiB whatever the scene size.
CHUNK_PAIRS = 1 << 18
TRIANGLE_CHUNK = 128  # triangles per step; rays per step is CHUNK_PAIRS // TRIANGLE_CHUNK


def pcg4d(x: npt.ArrayLike, y: npt.ArrayLike, s: npt.ArrayLike, seed: npt.ArrayLike) -> tuple[U32, U32, U32, U32]:
    """pcg4d(uvec4(x, y, s, seed)) of rng.glsl (Jarzynski & Olano 2020), broadcast over the inputs.

    GLSL uint arithmetic wraps modulo 2^32; numpy uint32 arrays do the same. Inputs are reduced
    modulo 2^32 first, as a GLSL uvec4 constructor would.
    """
    lanes = np.broadcast_arrays(*(np.asarray(a, dtype=np.int64) & 0xFFFFFFFF for a in (x, y, s, seed)))
    vx, vy, vz, vw = (np.array(a, dtype=np.uint32, ndmin=1) for a in lanes)  # ndmin: arrays, never scalars
    mul, inc, sixteen = np.uint32(1664525), np.uint32(1013904223), np.uint32(16)
    # Arrays wrap silently; errstate also covers any scalar path so no warning can leak.
    with np.errstate(over="ignore"):
        vx, vy, vz, vw = (v * mul + inc for v in (vx, vy, vz, vw))
        # The four updates are sequential in GLSL: each uses the lanes already updated.
        vx = vx + vy * vw
        vy = vy + vz * vx
        vz = vz + vx * vy
        vw = vw + vy * vz
        vx, vy, vz, vw = (v ^ (v >> sixteen) for v in (vx, vy, vz, vw))
        vx = vx + vy * vw
        vy = vy + vz * vx
        vz = vz + vx * vy
        vw = vw + vy * vz
    shape = lanes[0].shape
    return vx.reshape(shape), vy.reshape(shape), vz.reshape(shape), vw.reshape(shape)


def _uniforms(width: int, height: int, spp: int, seed: int) -> tuple[F64, F64, F64]:
    """(H, W, spp) uniforms u.x, u.y, u.z of rng.glsl's unit_floats(pcg4d(x, y, s, seed))."""
    rows, cols, samples = np.meshgrid(np.arange(height), np.arange(width), np.arange(spp), indexing="ij")
    hx, hy, hz, _ = pcg4d(cols, rows, samples, seed)
    # unit_floats: the top 24 bits, so u is exact in float32 and float64 alike.
    ux, uy, uz = (np.right_shift(h, np.uint32(8)).astype(np.float64) * 2.0**-24 for h in (hx, hy, hz))
    return ux, uy, uz


def _sphere_direction(uy: F64, uz: F64) -> F64:
    z = 1.0 - 2.0 * uy
    sxy = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * np.pi * uz
    out: F64 = np.stack([sxy * np.cos(phi), sxy * np.sin(phi), z], axis=-1)
    return out


def volume_samples(width: int, height: int, spp: int, seed: int, *, center: npt.ArrayLike, radius: float) -> F64:
    """(H, W, spp, 3) light sample points of sampler ``volume``, as shadow.comp draws them."""
    ux, uy, uz = _uniforms(width, height, spp, seed)
    points: F64 = np.asarray(center, dtype=np.float64) + (float(radius) * np.cbrt(ux))[..., None] * _sphere_direction(
        uy, uz
    )
    return points


def surface_samples(width: int, height: int, spp: int, seed: int, *, center: npt.ArrayLike, radius: float) -> F64:
    """(H, W, spp, 3) points of sampler ``surface``: uniform on the whole sphere."""
    _, uy, uz = _uniforms(width, height, spp, seed)
    points: F64 = np.asarray(center, dtype=np.float64) + float(radius) * _sphere_direction(uy, uz)
    return points


def _cone_points(origins: npt.ArrayLike, ux: F64, uy: F64, ball: F64, *, center: npt.ArrayLike, radius: float) -> F64:
    """(H, W, spp, 3) points of samplers.glsl's sample_cone for per-pixel origins (H, W, 3) and
    cone coordinates (ux, uy), each (H, W, spp); `ball` stands in from inside the light."""
    o = np.asarray(origins, dtype=np.float64)[:, :, None, :]
    c = np.asarray(center, dtype=np.float64)
    r = float(radius)
    oc = c - o
    d2 = (oc * oc).sum(axis=-1)
    sin2_max = r * r / d2
    inside = ~(sin2_max < 1.0)
    s2 = np.where(inside, 0.0, sin2_max)
    d = np.sqrt(d2)
    w = oc / d[..., None]
    one_minus_cos = ux * (s2 / (1.0 + np.sqrt(1.0 - s2)))
    cos_t = 1.0 - one_minus_cos
    sin_t = np.sqrt(np.maximum(0.0, one_minus_cos * (2.0 - one_minus_cos)))
    phi = 2.0 * np.pi * uy
    sgn = np.where(w[..., 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sgn + w[..., 2])
    b = w[..., 0] * w[..., 1] * a
    t1 = np.stack([1.0 + sgn * w[..., 0] ** 2 * a, sgn * b, -sgn * w[..., 0]], axis=-1)
    t2 = np.stack([b, sgn + w[..., 1] ** 2 * a, -w[..., 1]], axis=-1)
    direction = (sin_t * np.cos(phi))[..., None] * t1 + (sin_t * np.sin(phi))[..., None] * t2 + cos_t[..., None] * w
    t = d * cos_t - np.sqrt(np.maximum(0.0, r * r - d2 * sin_t * sin_t))
    points: F64 = o + t[..., None] * direction
    out: F64 = np.where(inside[..., None], ball, points)  # no cone from inside the light
    return out


def cone_samples(
    origins: npt.ArrayLike, width: int, height: int, spp: int, seed: int, *, center: npt.ArrayLike, radius: float
) -> F64:
    """(H, W, spp, 3) points of sampler ``cone``: a direction uniform in the cone the light subtends,
    ended at its first meeting with the sphere (samplers.glsl)."""
    ux, uy, _ = _uniforms(width, height, spp, seed)
    ball = volume_samples(width, height, spp, seed, center=center, radius=radius)
    return _cone_points(origins, ux, uy, ball, center=center, radius=radius)


def strata_x(spp: int) -> int:
    """Columns of the stratified grid: the largest divisor of spp not above its square root (native/pass_shadow.cpp)."""
    return max(d for d in range(1, int(np.sqrt(spp)) + 2) if d * d <= spp and spp % d == 0)


def strata(spp: int) -> tuple[I64, I64]:
    """(column, row) of each sample's stratum, samplers.glsl's stratum(): in the order of the first
    spp Sobol points for a power-of-two spp (every prefix of 2^k samples spread out), else row by row."""
    nx = strata_x(spp)
    s = np.arange(spp, dtype=np.uint32)
    if spp & (spp - 1):
        return (s % nx).astype(np.int64), (s // nx).astype(np.int64)
    sx = (reverse_bits(s).astype(np.uint64) * nx) >> np.uint64(32)
    sy = (sobol_dim1(s).astype(np.uint64) * (spp // nx)) >> np.uint64(32)
    return sx.astype(np.int64), sy.astype(np.int64)


def stratified_samples(
    origins: npt.ArrayLike, width: int, height: int, spp: int, seed: int, *, center: npt.ArrayLike, radius: float
) -> F64:
    """(H, W, spp, 3) points of sampler ``stratified``: sample s jittered inside stratum strata(spp)[s]
    of an nx x (spp / nx) grid over the cone's coordinates."""
    ux, uy, _ = _uniforms(width, height, spp, seed)
    nx = strata_x(spp)
    sx, sy = strata(spp)
    cx = (sx + ux) / nx
    cy = (sy + uy) / (spp // nx)
    ball = volume_samples(width, height, spp, seed, center=center, radius=radius)
    return _cone_points(origins, cx, cy, ball, center=center, radius=radius)


def reverse_bits(x: npt.ArrayLike) -> U32:
    """bitfieldReverse of GLSL on uint32 arrays."""
    v = np.asarray(x, dtype=np.uint32)
    for shift, mask in ((1, 0x55555555), (2, 0x33333333), (4, 0x0F0F0F0F), (8, 0x00FF00FF)):
        m, k = np.uint32(mask), np.uint32(shift)
        v = (((v >> k) & m) | ((v & m) << k)).astype(np.uint32)
    out: U32 = ((v >> np.uint32(16)) | (v << np.uint32(16))).astype(np.uint32)
    return out


def owen_scramble(x: npt.ArrayLike, seed: npt.ArrayLike) -> U32:
    """samplers.glsl's owen_scramble (Burley 2020 with Vegdahl's permutation), on uint32 arrays."""
    v = reverse_bits(np.asarray(x, dtype=np.uint32))
    sd = np.asarray(seed, dtype=np.uint32)
    with np.errstate(over="ignore"):
        v = v ^ (v * np.uint32(0x3D20ADEA))
        v = v + sd
        v = v * ((sd >> np.uint32(16)) | np.uint32(1))
        v = v ^ (v * np.uint32(0x05526C56))
        v = v ^ (v * np.uint32(0x53A22864))
    return reverse_bits(v)


def sobol_dim1(index: npt.ArrayLike) -> U32:
    """The second 2-D Sobol dimension (direction numbers v0 = 2^31, v(k+1) = vk ^ (vk >> 1)), for
    any 32-bit index (samplers.glsl loops over 16 bits: the same for the spp it allows)."""
    s = np.asarray(index, dtype=np.uint32)
    r = np.zeros_like(s)
    v = 0x80000000
    for k in range(32):
        r = np.where((s >> np.uint32(k)) & np.uint32(1), r ^ np.uint32(v), r)
        v ^= v >> 1
    return r


def sobol_samples(
    origins: npt.ArrayLike, width: int, height: int, spp: int, seed: int, *, center: npt.ArrayLike, radius: float
) -> F64:
    """(H, W, spp, 3) points of sampler ``sobol``: 2-D Sobol points 0..spp-1 over the cone's
    coordinates, Owen-scrambled per pixel and per dimension by pcg4d(x, y, 0x50b01, seed)."""
    rows, cols = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    sx, sy, _, _ = pcg4d(cols, rows, 0x50B01, seed)
    s = np.arange(spp, dtype=np.uint32)
    x = owen_scramble(reverse_bits(s)[None, None, :], sx[..., None])
    y = owen_scramble(sobol_dim1(s)[None, None, :], sy[..., None])
    cx, cy = ((v >> np.uint32(8)).astype(np.float64) * 2.0**-24 for v in (x, y))
    ball = volume_samples(width, height, spp, seed, center=center, radius=radius)
    return _cone_points(origins, cx, cy, ball, center=center, radius=radius)


THESIS_TABLE = 1024


def thesis_table(seed: int) -> F64:
    """(1024, 3) the thesis's table: vectors uniform in [-1, 1]^3, scaled onto the unit sphere where
    longer than 1, as samplers.glsl's thesis_point rebuilds them from the seed."""
    hx, hy, hz, _ = pcg4d(np.arange(THESIS_TABLE), 0x7AB1E, 0, seed)
    v = np.stack([(h >> np.uint32(8)).astype(np.float64) * 2.0**-24 for h in (hx, hy, hz)], axis=-1) * 2.0 - 1.0
    length = np.sqrt((v * v).sum(axis=-1, keepdims=True))
    table: F64 = np.where(length > 1.0, v / length, v)
    return table


def thesis_samples(width: int, height: int, spp: int, seed: int, *, center: npt.ArrayLike, radius: float) -> F64:
    """(H, W, spp, 3) points of sampler ``thesis``: entry s mod 1024 of one table, for every pixel."""
    entries = thesis_table(seed)[np.arange(spp) % THESIS_TABLE]
    points: F64 = np.broadcast_to(
        np.asarray(center, dtype=np.float64) + float(radius) * entries, (height, width, spp, 3)
    ).copy()
    return points


SAMPLERS = ("cone", "stratified", "sobol", "volume", "surface", "thesis")
UNBIASED_SAMPLERS = ("cone", "stratified", "sobol")  # estimate the true (cone) shadow factor


def light_samples(
    sampler: str,
    origins: npt.ArrayLike,
    width: int,
    height: int,
    *,
    spp: int,
    seed: int,
    center: npt.ArrayLike,
    radius: float,
) -> F64:
    """(H, W, spp, 3) end points of every shadow ray of `sampler` (samplers.glsl's light_point)."""
    on_cone = {"cone": cone_samples, "stratified": stratified_samples, "sobol": sobol_samples}
    if sampler in on_cone:
        return on_cone[sampler](origins, width, height, spp, seed, center=center, radius=radius)
    if sampler == "surface":
        return surface_samples(width, height, spp, seed, center=center, radius=radius)
    if sampler == "volume":
        return volume_samples(width, height, spp, seed, center=center, radius=radius)
    if sampler == "thesis":
        return thesis_samples(width, height, spp, seed, center=center, radius=radius)
    raise ValueError(f"unknown sampler {sampler!r}")


def _edges(triangles: npt.ArrayLike) -> tuple[F64, F64, F64]:
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    # Edges from the float32 corners in float64: exact, unlike the host's float32 subtraction.
    return tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]


def mt_distance(o: F64, d: F64, v0: F64, e1: F64, e2: F64) -> F64:
    """Moller-Trumbore distances t of segments o + t d against triangles v0 + u e1 + v e2, NaN where
    intersect.glsl's barycentric tests reject. The leading axes broadcast (the last is xyz): rays
    (R, 1, 3) against triangles (1, T, 3) give (R, T), and rows against rows give one t a row.

    Written per component so every temporary has the broadcast shape, not that shape times 3.
    """
    dx, dy, dz = (d[..., k] for k in range(3))
    ax, ay, az = (e1[..., k] for k in range(3))
    bx, by, bz = (e2[..., k] for k in range(3))
    px, py, pz = dy * bz - dz * by, dz * bx - dx * bz, dx * by - dy * bx  # p = d x e2
    det = ax * px + ay * py + az * pz
    nonzero = det != 0.0  # exact test, like the shader: no epsilon
    inv = 1.0 / np.where(nonzero, det, 1.0)
    sx, sy, sz = (o[..., k] - v0[..., k] for k in range(3))
    u = (sx * px + sy * py + sz * pz) * inv
    qx, qy, qz = sy * az - sz * ay, sz * ax - sx * az, sx * ay - sy * ax  # q = s x e1
    v = (dx * qx + dy * qy + dz * qz) * inv
    t = (bx * qx + by * qy + bz * qz) * inv
    inside = nonzero & (u >= 0.0) & (u <= 1.0) & (v >= 0.0) & (u + v <= 1.0)
    distance: F64 = np.where(inside, t, np.nan)
    return distance


def _segment_t(o: F64, d: F64, v0: F64, e1: F64, e2: F64) -> F64:
    """(R, T) Moller-Trumbore distances of R rays against T triangles (mt_distance)."""
    return mt_distance(o[:, None], d[:, None], v0[None], e1[None], e2[None])


def _chunks(n: int, size: int) -> Iterator[tuple[int, int]]:
    for start in range(0, n, size):
        yield start, min(n, start + size)


def first_hit(triangles: npt.ArrayLike, origins: npt.ArrayLike, dirs: npt.ArrayLike, tmax: float = 1.0) -> I64:
    """(R,) index of the first triangle, in buffer order, hit with 0 < t < tmax; -1 for none.

    That is the triangle an any-hit loop over the buffer stops at (accel_none.glsl trace).
    """
    v0, e1, e2 = _edges(triangles)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    found = np.full(len(o), -1, dtype=np.int64)
    for r0, r1 in _chunks(len(o), max(1, CHUNK_PAIRS // TRIANGLE_CHUNK)):
        for t0, t1 in _chunks(len(v0), TRIANGLE_CHUNK):
            todo = r0 + np.flatnonzero(found[r0:r1] < 0)  # rays already blocked need no more tests
            if todo.size == 0:
                break
            t = _segment_t(o[todo], d[todo], v0[t0:t1], e1[t0:t1], e2[t0:t1])
            hit = (t > 0.0) & (t < tmax)  # NaN compares false: rejected pairs never hit
            any_hit = hit.any(axis=1)
            found[todo[any_hit]] = t0 + hit.argmax(axis=1)[any_hit]
    return found


def closest_hit(triangles: npt.ArrayLike, origins: npt.ArrayLike, dirs: npt.ArrayLike) -> tuple[F64, I64]:
    """(R,) closest t > 0 and its triangle index; inf and -1 where the ray hits nothing.

    Ties keep the lower index, like ranges.glsl's closest-hit loop (it needs t < current tmax).
    """
    v0, e1, e2 = _edges(triangles)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    best_t = np.full(len(o), np.inf)
    best_i = np.full(len(o), -1, dtype=np.int64)
    for r0, r1 in _chunks(len(o), max(1, CHUNK_PAIRS // TRIANGLE_CHUNK)):
        for t0, t1 in _chunks(len(v0), TRIANGLE_CHUNK):
            t = _segment_t(o[r0:r1], d[r0:r1], v0[t0:t1], e1[t0:t1], e2[t0:t1])
            t = np.where(t > 0.0, t, np.inf)  # NaN and t <= 0 are misses
            j = t.argmin(axis=1)  # argmin returns the first of equal minima
            tj = t[np.arange(r1 - r0), j]
            better = tj < best_t[r0:r1]
            best_t[r0:r1] = np.where(better, tj, best_t[r0:r1])
            best_i[r0:r1] = np.where(better, t0 + j, best_i[r0:r1])
    return best_t, best_i


UNBLOCKED = -1
BEHIND = -2  # the light point lies behind the receiver's tangent plane: blocked by it, not traced


def behind_receiver(position: npt.ArrayLike, normal: npt.ArrayLike, targets: npt.ArrayLike) -> Bool:
    """(P, S): light points behind the tangent plane of their surface pixel (shadow.comp's
    dot(n, x - p) <= 0), for the G-buffer (H, W, 4) and targets (P, S, 3) of shadow_segments."""
    pos, nrm = np.asarray(position, dtype=np.float64), np.asarray(normal, dtype=np.float64)
    surface = pos[..., 3] != 0.0
    p, n = pos[surface][:, None, :3], nrm[surface][:, None, :3]
    behind: Bool = ((np.asarray(targets, dtype=np.float64) - p) * n).sum(axis=-1) <= 0.0
    return behind


def shadow_first_blockers(
    triangles: npt.ArrayLike, origins: npt.ArrayLike, targets: npt.ArrayLike, behind: npt.ArrayLike | None = None
) -> I64:
    """(P, S) first blocking triangle of each segment origin[p] -> target[p, s]; UNBLOCKED (-1) if
    none; BEHIND (-2), untraced, where `behind` (behind_receiver) is set. Blocked means != -1."""
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    tg = np.asarray(targets, dtype=np.float64).reshape(len(o), -1, 3)
    spp = tg.shape[1]
    skip = np.zeros((len(o), spp), dtype=bool) if behind is None else np.asarray(behind, dtype=bool)
    out = np.full((len(o), spp), BEHIND, dtype=np.int64)
    ray_o = np.repeat(o, spp, axis=0)[~skip.reshape(-1)]
    out[~skip] = first_hit(triangles, ray_o, tg.reshape(-1, 3)[~skip.reshape(-1)] - ray_o, 1.0)
    return out


def shadow_reference(
    triangles: npt.ArrayLike,
    origins: npt.ArrayLike,
    targets: npt.ArrayLike,
    *,
    behind: npt.ArrayLike | None = None,
    adaptive: int = 0,
) -> F64:
    """(P,) fraction of each origin's segments (to its S targets) blocked."""
    return adaptive_fraction(shadow_first_blockers(triangles, origins, targets, behind) != UNBLOCKED, adaptive)


def adaptive_fraction(blocked: npt.ArrayLike, adaptive: int) -> F64:
    """(P,) shadow factor from (P, spp) blocked flags as shadow.comp reduces them: with adaptive
    sampling on, a pixel whose first `adaptive` rays agree keeps their answer and casts no more."""
    b = np.asarray(blocked, dtype=bool)
    fraction: F64 = b.mean(axis=1)
    if adaptive:
        first = b[:, :adaptive]
        agree = first.all(axis=1) | ~first.any(axis=1)
        fraction = np.where(agree, first[:, 0].astype(np.float64), fraction)
    return fraction


ORIGIN_ULPS = np.float32(256.0)  # origin.glsl


def ulp_origin_fallback(max_coordinate: float) -> tuple[np.float32, np.float32]:
    """(absolute offset, threshold) of the ulp rule for a scene whose largest |coordinate| is
    ``max_coordinate``, as native/scene.cpp set_ulp_origin derives frame.ray.y and .z."""
    threshold = np.maximum(np.float32(max_coordinate) / np.float32(32.0), np.finfo(np.float32).tiny)
    ulp = np.nextafter(threshold, np.float32(np.inf)) - threshold
    return ORIGIN_ULPS * ulp, threshold


def ulp_origins(position: npt.ArrayLike, normal: npt.ArrayLike, *, max_coordinate: float) -> npt.NDArray[np.float32]:
    """origin.glsl's ORIGIN_ULP in float32: each coordinate moves int(256 n) ulps away from 0's
    side (Waechter & Binder), or, below the threshold, by the absolute offset times n."""
    p = np.asarray(position, dtype=np.float32)
    n = np.asarray(normal, dtype=np.float32)
    offset, threshold = ulp_origin_fallback(max_coordinate)
    of = (ORIGIN_ULPS * n).astype(np.int32)  # GLSL ivec3(float) truncates toward zero too
    with np.errstate(over="ignore"):
        moved = (p.view(np.int32) + np.where(p < 0, -of, of)).view(np.float32)
    near_zero: npt.NDArray[np.float32] = p + offset * n  # float32 product, then float32 sum
    return np.where(np.abs(p) < threshold, near_zero, moved)


ORIGIN_RULES = ("fixed", "ulp")


def shadow_segments(
    position: npt.ArrayLike,
    normal: npt.ArrayLike,
    *,
    spp: int,
    seed: int,
    center: npt.ArrayLike,
    radius: float,
    offset: float,
    sampler: str = "cone",
    origin: str = "fixed",
    max_coordinate: float = 0.0,
) -> tuple[Bool, F64, F64]:
    """(surface mask (H, W), origins (P, 3), targets (P, spp, 3)) of shadow.comp's rays.

    ``position``/``normal`` are the G-buffer, (H, W, 4); a pixel has a surface where position.w
    != 0. Origin rule ``fixed``: pushed ``offset`` along the (viewer-facing) normal, as the
    shader does; ``ulp``: :func:`ulp_origins` with the scene's largest |coordinate|.
    """
    pos = np.asarray(position, dtype=np.float64)
    nrm = np.asarray(normal, dtype=np.float64)
    height, width = pos.shape[:2]
    surface = pos[..., 3] != 0.0
    if origin == "fixed":
        all_origins = pos[..., :3] + float(offset) * nrm[..., :3]
    elif origin == "ulp":
        p32, n32 = np.asarray(position, np.float32)[..., :3], np.asarray(normal, np.float32)[..., :3]
        all_origins = ulp_origins(p32, n32, max_coordinate=max_coordinate).astype(np.float64)
    else:
        raise ValueError(f"unknown origin rule {origin!r}")
    targets = light_samples(sampler, all_origins, width, height, spp=spp, seed=seed, center=center, radius=radius)
    return surface, all_origins[surface], targets[surface]


def frame_segments(
    cfg: FrameConfig, position: npt.ArrayLike, normal: npt.ArrayLike, *, max_coordinate: float
) -> tuple[Bool, F64, F64, Bool]:
    """shadow_segments for a FrameConfig, with the light and offset rounded to float32 as the device
    receives them, plus behind_receiver: (surface, origins, targets, behind)."""

    def f32(v: float) -> float:
        return float(np.float32(v))

    surface, origins, targets = shadow_segments(
        position, normal, spp=cfg.spp, seed=cfg.seed, center=tuple(f32(c) for c in cfg.light_center),
        radius=f32(cfg.light_radius), offset=f32(cfg.shadow_offset), sampler=cfg.sampler, origin=cfg.origin,
        max_coordinate=max_coordinate,
    )  # fmt: skip
    return surface, origins, targets, behind_receiver(position, normal, targets)


def shadow_factor_reference(
    triangles: npt.ArrayLike,
    position: npt.ArrayLike,
    normal: npt.ArrayLike,
    *,
    spp: int,
    seed: int,
    center: npt.ArrayLike,
    radius: float,
    offset: float,
    sampler: str = "cone",
    origin: str = "fixed",
    max_coordinate: float = 0.0,
    adaptive: int = 0,
) -> F64:
    """(H, W) shadow factor of shadow.comp from a G-buffer; 0 where there is no surface."""
    surface, origins, targets = shadow_segments(
        position, normal, spp=spp, seed=seed, center=center, radius=radius, offset=offset, sampler=sampler,
        origin=origin, max_coordinate=max_coordinate,
    )  # fmt: skip
    out = np.zeros(surface.shape)
    behind = behind_receiver(position, normal, targets)
    out[surface] = shadow_reference(triangles, origins, targets, behind=behind, adaptive=adaptive)
    return out


def count_tests_none(first_blockers: npt.ArrayLike, triangle_count: int) -> int:
    """Ray-triangle tests of ACCEL_NONE: a segment tests triangles 0..first blocker, all of them if
    unblocked, none if behind the receiver."""
    f = np.asarray(first_blockers, dtype=np.int64)
    return int(np.where(f >= 0, f + 1, np.where(f == BEHIND, 0, triangle_count)).sum())


def count_tests_spheres(
    first_blockers: npt.ArrayLike,
    origins: npt.ArrayLike,
    targets: npt.ArrayLike,
    spheres: npt.ArrayLike,
    ranges: npt.ArrayLike,
) -> int:
    """Ray-triangle tests of ACCEL_SPHERES with exact (float64) bounding-sphere culls.

    accel_spheres.glsl trace walks the objects in order and tests every triangle of an object whose sphere the
    segment t in [0, 1] passes within, stopping at the first hit. Objects are contiguous in buffer
    order and spheres bound their triangles, so the hit it stops at is the ``first_blockers`` one.
    """
    f = np.asarray(first_blockers, dtype=np.int64).reshape(-1)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    tg = np.asarray(targets, dtype=np.float64).reshape(len(o), -1, 3)
    traced = f != BEHIND  # the rest cost no test
    f = f[traced]
    ray_o = np.repeat(o, tg.shape[1], axis=0)[traced]
    d = tg.reshape(-1, 3)[traced] - ray_o
    sph = np.asarray(spheres, dtype=np.float64).reshape(-1, 4)
    rng = np.asarray(ranges, dtype=np.int64).reshape(-1, 2)
    # hit_sphere: closest point of the segment to the centre, within the radius (inclusive).
    oc = sph[None, :, :3] - ray_o[:, None, :]  # (R, K, 3)
    tc = np.clip(np.einsum("rkc,rc->rk", oc, d) / np.einsum("rc,rc->r", d, d)[:, None], 0.0, 1.0)
    gap = ray_o[:, None, :] + tc[..., None] * d[:, None, :] - sph[None, :, :3]
    passes = np.einsum("rkc,rkc->rk", gap, gap) <= sph[None, :, 3] ** 2
    first, count = rng[:, 0], rng[:, 1]
    owner = np.searchsorted(first + count, f, side="right")  # object of the blocker (f >= 0)
    blocked = f >= 0
    # Objects before the blocker's (all of them if unblocked) cost their whole range when not culled.
    before = np.arange(len(rng))[None, :] < np.where(blocked, owner, len(rng))[:, None]
    tests = (passes & before) @ count
    tests += np.where(blocked, f - first[np.minimum(owner, len(rng) - 1)] + 1, 0)
    return int(tests.sum())


def camera_rays(
    eye: npt.ArrayLike, target: npt.ArrayLike, up: npt.ArrayLike, fov_y_deg: float, *, width: int, height: int
) -> F64:
    """(H, W, 3) unnormalised primary-ray directions through pixel centres (row 0 at the top)."""
    e, tg, u = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    forward = (tg - e) / np.linalg.norm(tg - e)
    right = np.cross(forward, u)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    tan_half = np.tan(np.radians(fov_y_deg) / 2.0)
    aspect = width / height
    ndc_x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    ndc_y = (np.arange(height) + 0.5) / height * 2.0 - 1.0
    # Image y grows downward while world up is +up: hence the minus on the vertical term.
    dirs: F64 = (
        forward[None, None, :]
        + (ndc_x * tan_half * aspect)[None, :, None] * right[None, None, :]
        - (ndc_y * tan_half)[:, None, None] * true_up[None, None, :]
    )
    return dirs


def primary_reference(triangles: npt.ArrayLike, eye: npt.ArrayLike, dirs: npt.ArrayLike) -> tuple[F64, I64, F64]:
    """Closest hits of rays eye + t * dirs[y, x]: t (H, W), triangle (H, W), position (H, W, 3).

    Where a ray hits nothing: t = inf, triangle = -1, position = NaN.
    """
    d = np.asarray(dirs, dtype=np.float64)
    e = np.asarray(eye, dtype=np.float64)
    flat = d.reshape(-1, 3)
    t, index = closest_hit(triangles, np.broadcast_to(e, flat.shape), flat)
    with np.errstate(invalid="ignore"):  # inf * 0 components of misses become NaN, as documented
        position = e + np.where(np.isfinite(t), t, np.nan)[:, None] * flat
    return t.reshape(d.shape[:-1]), index.reshape(d.shape[:-1]), position.reshape(d.shape)
