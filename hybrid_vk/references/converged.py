"""The converged true shadow factor, in float64 on the CPU: the reference the samplers are judged by.

The true shadow factor at a surface point p is the blocked fraction of the solid angle the
spherical light subtends at p. Directions uniform in that cone (Shirley & Wang 1994) estimate it
without bias; here they come from a 2-D Sobol net, Owen-scrambled independently per pixel, so a
pixel's error falls faster than plain Monte Carlo's 1/sqrt(N) (Owen 1997: for an indicator with
a smooth edge in 2-D the RMS error goes as N^-3/4). Each ray ends at its near hit on the sphere.

Rules at the point itself (p is used exactly, with no offset; this is the truth, not the shader):
* a direction below p's tangent plane (dot(d, n) <= 0) is blocked by p's own surface: for a
  closed mesh the ray enters the solid it starts on, for an open one the visible side faces away;
* so a light wholly below the horizon gives exactly 1, a light straddling it with nothing else in
  the way gives the cap fraction below the horizon in closed form, and a light wholly above it
  with no object's bounding sphere meeting the cone gives exactly 0: these pixels are not sampled;
* closed convex objects (the thesis boxes) are tested as solids, the ray clipped by their face
  planes (Haines 1991); an object p lies on (within TOLERANCE) is not tested: a ray leaving a
  convex solid's surface outward never meets it again. Other objects are tested triangle by
  triangle (Moller-Trumbore), ignoring triangles coplanar with p through p and hits nearer than
  TOLERANCE (the G-buffer point is off its plane by float32 rounding, so those hits are p's own);
* the enclosure (object 0) is skipped when it is proven convex with the light ball and every p
  inside, as the shader's skip: no segment between interior points crosses it. Else it is tested.

The error is estimated from two independent scrambles a and b of `samples` points each.
`factor` is their mean; per pixel |a - b| / 2 estimates its standard error (E[(a - b)^2] = 2 var(a)
and var((a + b) / 2) = var(a) / 2), and `error_rms` is the RMS of (a - b) / 2 over the sampled
pixels: the RMS error of `factor` itself. `error_rms_single` = RMS(a - b) / sqrt(2) is that of one
scramble alone.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..files import atomic_write
from ..scene import Scene
from .mirror import pcg4d, reverse_bits, sobol_dim1
from .tiles import estimated_seconds, resolve_workers, run_tiles, tune_malloc

F64 = npt.NDArray[np.float64]
U32 = npt.NDArray[np.uint32]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]
Progress = Callable[[int, int], None]

CODE_VERSION = "1"  # part of the cache key: bump whenever a change could move any result
# Of the scene's extent. G-buffer points lie within 1.2e-5 (extent 12.4) of their face's plane at
# 320x240 step 4 (measured); ten times that is still far below any penumbra's width.
TOLERANCE = 1e-5
PARALLEL = 1.0 - 1e-4  # |cos| above which a triangle counts as parallel to p's surface
CHUNK_SAMPLES = 1 << 19  # pixel samples per NumPy step: keeps each (pixels, samples) temporary at 4 MiB
# Tile side in pixels: one task each. 32x32 at 4096 samples is about half a second of work (a
# task's overhead on Dask is about a millisecond), and a 320x240 view is 80 tasks to balance.
TILE = 32


@dataclass(frozen=True)
class ConvergedReference:
    factor: F64  # (H, W) true shadow factor, mean of the two scrambles; NaN where no surface
    std_error: F64  # (H, W) |a - b| / 2, the estimated standard error of factor; 0 exact, NaN no surface
    exact: Bool  # (H, W) surface pixels answered without sampling
    error_rms: float  # RMS over sampled pixels of (a - b) / 2: the RMS error of `factor`
    error_rms_single: float  # RMS(a - b) / sqrt(2): the RMS error of one scramble's estimate
    samples: int  # cone samples per pixel per scramble (factor uses twice as many)
    seed: int
    seconds: float  # compute time; 0 when loaded from the cache
    cached: bool
    surface_pixels: int
    exact_pixels: int  # surface pixels answered without sampling (exactly 0, exactly 1, or closed form)
    key: str  # the cache key


def default_cache_dir() -> Path:
    env = os.environ.get("HYBRIDVK_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "hybridvk" / "reference"


# ---- samples ----


def sobol_2d(n: int) -> tuple[U32, U32]:
    """The first n points of the 2-D Sobol sequence as 32-bit fractions (dimension 0 is van der
    Corput; dimension 1 has the direction numbers of the primitive polynomial x + 1)."""
    i = np.arange(n, dtype=np.uint32)
    return reverse_bits(i), sobol_dim1(i)


def owen_scramble(x: npt.ArrayLike, seed: npt.ArrayLike) -> U32:
    """Nested uniform (Owen) scrambling of 32-bit fractions by Burley's hash (Practical Hash-based
    Owen Scrambling, JCGT 2020): in the bit-reversed value each multiply by an even constant and the
    add change a bit only through the bits below it, i.e. each digit through the digits above it."""
    a = reverse_bits(x)
    s = np.asarray(seed, dtype=np.uint32)
    with np.errstate(over="ignore"):
        a = a + s
        for k in (0x6C50B47C, 0xB82F1E52, 0xC7AFE638, 0x8D22F6E6):
            a = a ^ (a * np.uint32(k))
    return reverse_bits(a)


def unit(x: U32) -> F64:
    out: F64 = (x.astype(np.float64) + 0.5) * 2.0**-32  # the middle of each 2^-32 cell: never 0 or 1
    return out


def cap_fraction_beyond(delta: npt.ArrayLike, alpha: npt.ArrayLike) -> F64:
    """Fraction of a spherical cap of half-angle alpha that lies beyond a great circle whose angular
    distance from the cap's axis is delta (delta > 0: the axis is on the near side).

    For 0 <= delta <= alpha the part beyond has area A = 2[acos(sin d / sin a) - cos a acos(tan d /
    tan a)] of the cap's 2 pi (1 - cos a); delta < 0 is its complement.
    """
    d = np.asarray(delta, dtype=np.float64)
    a = np.broadcast_to(np.asarray(alpha, dtype=np.float64), d.shape)
    ad = np.minimum(np.abs(d), a)
    with np.errstate(invalid="ignore", divide="ignore"):
        area = 2.0 * (
            np.arccos(np.clip(np.sin(ad) / np.sin(a), -1.0, 1.0))
            - np.cos(a) * np.arccos(np.clip(np.tan(ad) / np.tan(a), -1.0, 1.0))
        )
    one_minus_cos = 2.0 * np.sin(0.5 * a) ** 2
    part = np.clip(area / (2.0 * np.pi * one_minus_cos), 0.0, 1.0)
    out: F64 = np.where(d >= 0.0, part, 1.0 - part)
    return out


# ---- geometry ----


@dataclass(frozen=True)
class _Geometry:
    spheres: F64  # (K, 4) centre, radius grown by the tolerance
    tested: Bool  # (K,) objects any ray is tested against (the proven enclosure is not)
    convex: Bool  # (K,) closed convex objects, tested as solids
    planes: F64  # (K, F, 4) outward unit normal, offset (n . x = offset on the face); padded with no-ops
    triangles: F64  # (K, T, 3, 3) v0, e1, e2 per triangle; padded with zeros (never hit)
    normals: F64  # (K, T, 3) unit geometric normal; 0 for padding
    real: Bool  # (K, T) false for padding and zero-area triangles
    tolerance: float  # absolute


def _object_planes(tri: F64, tol: float) -> F64 | None:
    """(F, 4) outward planes if the triangles form a closed convex surface, else None."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    if len(tri) < 4 or (length <= 0).any():
        return None
    n = n / length[:, None]
    offset = np.einsum("fc,fc->f", n, tri[:, 0])
    corners = tri.reshape(-1, 3)
    side = corners @ n.T - offset  # (3F, F) height of every corner over every face plane
    if side.max() > tol:
        if side.min() < -tol:
            return None  # corners on both sides of some plane: not convex
        n, offset = -n, -offset  # wound inward
    # Closed: every edge shared by exactly two faces (corners matched by position, not by index).
    _, ids = np.unique(corners, axis=0, return_inverse=True)
    ids = ids.reshape(-1, 3)
    edges = np.sort(np.concatenate([ids[:, [0, 1]], ids[:, [1, 2]], ids[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts != 2).any():
        return None
    planes = np.concatenate([n, offset[:, None]], axis=1)
    _, first = np.unique(np.round(planes / tol), axis=0, return_index=True)  # a box's two triangles a face
    out: F64 = planes[np.sort(first)]
    return out


def _enclosure_skippable(scene: Scene, tri: F64, points: F64, *, center: F64, radius: float, tol: float) -> bool:
    """The shader's enclosure skip, proven here: object 0 convex, the light ball and every point inside."""
    if scene.enclosure_triangles <= 0 or len(scene.object_ranges) == 0:
        return False
    first, count = (int(v) for v in scene.object_ranges[0])
    if first != 0 or count != scene.enclosure_triangles:
        return False
    n = np.cross(tri[:count, 1] - tri[:count, 0], tri[:count, 2] - tri[:count, 0])
    length = np.linalg.norm(n, axis=1)
    if (length <= 0).any():
        return False
    n = n / length[:, None]
    offset = np.einsum("fc,fc->f", n, tri[:count, 0])
    inside = n @ tri[:count].reshape(-1, 3).mean(axis=0) - offset  # the centroid's side is the inside
    n, offset = n * np.sign(inside)[:, None], offset * np.sign(inside)
    if (np.sign(inside) == 0).any() or ((tri[:count].reshape(-1, 3) @ n.T - offset) < -tol).any():
        return False
    if ((n @ center - offset) < radius).any():
        return False
    return bool(((points @ n.T - offset) >= -tol).all())


def _prepare(scene: Scene, points: F64, center: F64, radius: float) -> _Geometry:
    tol = TOLERANCE * scene.extent()
    tri = scene.triangles().astype(np.float64)
    ranges = scene.object_ranges.astype(np.int64)
    k = len(ranges)
    spheres = scene.object_spheres().astype(np.float64)
    spheres[:, 3] += tol
    tested = np.ones(k, dtype=bool)
    if _enclosure_skippable(scene, tri, points, center=center, radius=radius, tol=tol):
        tested[0] = False
    plane_list: list[F64 | None] = []
    for o, (first, count) in enumerate(ranges):
        is_enclosure = o == 0 and scene.enclosure_triangles > 0  # seen from inside: never a solid
        plane_list.append(None if is_enclosure else _object_planes(tri[first : first + count], tol))
    convex = np.array([p is not None for p in plane_list], dtype=bool)
    f_max = max([len(p) for p in plane_list if p is not None], default=1)
    planes = np.zeros((k, f_max, 4))
    planes[:, :, 3] = 1.0  # n = 0, offset 1: every point is inside, no ray is clipped
    for o, p in enumerate(plane_list):
        if p is not None:
            planes[o, : len(p)] = p
    t_max = int(ranges[:, 1].max()) if k else 1
    triangles = np.zeros((k, t_max, 3, 3))
    normals = np.zeros((k, t_max, 3))
    face_n = scene.face_normals().astype(np.float64)
    face_n /= np.maximum(np.linalg.norm(face_n, axis=1, keepdims=True), 1e-300)
    for o, (first, count) in enumerate(ranges):
        t = tri[first : first + count]
        triangles[o, :count, 0] = t[:, 0]
        triangles[o, :count, 1] = t[:, 1] - t[:, 0]
        triangles[o, :count, 2] = t[:, 2] - t[:, 0]
        normals[o, :count] = face_n[first : first + count]
    real = np.linalg.norm(normals, axis=2) > 0
    return _Geometry(spheres, tested, convex, planes, triangles, normals, real, tol)


# ---- one chunk of pixels ----


@dataclass(frozen=True)
class _Cone:
    w: F64  # (P, 3) unit axis
    t1: F64  # (P, 3) basis perpendicular to w
    t2: F64
    dist: F64  # (P,) |c - p|
    one_minus_cos_max: F64  # (P,) 2 from inside the light (the whole sphere)
    inside: Bool  # (P,)


def _cone(p: F64, center: F64, radius: float) -> _Cone:
    oc = center - p
    d2 = (oc * oc).sum(axis=1)
    dist = np.sqrt(d2)
    w = oc / dist[:, None]
    sin2 = radius * radius / d2
    inside = ~(sin2 < 1.0)
    s2 = np.where(inside, 0.0, sin2)
    omc = np.where(inside, 2.0, s2 / (1.0 + np.sqrt(1.0 - s2)))  # 1 - cos, accurate for tiny lights
    sgn = np.where(w[:, 2] >= 0.0, 1.0, -1.0)  # Duff et al. 2017
    a = -1.0 / (sgn + w[:, 2])
    b = w[:, 0] * w[:, 1] * a
    t1 = np.stack([1.0 + sgn * w[:, 0] ** 2 * a, sgn * b, -sgn * w[:, 0]], axis=1)
    t2 = np.stack([b, sgn + w[:, 1] ** 2 * a, -w[:, 1]], axis=1)
    return _Cone(w, t1, t2, dist, omc, inside)


def _candidates(geo: _Geometry, p: F64, n: F64, cone: _Cone) -> Bool:
    """(P, K) objects whose (grown) bounding sphere meets the segments from p to the light, above p's plane."""
    v = geo.spheres[None, :, :3] - p[:, None, :]
    rho = geo.spheres[None, :, 3]
    length = np.linalg.norm(v, axis=2)
    axial = np.einsum("pkc,pc->pk", v, cone.w)
    alpha = np.where(cone.inside, np.pi, np.arccos(np.clip(1.0 - cone.one_minus_cos_max, -1.0, 1.0)))
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.arccos(np.clip(axial / length, -1.0, 1.0))
        gamma = np.arcsin(np.clip(rho / length, 0.0, 1.0))
    meets = (length <= rho) | (beta - gamma < alpha[:, None] + 1e-9)
    meets &= np.einsum("pkc,pc->pk", v, n) + rho > 0.0  # some of it above p's tangent plane
    meets &= cone.inside[:, None] | (axial - rho < cone.dist[:, None])  # not wholly beyond the light
    out: Bool = meets & geo.tested[None, :]
    return out


def _convex_hits(geo: _Geometry, obj: I64, p: F64, d: tuple[F64, F64, F64], tmax: F64) -> Bool:
    """(m, N) segments p + t d, 0 < t < tmax, crossing the boundary of convex object obj (per row)."""
    pl = geo.planes[obj]  # (m, F, 4)
    num = pl[:, :, 3] - np.einsum("mfc,mc->mf", pl[:, :, :3], p)  # >= 0 where p is inside the plane
    t_in = np.full(tmax.shape, -np.inf)
    t_out = np.full(tmax.shape, np.inf)
    miss = np.zeros(tmax.shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for f in range(pl.shape[1]):
            den = d[0] * pl[:, f, 0, None] + d[1] * pl[:, f, 1, None] + d[2] * pl[:, f, 2, None]
            t = num[:, f, None] / den
            t_in = np.where(den < 0.0, np.maximum(t_in, t), t_in)
            t_out = np.where(den > 0.0, np.minimum(t_out, t), t_out)
            miss |= (den == 0.0) & (num[:, f, None] < 0.0)
    crosses = ((t_in > 0.0) & (t_in < tmax)) | ((t_out > 0.0) & (t_out < tmax))
    out: Bool = ~miss & (t_in < t_out) & crosses
    return out


def _own_triangles(geo: _Geometry, obj: I64, p: F64, n: F64) -> Bool:
    """(m, T) triangles of object obj (per row) parallel to p's surface and through p: p's own plane."""
    normals = geo.normals[obj]
    parallel = np.abs(np.einsum("mtc,mc->mt", normals, n)) >= PARALLEL
    through = np.abs(np.einsum("mtc,mtc->mt", normals, p[:, None, :] - geo.triangles[obj][:, :, 0])) <= geo.tolerance
    out: Bool = parallel & through
    return out


def _triangle_hits(geo: _Geometry, obj: I64, p: F64, n: F64, d: tuple[F64, F64, F64], *, tmax: F64) -> Bool:
    """(m, N) segments hitting any triangle of object obj (Moller-Trumbore), p's own plane excepted."""
    tris = geo.triangles[obj]  # (m, T, 3, 3)
    own = _own_triangles(geo, obj, p, n)
    hit = np.zeros(tmax.shape, dtype=bool)
    dx, dy, dz = d
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(tris.shape[1]):
            use = ~own[:, k] & geo.real[obj, k]
            if not use.any():
                continue
            v0, e1, e2 = (tris[:, k, j][:, :, None] for j in range(3))  # (m, 3, 1)
            px, py, pz = dy * e2[:, 2] - dz * e2[:, 1], dz * e2[:, 0] - dx * e2[:, 2], dx * e2[:, 1] - dy * e2[:, 0]
            det = e1[:, 0] * px + e1[:, 1] * py + e1[:, 2] * pz
            inv = 1.0 / det
            s = p[:, :, None] - v0  # (m, 3, 1)
            u = (s[:, 0] * px + s[:, 1] * py + s[:, 2] * pz) * inv
            qx, qy, qz = (
                s[:, 1] * e1[:, 2] - s[:, 2] * e1[:, 1],
                s[:, 2] * e1[:, 0] - s[:, 0] * e1[:, 2],
                (s[:, 0] * e1[:, 1] - s[:, 1] * e1[:, 0]),
            )
            v = (dx * qx + dy * qy + dz * qz) * inv
            t = (e2[:, 0] * qx + e2[:, 1] * qy + e2[:, 2] * qz) * inv
            h = (det != 0.0) & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > geo.tolerance) & (t < tmax)
            hit |= h & use[:, None]
    return hit


def _sampled_fraction(
    geo: _Geometry,
    p: F64,
    n: F64,
    cone: _Cone,
    pairs: tuple[I64, I64, Bool],
    *,
    u: tuple[F64, F64],
    radius: float,
) -> F64:
    """(P,) blocked fraction of the P pixels' cone samples u (each (P, N))."""
    omc = u[0] * cone.one_minus_cos_max[:, None]
    cos_t = 1.0 - omc
    sin_t = np.sqrt(np.maximum(0.0, omc * (2.0 - omc)))
    phi = 2.0 * np.pi * u[1]
    a, b = sin_t * np.cos(phi), sin_t * np.sin(phi)
    d = tuple(a * cone.t1[:, c, None] + b * cone.t2[:, c, None] + cos_t * cone.w[:, c, None] for c in range(3))
    dist = cone.dist[:, None]
    root = np.sqrt(np.maximum(0.0, radius * radius - (dist * sin_t) ** 2))
    tmax = dist * cos_t + np.where(cone.inside[:, None], root, -root)  # near hit; far hit from inside
    blocked = d[0] * n[:, 0, None] + d[1] * n[:, 1, None] + d[2] * n[:, 2, None] <= 0.0
    pix, obj, solid = pairs
    # Pairs are sorted by pixel; the r-th candidate of each pixel is one batch with distinct pixels.
    starts = np.searchsorted(pix, pix, side="left")
    rank = np.arange(len(pix)) - starts
    for r in range(int(rank.max()) + 1 if len(rank) else 0):
        for as_solid in (True, False):
            sel = (rank == r) & (solid == as_solid)
            if not sel.any():
                continue
            q, o = pix[sel], obj[sel]
            dq = (d[0][q], d[1][q], d[2][q])
            if as_solid:
                hit = _convex_hits(geo, o, p[q], dq, tmax[q])
            else:
                hit = _triangle_hits(geo, o, p[q], n[q], dq, tmax=tmax[q])
            blocked[q] |= hit
    out: F64 = blocked.mean(axis=1)
    return out


def _pairs(geo: _Geometry, p: F64, n: F64, cone: _Cone) -> tuple[I64, I64, Bool]:
    """Candidate (pixel, object) pairs sorted by pixel, and whether each is tested as a solid.

    A convex object p lies on is dropped when p's normal faces out of it (a ray leaving it
    outward cannot meet it again); seen from inside it is tested triangle by triangle instead.
    """
    pix, obj = np.nonzero(_candidates(geo, p, n, cone))
    solid = geo.convex[obj]
    pl = geo.planes[obj]
    height = pl[:, :, 3] - np.einsum("mfc,mc->mf", pl[:, :, :3], p[pix])  # >= 0 inside each plane
    nearest = np.argmin(np.abs(height), axis=1)
    on_surface = solid & (np.abs(height).min(axis=1) <= geo.tolerance) & (height.min(axis=1) >= -geo.tolerance)
    outward = np.einsum("mc,mc->m", pl[np.arange(len(obj)), nearest, :3], n[pix]) > 0.0
    solid &= ~on_surface
    keep = ~(on_surface & outward)
    # A triangle object all of whose triangles are p's own plane (a floor under p) cannot block.
    tri = np.flatnonzero(keep & ~solid)
    keep[tri] = (geo.real[obj[tri]] & ~_own_triangles(geo, obj[tri], p[pix[tri]], n[pix[tri]])).any(axis=1)
    return pix[keep], obj[keep], solid[keep]


def _chunk(
    geo: _Geometry,
    p: F64,
    n: F64,
    xy: I64,
    *,
    center: F64,
    radius: float,
    base: tuple[U32, U32],
    seed: int,
) -> tuple[F64, F64, Bool]:
    """(a, b, exact) for P pixels: the two scrambles' estimates; exact pixels have a == b, no sampling."""
    cone = _cone(p, center, radius)
    height = np.einsum("pc,pc->p", n, center - p)  # of the light's centre over p's tangent plane
    below = height <= -radius
    pix, obj, solid = _pairs(geo, p, n, cone)
    has = np.zeros(len(p), dtype=bool)
    has[pix] = True
    a = np.zeros(len(p))
    exact = below | ~has
    a[below] = 1.0
    straddle = ~below & ~has & (height < radius) & ~cone.inside
    alpha = np.arccos(1.0 - cone.one_minus_cos_max[straddle])
    a[straddle] = cap_fraction_beyond(np.arcsin(np.clip(height[straddle] / cone.dist[straddle], -1, 1)), alpha)
    exact &= ~(~has & cone.inside)  # from inside the light there is no closed form: sample
    b = a.copy()
    todo = np.flatnonzero(~exact)
    if todo.size:
        remap = np.full(len(p), -1, dtype=np.int64)
        remap[todo] = np.arange(todo.size)
        keep = remap[pix] >= 0
        sub = (remap[pix[keep]], obj[keep], solid[keep])
        sub_cone = _Cone(*(getattr(cone, f)[todo] for f in ("w", "t1", "t2", "dist", "one_minus_cos_max", "inside")))
        for scramble, out in ((0, a), (1, b)):
            h0, h1, _, _ = pcg4d(xy[todo, 0, None], xy[todo, 1, None], scramble, seed)
            u = (unit(owen_scramble(base[0][None, :], h0)), unit(owen_scramble(base[1][None, :], h1)))
            out[todo] = _sampled_fraction(geo, p[todo], n[todo], sub_cone, sub, u=u, radius=radius)
    return a, b, exact


# ---- one tile: a task ----


@dataclass(frozen=True)
class TileJob:
    """What every tile reads: sent to each worker once (tiles.py), never with every task."""

    geo: _Geometry
    center: F64
    radius: float
    base: tuple[U32, U32]  # the unscrambled Sobol net
    seed: int


def compute_tile(job: TileJob, p: F64, n: F64, xy: I64) -> tuple[F64, F64, Bool]:
    """(a, b, exact) for one tile's surface pixels, CHUNK_SAMPLES pixel-samples at a time. Each
    pixel's numbers depend on that pixel alone (its own Owen scrambles, its own candidates), never
    on which others share its tile or chunk: any split gives the same bits."""
    tune_malloc()
    a, b, exact = np.zeros(len(p)), np.zeros(len(p)), np.zeros(len(p), dtype=bool)
    step = max(1, CHUNK_SAMPLES // len(job.base[0]))
    for lo in range(0, len(p), step):
        hi = min(len(p), lo + step)
        a[lo:hi], b[lo:hi], exact[lo:hi] = _chunk(job.geo, p[lo:hi], n[lo:hi], xy[lo:hi], center=job.center,
                                                  radius=job.radius, base=job.base, seed=job.seed)  # fmt: skip
    return a, b, exact


def tile_groups(ys: I64, xs: I64, tile: int) -> list[I64]:
    """The surface pixels (indices into ys, xs) of each tile x tile square of the image that has
    any, tiles in raster order, each tile's pixels in raster order."""
    columns = int(xs.max()) // tile + 1 if len(xs) else 1
    ids = (ys // tile) * columns + xs // tile
    order = np.argsort(ids, kind="stable")
    bounds = np.flatnonzero(np.diff(ids[order])) + 1
    return [g for g in np.split(order, bounds) if len(g)]


# ---- the entry point ----


def _key(
    scene: Scene, position: npt.NDArray[np.float32], normal: npt.NDArray[np.float32], *, center: F64, radius: float,
    samples: int, seed: int,
) -> str:  # fmt: skip
    h = hashlib.sha256()
    h.update(f"converged {CODE_VERSION} {scene.digest()} {scene.enclosure_triangles} {scene.closed}".encode())
    h.update(f" {center.tolist()} {radius!r} {samples} {seed} {position.shape}".encode())
    h.update(np.ascontiguousarray(position).tobytes())
    h.update(np.ascontiguousarray(normal).tobytes())
    return h.hexdigest()[:24]


def _load(path: Path, key: str) -> ConvergedReference | None:
    try:
        with np.load(path) as z:
            if str(z["key"]) != key:
                return None
            return ConvergedReference(
                factor=z["factor"], std_error=z["std_error"], exact=z["exact"], error_rms=float(z["error_rms"]),
                error_rms_single=float(z["error_rms_single"]), samples=int(z["samples"]), seed=int(z["seed"]),
                seconds=0.0, cached=True, surface_pixels=int(z["surface_pixels"]),
                exact_pixels=int(z["exact_pixels"]), key=key,
            )  # fmt: skip
    except (OSError, KeyError, ValueError):
        return None  # missing or unreadable: recompute


def _store(path: Path, ref: ConvergedReference) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, key=ref.key, factor=ref.factor, std_error=ref.std_error, exact=ref.exact,
                     error_rms=ref.error_rms, error_rms_single=ref.error_rms_single, samples=ref.samples, seed=ref.seed,
                     surface_pixels=ref.surface_pixels, exact_pixels=ref.exact_pixels)  # fmt: skip

    atomic_write(path, write)


def converged_reference(
    scene: Scene,
    position: npt.ArrayLike,
    normal: npt.ArrayLike,
    *,
    light_center: npt.ArrayLike | None = None,
    light_radius: float | None = None,
    samples: int = 4096,
    seed: int = 0,
    cache_dir: Path | None = None,
    cache: bool = True,
    progress: Progress | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    tile: int = TILE,
) -> ConvergedReference:
    """The true shadow factor at every G-buffer point (position, normal: (H, W, 4), position.w == 0
    where there is no surface), from two Owen-scrambled Sobol nets of `samples` cone directions.

    The light defaults to scene.light. Results are cached in cache_dir (default $HYBRIDVK_CACHE or
    ~/.cache/hybridvk/reference) under a hash of every input and CODE_VERSION; cache=False neither
    reads nor writes it. progress(done, total) is called with surface pixels done, as each tile ends.

    The view is split into tile x tile squares, one task each (tiles.py): workers=1 computes them
    here in turn; workers=N > 1 on a local Dask cluster of N processes started for the call;
    workers=None picks (one per core, or here for a small job: tiles.resolve_workers); scheduler
    (an address) runs them on that Dask scheduler's workers instead. None of it changes a bit of
    the result, nor the cache key.
    """
    pos = np.asarray(position, dtype=np.float32)
    nrm = np.asarray(normal, dtype=np.float32)
    if pos.ndim != 3 or pos.shape[2] != 4 or nrm.shape != pos.shape:
        raise ValueError(f"position and normal must both be (H, W, 4), got {pos.shape} and {nrm.shape}")
    if samples < 1 or samples & (samples - 1):
        raise ValueError(f"samples must be a power of two (a whole Sobol net), got {samples}")
    if tile < 1:
        raise ValueError(f"tile must be at least 1 pixel, got {tile}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    center = np.asarray(scene.light.center if light_center is None else light_center, dtype=np.float64)
    radius = float(scene.light.radius if light_radius is None else light_radius)
    if center.shape != (3,) or not np.isfinite(center).all() or not radius > 0 or not np.isfinite(radius):
        raise ValueError(f"bad light: centre {center.tolist()}, radius {radius}")
    key = _key(scene, pos, nrm, center=center, radius=radius, samples=samples, seed=seed)
    path = (cache_dir if cache_dir is not None else default_cache_dir()) / f"{key}.npz"
    if cache:
        hit = _load(path, key)
        if hit is not None:
            return hit

    start = time.perf_counter()
    height, width = pos.shape[:2]
    surface = pos[..., 3] != 0.0
    ys, xs = np.nonzero(surface)
    p = pos[ys, xs, :3].astype(np.float64)
    n = nrm[ys, xs, :3].astype(np.float64)
    if not (np.isfinite(p).all() and np.isfinite(n).all()):
        raise ValueError("the G-buffer holds a non-finite position or normal on a surface pixel")
    job = TileJob(_prepare(scene, p, center, radius), center, radius, sobol_2d(samples), seed)
    xy = np.stack([xs, ys], axis=1).astype(np.int64)
    a, b, exact = np.zeros(len(p)), np.zeros(len(p)), np.zeros(len(p), dtype=bool)
    groups = tile_groups(ys, xs, tile)
    done = 0

    def place(i: int, result: tuple[F64, F64, Bool]) -> None:
        nonlocal done
        g = groups[i]
        a[g], b[g], exact[g] = result
        done += len(g)
        if progress is not None:
            progress(done, len(p))

    guess = estimated_seconds(len(p), samples, int(job.geo.tested.sum()))
    local = 1 if scheduler is not None else resolve_workers(workers, guess)
    run_tiles(compute_tile, job, [(p[g], n[g], xy[g]) for g in groups], workers=local, scheduler=scheduler,
              on_done=place)  # fmt: skip
    half_diff = 0.5 * (a - b)
    sampled = ~exact
    factor = np.full((height, width), np.nan)
    std_error = np.full((height, width), np.nan)
    factor[ys, xs] = 0.5 * (a + b)
    std_error[ys, xs] = np.abs(half_diff)
    exact_map = np.zeros((height, width), dtype=bool)
    exact_map[ys, xs] = exact
    rms = float(np.sqrt(np.mean(half_diff[sampled] ** 2))) if sampled.any() else 0.0
    ref = ConvergedReference(
        factor=factor, std_error=std_error, exact=exact_map, error_rms=rms, error_rms_single=rms * np.sqrt(2.0),
        samples=samples, seed=seed, seconds=time.perf_counter() - start, cached=False, surface_pixels=len(p),
        exact_pixels=int(exact.sum()), key=key,
    )  # fmt: skip
    if cache:
        _store(path, ref)
    return ref
