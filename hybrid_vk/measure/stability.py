"""`hybridvk stability`: the numerical-stability suite, one table row per check.

Each row names a case, its parameters, the measured figure, the threshold and whether it passed
("info" rows report a figure without a threshold, e.g. Moller-Trumbore's leak count beside the
watertight test's). Rows come from real renders on the device; the float64 references are
hybrid_vk/references/mirror.py's. tests/device/test_stability.py runs the same cases at the --quick sizes.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..frame import frame_config, upload
from ..mesh import mesh_scene
from ..native import HVK_ERROR_INVALID_ARGUMENT, HVK_ERROR_UNSUPPORTED, FrameConfig, NativeError, Renderer
from ..references import mirror as ref
from ..scene import Camera, Light, Scene, SceneError, thesis_scene

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
CSV_COLUMNS = ["case", "parameters", "measured", "threshold", "passed", "device", "driver", "commit", "date"]


@dataclass(frozen=True)
class Row:
    case: str
    parameters: str
    measured: str
    threshold: str
    passed: bool | None  # None: reported only

    def as_dict(self) -> dict[str, object]:
        verdict = "info" if self.passed is None else ("pass" if self.passed else "FAIL")
        return {"case": self.case, "parameters": self.parameters, "measured": self.measured,
                "threshold": self.threshold, "passed": verdict}  # fmt: skip


@dataclass(frozen=True)
class Sizes:
    """Image sizes of each case: the full suite, or --quick (also what the tests run)."""

    lit: tuple[int, int]
    leak_bvh: int  # leak images are square, every ray on an edge, a vertex or a diagonal
    leak_none: int
    contact: tuple[int, int]
    scale: tuple[int, int]
    light: tuple[int, int]
    long_side: int  # 1xN and Nx1
    determinism: tuple[int, int]


FULL = Sizes(lit=(160, 120), leak_bvh=1024, leak_none=64, contact=(160, 120), scale=(128, 96), light=(96, 72),
             long_side=16384, determinism=(128, 96))  # fmt: skip
QUICK = Sizes(lit=(64, 48), leak_bvh=128, leak_none=32, contact=(64, 48), scale=(64, 48), light=(48, 36),
              long_side=2048, determinism=(32, 24))  # fmt: skip


# ---- scenes built from boxes and quads -------------------------------------------------------


def _scene(name: str, parts: list[tuple[F64, npt.NDArray[np.int64]]], camera: Camera, light: Light) -> Scene:
    """One object per part (vertices, faces); no enclosure."""
    vertices: list[F64] = []
    faces: list[npt.NDArray[np.int64]] = []
    ranges: list[tuple[int, int]] = []
    first = corners = 0
    for v, f in parts:
        faces.append(f + corners)
        vertices.append(v)
        ranges.append((first, len(f)))
        first += len(f)
        corners += len(v)
    all_faces = np.concatenate(faces).astype(np.int32)
    return Scene(name=name, vertices=np.concatenate(vertices).astype(np.float32), faces=all_faces,
                 albedo=np.full((len(all_faces), 3), 0.7, dtype=np.float32),
                 object_ranges=np.array(ranges, dtype=np.uint32), camera=camera, light=light)  # fmt: skip


_CUBE = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.float64)
_CUBE_FACES = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5],
                        [0, 1, 5], [0, 5, 4], [2, 6, 7], [2, 7, 3]], dtype=np.int64)  # fmt: skip


def _box(lo: npt.ArrayLike, hi: npt.ArrayLike) -> tuple[F64, npt.NDArray[np.int64]]:
    lo_, hi_ = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return lo_ + _CUBE * (hi_ - lo_), _CUBE_FACES.copy()


def _quad(half: float) -> tuple[F64, npt.NDArray[np.int64]]:
    """The floor y = 0, |x|, |z| <= half."""
    v = np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], dtype=np.float64)
    return v, np.array([[0, 2, 1], [0, 3, 2]], dtype=np.int64)


def _transform(scene: Scene, rotation: F64, scale: float, shift: float) -> Scene:
    """The whole scene (geometry, camera, light) rotated, scaled, then shifted by (shift, shift, shift)."""

    def f(p: tuple[float, float, float]) -> tuple[float, float, float]:
        q = rotation @ np.asarray(p, dtype=np.float64) * scale + shift
        return (float(q[0]), float(q[1]), float(q[2]))

    v = (scene.vertices.astype(np.float64) @ rotation.T) * scale + shift
    up = rotation @ np.asarray(scene.camera.up, dtype=np.float64)
    camera = Camera(f(scene.camera.eye), f(scene.camera.target), (float(up[0]), float(up[1]), float(up[2])),
                    scene.camera.fov_y_deg)  # fmt: skip
    light = Light(f(scene.light.center), scene.light.radius * scale)
    return replace(scene, vertices=v.astype(np.float32), camera=camera, light=light)


def _rotation(axis: tuple[float, float, float], angle: float) -> F64:
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    out: F64 = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
    return out


TILT = _rotation((1.0, 2.0, 3.0), 0.4)  # no axis-aligned plane: positions round in every coordinate


@dataclass(frozen=True)
class Frame:
    shadow: F32
    position: F32
    normal: F32


def _render(r: Renderer, cfg: FrameConfig) -> Frame:
    r.configure(cfg)
    r.render(1)
    position, normal = r.read_gbuffer()
    return Frame(r.read_shadow(), position, normal)


DENOISERS = ("aaf", "atrous")


def _denoised(r: Renderer, cfg: FrameConfig, denoise: str) -> tuple[F32, F32]:
    """(denoised factor, the shadow pass's own estimate) of cfg with a denoiser."""
    r.configure(replace(cfg, denoise=denoise))
    r.render(1)
    return r.read_shadow(), r.read_raw_shadow()


def _in_unit_range(s: F32) -> bool:
    return bool(np.isfinite(s).all() and ((s >= 0) & (s <= 1)).all())


def _sane(frame: Frame, spp: int) -> bool:
    """No NaN or Inf, factors in [0, 1] and whole multiples of 1/spp."""
    s = frame.shadow
    whole = np.rint(s.astype(np.float64) * spp).astype(np.float32) / np.float32(spp)
    finite = bool(np.isfinite(s).all() and np.isfinite(frame.position).all() and np.isfinite(frame.normal).all())
    return finite and bool(((s >= 0) & (s <= 1)).all()) and bool(np.array_equal(s, whole))


def _f32(v: tuple[float, ...]) -> F64:
    return np.asarray(v, dtype=np.float32).astype(np.float64)


# ---- 1. certainly lit --------------------------------------------------------------------------


def _lit_scene(elevation_deg: float) -> Scene:
    """A floor, a box floating above it, and a light at `elevation_deg` above the floor's horizon,
    small enough that its whole ball stays above the floor plane."""
    distance = 10.0
    e = np.radians(elevation_deg)
    center = (distance * np.cos(e), distance * np.sin(e), 0.0)
    camera = Camera((-3.0, 3.0, 3.0), (0.5, 0.0, 0.0), (0.0, 1.0, 0.0), 60.0)
    light = Light((float(center[0]), float(center[1]), 0.0), 0.5 * distance * np.sin(e))
    return _scene(f"lit-{elevation_deg:g}", [_quad(4.0), _box((-0.5, 0.5, -0.5), (0.5, 1.5, 0.5))], camera, light)


def _certainly_lit(scene: Scene, frame: Frame) -> npt.NDArray[np.bool_]:
    """Floor pixels whose every segment to the light provably misses the box: the box's bounding
    sphere is farther from the segment to the light's centre than its radius plus the light's."""
    floor_n = scene.face_normals()[0]
    on_floor = (frame.position[..., 3] != 0) & (np.abs(frame.normal[..., :3]) == np.abs(floor_n)).all(axis=-1)
    p = frame.position[..., :3].astype(np.float64)
    box = scene.triangles()[2:].astype(np.float64).reshape(-1, 3)
    b_center = 0.5 * (box.min(axis=0) + box.max(axis=0))
    b_radius = float(np.linalg.norm(box - b_center, axis=1).max())
    c = _f32(scene.light.center)
    seg = c - p
    s = np.clip(np.einsum("hwc,hwc->hw", b_center - p, seg) / np.einsum("hwc,hwc->hw", seg, seg), 0.0, 1.0)
    gap = np.linalg.norm(p + s[..., None] * seg - b_center, axis=-1)
    clear = gap > b_radius + scene.light.radius + 1e-3 * b_radius
    out: npt.NDArray[np.bool_] = on_floor & clear
    return out


def _plane_margin(scene: Scene, frame: Frame) -> tuple[float, float]:
    """(least ratio of the ulp rule's push along n to the G-buffer point's distance from the floor
    plane, largest such distance in ulps of the point's largest coordinate) over floor pixels."""
    floor = scene.triangles()[0].astype(np.float64)
    n = np.cross(floor[1] - floor[0], floor[2] - floor[0])
    n /= np.linalg.norm(n)
    on_floor = (frame.position[..., 3] != 0) & (np.abs(frame.normal[..., :3]) == np.abs(scene.face_normals()[0])).all(
        -1
    )
    p32, n32 = frame.position[on_floor][:, :3], frame.normal[on_floor][:, :3]
    p = p32.astype(np.float64)
    dist = np.abs((p - floor[0]) @ n)
    mag = np.abs(p32).max(axis=1)
    ulps = dist / (np.nextafter(mag, np.float32(np.inf)) - mag)
    o = ref.ulp_origins(p32, n32, max_coordinate=scene.max_coordinate()).astype(np.float64)
    push = np.einsum("pc,pc->p", o - p, n32.astype(np.float64))
    ratio = push / np.maximum(dist, np.finfo(np.float64).tiny)
    return float(ratio.min()), float(ulps.max())


def case_certainly_lit(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    yield from certainly_lit_rays(r, sizes)
    yield from _map_acne(r, sizes)


def certainly_lit_rays(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    """The case's rows from shadow rays: acne on the certainly-lit floor, the lit skip, the ulp margin."""
    w, h = sizes.lit
    worst_ratio, worst_ulps = np.inf, 0.0
    for shift in (0.0, 1e4):
        for elevation in (30.0, 10.0, 1.0, 0.1):
            scene = _transform(_lit_scene(elevation), TILT, 1.0, shift)
            upload(r, scene)
            for origin in ("ulp", "fixed"):
                cfg = frame_config(scene, w, h, spp=4, accel="bvh", intersect="watertight", origin=origin)
                frame = _render(r, cfg)
                lit = _certainly_lit(scene, frame)
                acne = int((frame.shadow[lit] != 0).sum())
                required = origin == "ulp" or shift == 0.0
                yield Row("1 certainly lit", f"elevation {elevation:g} deg, shift {shift:g}, origin {origin}",
                          f"{acne} of {int(lit.sum())} pixels nonzero", "0" if required else "-",
                          acne == 0 and lit.sum() > 0 if required else None)  # fmt: skip
                # The certainly-lit skip (cone.glsl) must answer the same as the rays, at every
                # elevation and scale, acne included.
                skipped = _render(r, replace(cfg, skips=("enclosure", "lit")))
                counts = r.count_tests()  # one counting pass and read-back
                answered = (counts.shadow_rays - counts.rays_cast) // cfg.spp
                same = bool(np.array_equal(skipped.shadow, frame.shadow))
                yield Row("1 certainly lit", f"lit skip, elevation {elevation:g} deg, shift {shift:g}, origin {origin}",
                          f"{answered} pixels answered without rays, image {'bit-identical' if same else 'differs'}",
                          "bit-identical", same)  # fmt: skip
                if origin == "ulp":
                    ratio, ulps = _plane_margin(scene, frame)
                    worst_ratio, worst_ulps = min(worst_ratio, ratio), max(worst_ulps, ulps)
    yield Row("1 certainly lit", "ulp push along n / G-buffer distance from the plane (least)",
              f"{worst_ratio:.1f} (G-buffer error up to {worst_ulps:.1f} ulps of max|p|)", "> 1",
              worst_ratio > 1.0)  # fmt: skip


MAP_TECHNIQUES = ("map-hard", "map-pcf", "map-pcss")
MAP_ELEVATIONS = (30.0, 10.0, 1.0, 0.1)
MAP_SWEEP_ELEVATION = 10.0  # the scale and translation sweep's light


def _map_acne(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    """Shadow maps (default size and bias) on the certainly-lit floor: the share of its pixels
    reported shadowed, across elevations, scales and translations. Required 0 for map-hard and
    map-pcss within the ray rows' translation range (SHIFT_REQUIRED); PCF's kernel, the light's size
    whatever the blocker's distance, reaches the box from some certainly-lit pixels (shadow it
    spreads, not acne), so its acne proper is measured on the floor alone, without the box."""
    w, h = sizes.lit
    transforms = [(e, 1.0, 0.0) for e in MAP_ELEVATIONS]
    transforms += [(MAP_SWEEP_ELEVATION, k, 0.0) for k in SCALES] + [(MAP_SWEEP_ELEVATION, 1.0, t) for t in SHIFTS]
    for elevation, scale, shift in transforms:
        full = _lit_scene(elevation)
        alone = replace(full, faces=full.faces[:2], albedo=full.albedo[:2], object_ranges=full.object_ranges[:1])
        where = f"elevation {elevation:g} deg, scale {scale:g}, shift {shift:g}"
        for shadows in MAP_TECHNIQUES:
            for untransformed, what in ((full, "certainly-lit floor"), (alone, "floor alone")):
                if what == "floor alone" and shadows != "map-pcf":
                    continue
                scene = _transform(untransformed, TILT, scale, shift)
                upload(r, scene)
                frame = _render(r, frame_config(scene, w, h, accel="bvh", shadows=shadows))
                lit = _certainly_lit(scene, frame) if what != "floor alone" else frame.position[..., 3] != 0
                acne = int((frame.shadow[lit] != 0).sum())
                required = (shadows != "map-pcf" or what == "floor alone") and shift <= SHIFT_REQUIRED
                yield Row("1 certainly lit", f"{shadows} {what}, {where}",
                          f"{acne} of {int(lit.sum())} pixels nonzero ({acne / max(int(lit.sum()), 1):.2%})",
                          "0" if required else "-", (acne == 0 and lit.sum() > 0) if required else None)  # fmt: skip


# ---- 2. edge and vertex leaks -----------------------------------------------------------------


def leak_scene(n: int, depth: float = 3.0) -> tuple[Scene, float]:
    """A closed box whose front is a grid of 2x2-pixel quads seen head-on by an n x n camera (n a
    power of two) with a 90 degree field of view: every pixel's ray passes exactly through a
    corner, a shared edge or a quad diagonal. Returns the scene and the z beyond which a ray has
    passed the front (the back face is farther still).

    Exactness in float32: the camera looks down -z from (0, 0, 2), so the shader's ray
    direction is (ndc.x, -ndc.y, -1) exactly (tan 45 deg rounds to 1.0f, the basis is (1,0,0),
    (0,1,0), (0,0,-1), ndc = (px + 0.5) / n * 2 - 1 is exact). Corner (c, r), for even c and r, is
    eye + s * (ndc_c, -ndc_r, -1) with s = depth + k / 4096 (k from a hash of c, r: the front is
    bumpy, and its corners carry 24 significant bits, so Moller-Trumbore's arithmetic rounds):
    s has 14 significant bits and ndc_c at most 10 (n <= 1024), so the corner is a float exactly
    on pixel (c, r)'s ray. An edge between corners of one row lies in the plane of
    that row's rays, so the odd pixels between them meet it exactly; likewise columns; pixel
    (c+1, r+1)'s direction is the mean of those of (c, r) and (c+2, r+2), so it meets the diagonal.
    """
    if n > 1024:
        raise ValueError("leak grids are exact up to 1024 x 1024")
    eye = np.array([0.0, 0.0, 2.0])
    cols = np.arange(0, n + 1, 2)
    ndc = (cols + 0.5) / n * 2 - 1  # corner columns/rows: pixels 0, 2, ..., n
    k = len(ndc)
    cc, rr = np.meshgrid(cols, cols)  # (row, col)
    s = depth + ((cc * 2654435761 + rr * 40503) % 4096) / 4096.0
    front = np.stack([eye[0] + s * ndc[None, :], eye[1] - s * ndc[:, None], eye[2] - s], axis=-1).reshape(-1, 3)
    z_back = eye[2] - 2 * depth - 1.0
    idx = np.arange(k * k).reshape(k, k)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    faces = [np.stack([a, c, b], axis=-1).reshape(-1, 3), np.stack([a, d, c], axis=-1).reshape(-1, 3)]
    lo, hi = front.min(axis=0), front.max(axis=0)
    back = np.array([[lo[0], lo[1], z_back], [hi[0], lo[1], z_back], [hi[0], hi[1], z_back], [lo[0], hi[1], z_back]])
    base = k * k
    faces.append(np.array([[base, base + 2, base + 1], [base, base + 3, base + 2]]))
    # Sides: each joins one boundary run of front corners to one back edge, as a fan from a back
    # corner, so every front boundary edge is shared (the mesh is closed, without T-junctions).
    runs = [(idx[0, :], base + 0, base + 1), (idx[:, -1], base + 1, base + 2),
            (idx[-1, ::-1], base + 2, base + 3), (idx[::-1, 0], base + 3, base + 0)]  # fmt: skip
    for run, b0, b1 in runs:
        fan = [[b0, run[i + 1], run[i]] for i in range(len(run) - 1)] + [[b0, b1, run[-1]]]
        faces.append(np.array(fan))
    vertices = np.concatenate([front, back])
    assert np.array_equal(vertices.astype(np.float32).astype(np.float64), vertices)  # exact in float32
    camera = Camera((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 90.0)
    light = Light((0.0, 0.0, 1.5), 0.1)
    return _scene(f"leak-grid-{n}", [(vertices, np.concatenate(faces))], camera, light), float(z_back + 0.5)


def count_leaks(r: Renderer, n: int, *, intersect: str, accel: str) -> tuple[int, int]:
    """(rays that did not stop at the front face, rays) for primary rays at the leak grid."""
    scene, z_passed = leak_scene(n)
    upload(r, scene)
    cfg = frame_config(scene, n, n, spp=1, accel=accel, primary="ray", intersect=intersect, origin="ulp")
    frame = _render(r, cfg)
    stopped = (frame.position[..., 3] != 0) & (frame.position[..., 2] > z_passed)
    return int((~stopped).sum()), n * n


def case_leaks(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    for accel, n in (("bvh", sizes.leak_bvh), ("none", sizes.leak_none)):
        for intersect in ("watertight", "mt"):
            leaks, rays = count_leaks(r, n, intersect=intersect, accel=accel)
            robust = intersect == "watertight"
            where = f"{intersect}, {accel}, {n}x{n} primary rays at corners/edges/diagonals"
            yield Row("2 edge/vertex leaks", where, f"{leaks} of {rays} rays pass", "0" if robust else "-",
                      leaks == 0 if robust else None)  # fmt: skip
    if r.device.ray_query:
        # The driver's own triangle test (the grid is not the enclosure, so none of ours runs): its
        # count is reported beside ours, not held to our threshold.
        n = sizes.leak_bvh
        leaks, rays = count_leaks(r, n, intersect="watertight", accel="rayquery")
        where = f"the driver's test, rayquery, {n}x{n} primary rays at corners/edges/diagonals"
        yield Row("2 edge/vertex leaks", where, f"{leaks} of {rays} rays pass", "-", None)


# ---- 3. contact ---------------------------------------------------------------------------------


def contact_scene(gap: float) -> Scene:
    """A unit box hovering `gap` above a floor, lit from -x so low (tan elevation = gap / 4) that
    light passes under the box through the gap onto the floor beyond it, which the camera sees."""
    distance = 8.0
    e = np.arctan(gap / 4.0)
    center = (-distance * np.cos(e), distance * np.sin(e), 0.0)
    light = Light((float(center[0]), float(center[1]), 0.0), 0.25 * distance * np.tan(e))
    camera = Camera((2.5, 1.2, 1.8), (1.4, 0.0, 0.0), (0.0, 1.0, 0.0), 50.0)
    return _scene(f"contact-{gap:g}", [_quad(6.0), _box((-0.5, gap, -0.5), (0.5, gap + 1.0, 0.5))], camera, light)


def contact_mismatch(r: Renderer, gap: float, sizes: Sizes, *, origin: str) -> tuple[int, int]:
    """(floor pixels whose factor differs from the exact one, floor pixels compared). The exact
    factor: float64 segments from the exact surface point (no offset) to the same light samples,
    against the box alone (the light's ball is above the floor, so the floor cannot block)."""
    scene = contact_scene(gap)
    upload(r, scene)
    w, h = sizes.contact
    spp = 4
    # Points in the light's ball do not depend on where a ray starts, so the device (from its
    # lifted origin) and the exact reference (from the surface point) aim at the same points.
    cfg = frame_config(scene, w, h, spp=spp, accel="bvh", intersect="watertight", origin=origin, sampler="volume")
    frame = _render(r, cfg)
    dirs = ref.camera_rays(cfg.eye, cfg.target, cfg.up, cfg.fov_y_deg, width=w, height=h)
    _, tri, exact = ref.primary_reference(scene.triangles(), cfg.eye, dirs)
    floor = (tri >= 0) & (tri < 2) & (frame.normal[..., 1] == 1.0)
    targets = ref.volume_samples(w, h, spp, cfg.seed, center=_f32(cfg.light_center),
                                 radius=float(np.float32(cfg.light_radius)))  # fmt: skip
    blockers = ref.shadow_first_blockers(scene.triangles()[2:], exact[floor], targets[floor])
    want = np.rint((blockers >= 0).mean(axis=1) * spp).astype(np.float32) / np.float32(spp)
    return int((frame.shadow[floor] != want).sum()), int(floor.sum())


CONTACT_GAPS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
CONTACT_RIGHT = 0.005  # at most this fraction of floor pixels may differ (knife-edge segments)
CONTACT_ULP_GAP = 1e-4  # the ulp rule must be right down to this gap (x box size)


def case_contact(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    yield from contact_rays(r, sizes)
    yield from _contact_maps(r, sizes)


def contact_rays(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    """The case's rows from shadow rays, for each origin rule."""
    for origin in ("ulp", "fixed"):
        right = []
        for gap in CONTACT_GAPS:
            bad, total = contact_mismatch(r, gap, sizes, origin=origin)
            ok = total > 0 and bad <= CONTACT_RIGHT * total
            right.append(ok)
            yield Row("3 contact", f"gap {gap:g} x box, origin {origin}", f"{bad} of {total} floor pixels differ",
                      f"<= {CONTACT_RIGHT:.1%}", None)  # fmt: skip
        # The smallest gap from which every larger one is right.
        smallest = next((g for i, g in enumerate(CONTACT_GAPS) if all(right[i:])), None)
        required = origin == "ulp"
        yield Row("3 contact", f"smallest right gap, origin {origin}", f"{smallest:g}" if smallest else "none",
                  f"<= {CONTACT_ULP_GAP:g}" if required else "-",
                  (smallest is not None and smallest <= CONTACT_ULP_GAP) if required else None)  # fmt: skip


def _contact_maps(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    for shadows in MAP_TECHNIQUES:
        right = []
        for gap in CONTACT_GAPS:
            bad, total = contact_mismatch_map(r, gap, sizes, shadows=shadows)
            right.append(total > 0 and bad <= CONTACT_RIGHT * total)
            yield Row("3 contact", f"{shadows}, gap {gap:g} x box", f"{bad} of {total} floor pixels off by > 0.5",
                      f"<= {CONTACT_RIGHT:.1%}", None)  # fmt: skip
        smallest = next((g for i, g in enumerate(CONTACT_GAPS) if all(right[i:])), None)
        yield Row("3 contact", f"{shadows}, smallest right gap", f"{smallest:g}" if smallest else "none", "-", None)


def contact_mismatch_map(r: Renderer, gap: float, sizes: Sizes, *, shadows: str) -> tuple[int, int]:
    """(floor pixels whose shadow-map factor is more than 0.5 from the exact one, floor pixels).
    The light is tiny (its radius half the gap), so the exact factor is the point light's: whether
    the float64 segment from the exact surface point to the light's centre meets the box."""
    scene = contact_scene(gap)
    upload(r, scene)
    w, h = sizes.contact
    cfg = frame_config(scene, w, h, accel="bvh", shadows=shadows)
    frame = _render(r, cfg)
    dirs = ref.camera_rays(cfg.eye, cfg.target, cfg.up, cfg.fov_y_deg, width=w, height=h)
    _, tri, exact = ref.primary_reference(scene.triangles(), cfg.eye, dirs)
    floor = (tri >= 0) & (tri < 2) & (frame.normal[..., 1] == 1.0)
    c = _f32(cfg.light_center)
    blocked = ref.first_hit(scene.triangles()[2:], exact[floor], c - exact[floor]) >= 0
    return int((np.abs(frame.shadow[floor] - blocked) > 0.5).sum()), int(floor.sum())


# ---- 4. scale invariance and the precision envelope --------------------------------------------

SCALES = (1e-4, 1e-2, 1e2, 1e4, 1e5)
SHIFTS = (1e2, 1e3, 1e4, 1e5, 1e6)
SCALE_NOISE = 0.01  # fraction of pixels a scaled image may differ by (knife edges move with rounding)
# The robust modes must stay within the noise up to this translation. Beyond it the ulp rule's
# offset (256 ulps of the coordinate: 0.0156 at 1e3, 1e-3 of the room) moves contact shadows.
SHIFT_REQUIRED = 1e2
SCALE_DENOISED_ALLOWANCE = 1e-4  # RMS: a scaled scene's float32 weights round differently (measured ~1e-7)


def _differ(r: Renderer, scene: Scene, base: F32, sizes: Sizes, modes: tuple[str, str]) -> float:
    upload(r, scene)
    frame = _render(r, frame_config(scene, *sizes.scale, accel="bvh", intersect=modes[0], origin=modes[1]))
    return float((frame.shadow != base).mean())


def _rms(a: F32, b: F32) -> float:
    return float(np.sqrt(np.mean((a.astype(np.float64) - b) ** 2)))


def case_scale_denoised(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    """The denoisers under the same scalings (robust modes): a filter whose widths and edge stops
    are all relative (to the light, the blocker, the view) must not amplify the few pixels a scaled
    scene's raw estimate changes: the denoised images differ by at most as much (RMS) as the raw ones,
    plus a rounding allowance."""
    scene = thesis_scene(2)
    cfg = frame_config(scene, *sizes.scale, accel="bvh", intersect="watertight", origin="ulp", spp=8)
    upload(r, scene)
    base = {d: _denoised(r, cfg, d) for d in DENOISERS}
    for k in SCALES:
        scaled = _transform(scene, np.eye(3), k, 0.0)
        upload(r, scaled)
        scaled_cfg = frame_config(scaled, *sizes.scale, accel="bvh", intersect="watertight", origin="ulp", spp=8)
        for d in DENOISERS:
            denoised, raw = _denoised(r, scaled_cfg, d)
            raw_rms, den_rms = _rms(raw, base[d][1]), _rms(denoised, base[d][0])
            ok = _in_unit_range(denoised) and den_rms <= raw_rms + SCALE_DENOISED_ALLOWANCE
            yield Row("4 scale invariance, denoised", f"scale {k:g}, {d}",
                      f"RMS difference {den_rms:.2e} (raw {raw_rms:.2e})",
                      f"<= raw's + {SCALE_DENOISED_ALLOWANCE:g}", ok)  # fmt: skip


def case_scale(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    scene = thesis_scene(2)
    eye = np.eye(3)
    for modes in (("watertight", "ulp"), ("mt", "fixed")):
        label = "/".join(modes)
        upload(r, scene)
        base = _render(r, frame_config(scene, *sizes.scale, accel="bvh", intersect=modes[0], origin=modes[1])).shadow
        robust = modes == ("watertight", "ulp")
        for k in SCALES:
            d = _differ(r, _transform(scene, eye, k, 0.0), base, sizes, modes)
            yield Row("4 scale invariance", f"scale {k:g}, {label}", f"{d:.2%} of pixels differ",
                      f"<= {SCALE_NOISE:.0%}", d <= SCALE_NOISE)  # fmt: skip
        within_all = []
        for t in SHIFTS:
            d = _differ(r, _transform(scene, eye, 1.0, t), base, sizes, modes)
            ulp = float(np.spacing(np.float32(t)))
            within = d <= SCALE_NOISE
            within_all.append(within)
            yield Row("4 translation", f"shift {t:g} (ulp {ulp:g} = {ulp / scene.extent():.1e} of the scene), {label}",
                      f"{d:.2%} of pixels differ", f"<= {SCALE_NOISE:.0%}" if robust and t <= SHIFT_REQUIRED else "-",
                      within if robust and t <= SHIFT_REQUIRED else None)  # fmt: skip
        held = [t for i, t in enumerate(SHIFTS) if all(within_all[: i + 1])]
        envelope = f"within noise up to shift {held[-1]:g}" if held else f"beyond noise from shift {SHIFTS[0]:g}"
        yield Row("4 precision envelope", label, envelope, "-", None)


# ---- 5. light extremes ---------------------------------------------------------------------------


def _boundary_band(factor: F64) -> npt.NDArray[np.bool_]:
    """Pixels within one pixel of a change in the reference's factor (the shadow edge)."""
    band = np.zeros(factor.shape, dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            shifted = np.roll(np.roll(factor, dy, axis=0), dx, axis=1)
            band |= shifted != factor
    return band


def case_light(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    base = thesis_scene(1)
    w, h = sizes.light
    spp = 4
    c = np.asarray(base.light.center)
    box0 = base.triangles()[12:24].astype(np.float64).reshape(-1, 3)
    box_center = 0.5 * (box0.min(axis=0) + box0.max(axis=0))
    cases = {
        "touching the floor (centre height = radius)": Light((c[0], base.light.radius, c[2]), base.light.radius),
        "floor inside the light (radius 1, centre height 0.2)": Light((c[0], 0.2, c[2]), 1.0),
        "radius 0 (a point)": Light(base.light.center, 0.0),
        "radius 1e-6 of its distance": Light(base.light.center, 1e-6 * float(np.linalg.norm(c - base.camera.target))),
        "inside a box": Light((float(box_center[0]), float(box_center[1]), float(box_center[2])), 1e-3),
    }  # fmt: skip
    for what, light in cases.items():
        scene = replace(base, light=light)
        upload(r, scene)
        cfg = frame_config(scene, w, h, spp=spp, accel="bvh", intersect="watertight", origin="ulp")
        frame = _render(r, cfg)
        sane = _sane(frame, spp)
        yield Row("5 light extremes", what, "finite, in [0, 1], k/spp" if sane else "NaN/Inf or out of range",
                  "sane", sane)  # fmt: skip
        for denoise in DENOISERS:
            # The denoised factor stays finite and in [0, 1] on these inputs; the frame's raw estimate
            # is the plain frame's, bit for bit; a point light's shadow is left as it is.
            denoised, raw = _denoised(r, cfg, denoise)
            same_raw = bool(np.array_equal(raw, frame.shadow))
            hard = light.radius > 0 or bool(np.array_equal(denoised, raw))
            ok = _in_unit_range(denoised) and same_raw and hard
            measured = (
                ("finite, in [0, 1]" if _in_unit_range(denoised) else "NaN/Inf or out of range")
                + ("" if same_raw else "; raw estimate changed")
                + ("" if hard else "; a point light's shadow changed")
            )
            yield Row("5 light extremes", f"{what}, denoised ({denoise})", measured,
                      "sane" + ("; unchanged" if light.radius == 0 else ""), ok)  # fmt: skip
        surface = frame.position[..., 3] != 0
        if what == "inside a box":
            blocked = float((frame.shadow[surface] == 1.0).mean())
            yield Row("5 light extremes", "inside a box: every segment crosses the closed box",
                      f"{blocked:.4%} of surface pixels fully shadowed", "100%", blocked == 1.0)  # fmt: skip
        for shadows in MAP_TECHNIQUES:
            mapped = _render(r, replace(cfg, shadows=shadows)).shadow
            finite = bool(np.isfinite(mapped).all() and ((mapped >= 0) & (mapped <= 1)).all())
            yield Row("5 light extremes", f"{shadows}, {what}", "finite, in [0, 1]" if finite else "NaN/Inf or out of "
                      "range", "sane", finite)  # fmt: skip
            if what == "inside a box":
                blocked = float((mapped[surface] == 1.0).mean())
                yield Row("5 light extremes", f"{shadows}, inside a box: the map sees the box all round",
                          f"{blocked:.4%} of surface pixels fully shadowed", "100%", blocked == 1.0)  # fmt: skip
        if what == "radius 1e-6 of its distance":
            point = ref.shadow_factor_reference(
                scene.triangles(), frame.position, frame.normal, spp=1, seed=cfg.seed, center=_f32(light.center),
                radius=0.0, offset=float(np.float32(cfg.shadow_offset)), origin=cfg.origin,
                max_coordinate=scene.max_coordinate(),
            )  # fmt: skip
            off = surface & (frame.shadow != point) & ~_boundary_band(point)
            yield Row("5 light extremes", "tiny light vs the point light's shadow (float64)",
                      f"{int(off.sum())} pixels differ farther than 1 pixel from its edge", "0",
                      int(off.sum()) == 0)  # fmt: skip


# ---- 6. degenerate and hostile geometry ----------------------------------------------------------


def _with_extra(scene: Scene, extra: F64, name: str) -> Scene:
    """The scene plus triangles (T, 3, 3) as one more object."""
    v = np.concatenate([scene.vertices.astype(np.float64), extra.reshape(-1, 3)])
    f = np.concatenate([scene.faces, len(scene.vertices) + np.arange(extra.shape[0] * 3).reshape(-1, 3)])
    ranges = np.concatenate([scene.object_ranges, [[scene.triangle_count, extra.shape[0]]]]).astype(np.uint32)
    albedo = np.concatenate([scene.albedo, np.full((extra.shape[0], 3), 0.5)]).astype(np.float32)
    return replace(scene, name=name, vertices=v.astype(np.float32), faces=f.astype(np.int32), albedo=albedo,
                   object_ranges=ranges, closed=False)  # fmt: skip


def case_degenerate(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    base = thesis_scene(1)
    w, h = sizes.light
    spp = 3
    tris = base.triangles().astype(np.float64)
    zero_area = np.array([[[0.0, 1.0, -2.0], [1.0, 2.0, -2.0], [2.0, 3.0, -2.0]],  # collinear
                          [[0.5, 1.0, -3.0], [0.5, 1.0, -3.0], [1.0, 1.5, -3.0]],  # a repeated corner
                          [[0.2, 0.7, -1.0]] * 3])  # fmt: skip  # a point
    hostile = {
        "zero-area triangles": zero_area,
        "duplicate triangles (every box face twice)": tris[12:],
        "1e-30 coordinates (a tiny triangle on the floor)": np.array([[[0.0, 1e-30, 0.0], [1e-30, 1e-30, 0.0],
                                                                       [0.0, 1e-30, 1e-30]]]),
    }  # fmt: skip
    for accel in ("none", "bvh"):
        cfg = frame_config(base, w, h, spp=spp, accel=accel, skips=(), intersect="watertight", origin="ulp")
        upload(r, base)
        clean = _render(r, cfg)
        for what, extra in hostile.items():
            upload(r, _with_extra(base, extra, what))
            frame = _render(r, cfg)  # the clean scene's camera, light and offsets
            d = int((frame.shadow != clean.shadow).sum())
            yield Row("6 degenerate geometry", f"{what}, {accel}", f"{d} pixels differ from the clean scene", "0",
                      d == 0 and _sane(frame, spp))  # fmt: skip
    huge = np.array([[[1e30, 1e30, 1e30], [-1e30, 1e30, 1e30], [1e30, -1e30, 1e30]]])
    what = "1e30 coordinates (a huge triangle far outside the room)"
    upload(r, _with_extra(base, huge, what))
    frame = _render(r, frame_config(base, w, h, spp=spp, accel="bvh", skips=(), intersect="watertight", origin="ulp"))
    yield Row("6 degenerate geometry", what, "finite, in [0, 1], k/spp" if _sane(frame, spp) else "insane", "sane",
              _sane(frame, spp))  # fmt: skip
    one = _scene("one-triangle", [(np.array([[-1.0, 0, -1], [1.0, 0, -1], [0, 1.0, -1]]), np.array([[0, 1, 2]]))],
                 Camera((0, 0.5, 2), (0, 0.5, -1), (0, 1, 0), 60.0), Light((0, 2.0, 1.0), 0.2))  # fmt: skip
    upload(r, one)
    frame = _render(r, frame_config(one, w, h, spp=spp, accel="bvh", intersect="watertight", origin="ulp"))
    yield Row("6 degenerate geometry", "a mesh of one triangle", "finite, in [0, 1], k/spp" if _sane(frame, spp)
              else "insane", "sane", _sane(frame, spp) and bool((frame.position[..., 3] != 0).any()))  # fmt: skip
    # Non-finite corners are rejected at load, naming the first bad triangle: a NaN corner has no
    # place in space, so dropping it would silently change the mesh (and its closedness, part of the
    # converged reference's cache key), and keeping it would poison the BVH boxes and the scene's extent.
    bad = base.triangles().copy()
    bad[5, 1, 2] = np.nan
    bad[9, 0, 0] = np.inf
    try:
        r.set_scene(bad, base.face_normals(), base.albedo, base.object_spheres(), base.object_ranges)
        message = "accepted"
    except NativeError as e:
        message = str(e) if e.status == HVK_ERROR_INVALID_ARGUMENT else f"status {e.status}: {e}"
    yield Row("6 degenerate geometry", "NaN and Inf corners (triangles 5, 9) at set_scene", message,
              "rejected naming triangle 5", "triangle 5" in message)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "nan.obj"
        path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 nan\nf 1 2 3\nf 1 2 4\n")
        try:
            mesh_scene(path)
            message = "accepted"
        except SceneError as e:
            message = str(e)
    yield Row("6 degenerate geometry", "NaN vertex in an OBJ file (triangle 1)", message,
              "rejected naming triangle 1", "triangle 1" in message)  # fmt: skip


# ---- 7. resolution and sample extremes -----------------------------------------------------------


def case_resolution(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    scene = thesis_scene(1)
    upload(r, scene)
    limit = r.device.max_image_dimension_2d
    long_side = min(sizes.long_side, limit)
    for w, h in ((1, 1), (1, long_side), (long_side, 1)):
        frame = _render(r, frame_config(scene, w, h, spp=2, accel="bvh", intersect="watertight", origin="ulp"))
        sane = _sane(frame, 2) and frame.shadow.shape == (h, w)
        yield Row("7 resolution", f"{w}x{h}", "rendered, sane" if sane else "insane", "sane", sane)
    for w, h in ((limit + 1, 1), (limit, limit)):
        cfg = frame_config(scene, w, h, spp=1, accel="bvh", intersect="watertight", origin="ulp")
        try:  # the library's own check, made before it allocates anything
            r.check(cfg)
            expect = False
        except NativeError as e:
            expect = e.status == HVK_ERROR_UNSUPPORTED
        before = r.scene_stats().device_bytes
        try:
            r.configure(cfg)
            message, refused = "configured", False
        except NativeError as e:
            message, refused = str(e), e.status == HVK_ERROR_UNSUPPORTED
        untouched = r.scene_stats().device_bytes <= before  # a refusal leaves nothing allocated
        heap = r.device.device_local_heap_bytes
        yield Row("7 resolution", f"{w}x{h} (device max {limit}, heap {heap >> 20} MiB)", message,
                  "refused before allocation" if expect else "-",
                  (refused and untouched) if expect or w > limit else None)  # fmt: skip
    sw, sh = 16, 12
    for spp in (1, 1024):
        cfg = frame_config(scene, sw, sh, spp=spp, accel="none", intersect="watertight", origin="ulp")
        frame = _render(r, cfg)
        want = ref.shadow_factor_reference(
            scene.triangles(), frame.position, frame.normal, spp=spp, seed=cfg.seed, center=_f32(cfg.light_center),
            radius=float(np.float32(cfg.light_radius)), offset=float(np.float32(cfg.shadow_offset)), origin=cfg.origin,
            max_coordinate=scene.max_coordinate(),
        )  # fmt: skip
        d = int((frame.shadow != np.rint(want * spp).astype(np.float32) / np.float32(spp)).sum())
        yield Row("7 samples", f"spp {spp}, {sw}x{sh}, none", f"{d} pixels differ from the float64 reference", "0",
                  d == 0 and _sane(frame, spp))  # fmt: skip


# ---- 8. determinism ------------------------------------------------------------------------------


def _render_in_subprocess(tmp: Path, threads: int, sizes: Sizes) -> F32:
    """A fresh process (lavapipe reads LP_NUM_THREADS at device creation) renders through the CLI."""
    out = tmp / f"shadow-{threads}.npy"
    w, h = sizes.determinism
    package_root = str(Path(__file__).resolve().parent.parent)
    env = {**os.environ, "LP_NUM_THREADS": str(threads),
           "PYTHONPATH": os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")]))}  # fmt: skip
    command = [sys.executable, "-m", "hybrid_vk.cli", "render", "--res", f"{w}x{h}", "--step", "3", "--accel", "bvh",
               "--scene-seed", "5", "--seed", "5", "--intersect", "watertight", "--origin", "ulp",
               "--shadow-out", str(out)]  # fmt: skip
    # cwd: the scratch folder, so `-m` finds this package where it was imported from, never a
    # source tree that happens to be the working directory.
    p = subprocess.run(command, cwd=tmp, env=env, capture_output=True, text=True, check=False, timeout=300)
    if p.returncode != 0:
        raise RuntimeError(f"render with LP_NUM_THREADS={threads} failed: {p.stderr.strip().splitlines()[-1:]}")
    image: F32 = np.load(out)
    return image


def case_determinism(r: Renderer, sizes: Sizes) -> Iterator[Row]:
    scene = thesis_scene(3, seed=5)
    upload(r, scene)
    cfg = frame_config(scene, *sizes.determinism, accel="bvh", seed=5, intersect="watertight", origin="ulp")
    first, second = _render(r, cfg), _render(r, cfg)
    same = np.array_equal(first.shadow, second.shadow) and np.array_equal(first.position, second.position)
    yield Row("8 determinism", "same seed, two runs in one process", "bit-identical" if same else "differ",
              "bit-identical", same)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        images = {t: _render_in_subprocess(Path(tmp), t, sizes) for t in (1, 2, 4)}
    same = all(np.array_equal(images[1], images[t]) for t in (2, 4)) and np.array_equal(images[1], first.shadow)
    yield Row("8 determinism", "LP_NUM_THREADS 1, 2, 4 (fresh processes) and this process",
              "bit-identical" if same else "differ", "bit-identical", same)  # fmt: skip


CASES: dict[str, Callable[[Renderer, Sizes], Iterator[Row]]] = {
    "certainly-lit": case_certainly_lit,
    "leaks": case_leaks,
    "contact": case_contact,
    "scale": case_scale,
    "scale-denoised": case_scale_denoised,
    "light": case_light,
    "degenerate": case_degenerate,
    "resolution": case_resolution,
    "determinism": case_determinism,
}


def run_suite(
    r: Renderer, sizes: Sizes, *, on_row: Callable[[Row], None] | None = None, cases: Sequence[str] | None = None
) -> list[Row]:
    """Every case's rows, in CASES order (`cases`: only those, by name)."""
    rows: list[Row] = []
    for name, case in CASES.items():
        if cases is not None and name not in cases:
            continue
        for row in case(r, sizes):
            rows.append(row)
            if on_row:
                on_row(row)
    return rows


def format_row(row: Row) -> str:
    d = row.as_dict()
    return f"{d['case']:<22} | {d['parameters']:<72} | {d['measured']:<44} | {d['threshold']:<26} | {d['passed']}"
