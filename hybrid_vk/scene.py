"""Scenes as numpy arrays: the thesis room with its boxes, or a user's mesh placed in the room.

A scene is triangles (vertices + faces), an albedo per face, and objects: contiguous face ranges,
each with a bounding sphere (the thesis's per-object cull). Object 0 is always the room. A user's
mesh is placed in the same room by mesh.py.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .geometry import CUBE_CORNERS, CUBE_FACES, random_rotations

MAX_STEP = 11  # 24 * 3^10 = 1.4 M box triangles; beyond that the triangle buffer outgrows lavapipe

# Room: an axis-aligned box seen from inside. Boxes float in a region in front of the camera,
# below the light, so every step's boxes stay in view and cast shadows on floor and each other.
ROOM_MIN = np.array([-4.0, 0.0, -6.0])
ROOM_MAX = np.array([4.0, 5.0, 2.0])
REGION_MIN = np.array([-2.6, 0.05, -5.2])
REGION_MAX = np.array([2.6, 2.25, -0.8])
CAMERA_EYE = (0.0, 2.6, 1.6)
CAMERA_TARGET = (0.0, 1.1, -3.0)
CAMERA_UP = (0.0, 1.0, 0.0)
CAMERA_FOV_Y_DEG = 60.0
LIGHT_CENTER = (0.8, 4.2, -2.0)
LIGHT_RADIUS = 0.35


# Room wall colours in CUBE_FACES order, two triangles a wall: back, front, left, right, floor, ceiling.
WALL_ALBEDO = np.repeat(
    np.array(
        [[0.75, 0.75, 0.72], [0.75, 0.75, 0.72], [0.72, 0.25, 0.22], [0.25, 0.62, 0.30], [0.80, 0.78, 0.74],
         [0.85, 0.85, 0.85]]
    ),
    2,
    axis=0,
)  # fmt: skip


class SceneError(ValueError):
    """Invalid scene input: the message is one line that names the problem."""


@dataclass(frozen=True)
class Camera:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_y_deg: float


@dataclass(frozen=True)
class Light:
    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Scene:
    name: str
    vertices: npt.NDArray[np.float32]  # (N, 3)
    faces: npt.NDArray[np.int32]  # (M, 3)
    albedo: npt.NDArray[np.float32]  # (M, 3) per face
    object_ranges: npt.NDArray[np.uint32]  # (K, 2): first face, face count; contiguous, covering all
    camera: Camera
    light: Light
    # The first so many triangles (object 0) are the room: a convex enclosure around camera and
    # light, which shadow rays may skip (the native side checks convexity and containment).
    enclosure_triangles: int = 0
    # The seed that placed the boxes (thesis scenes), or None (a user's mesh is placed deterministically).
    placement_seed: int | None = None
    # Every mesh in the scene closed (watertight)? Part of the converged reference's cache key; no
    # skip depends on it (shadow.comp's behind-the-receiver rule makes the horizon skip exact for
    # open meshes too).
    closed: bool = False

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    def triangles(self) -> npt.NDArray[np.float32]:
        """(M, 3, 3) corner positions."""
        return self.vertices[self.faces]

    def face_normals(self) -> npt.NDArray[np.float32]:
        """Unit geometric normals from the winding, computed in float64; zero-area faces get 0."""
        t = self.triangles().astype(np.float64)
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0).astype(np.float32)

    def object_spheres(self) -> npt.NDArray[np.float32]:
        """(K, 4) bounding spheres (box centre, farthest corner), radii rounded up to float32."""
        corners = self.triangles().astype(np.float64)  # (M, 3, 3)
        firsts = self.object_ranges[:, 0].astype(np.int64)
        lo = np.minimum.reduceat(corners.min(axis=1), firsts, axis=0)
        hi = np.maximum.reduceat(corners.max(axis=1), firsts, axis=0)
        # The centre is rounded to float32 first and the radius measured from the rounded centre,
        # so the sphere the device sees really contains every corner.
        centre = (0.5 * (lo + hi)).astype(np.float32).astype(np.float64)
        owner = np.repeat(np.arange(len(firsts)), self.object_ranges[:, 1].astype(np.int64))
        dist2 = ((corners - centre[owner][:, None, :]) ** 2).sum(axis=2).max(axis=1)
        radius = np.sqrt(np.maximum.reduceat(dist2, firsts))
        spheres = np.empty((len(firsts), 4), dtype=np.float32)
        spheres[:, :3] = centre
        spheres[:, 3] = np.nextafter(radius.astype(np.float32), np.float32(np.inf))
        return spheres

    def extent(self) -> float:
        """Diagonal of the scene's bounding box (sets near/far planes and the ray offset)."""
        return float(np.linalg.norm(self.vertices.max(axis=0).astype(np.float64) - self.vertices.min(axis=0)))

    def max_coordinate(self) -> float:
        """Largest |coordinate| of any triangle corner: the scale of the ulp origin rule's
        near-zero fallback (the native side derives the same from the uploaded triangles)."""
        return float(np.abs(self.triangles()).max())

    def digest(self) -> str:
        h = hashlib.sha256()
        for a in (self.vertices, self.faces, self.albedo, self.object_ranges):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((self.camera, self.light)).encode())
        return h.hexdigest()[:16]


def room() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int32]]:
    corners = ROOM_MIN + CUBE_CORNERS * (ROOM_MAX - ROOM_MIN)
    return corners, CUBE_FACES[:, ::-1].copy()  # wound inward: the room is seen from inside


def box_count(step: int) -> int:
    return int(2 * 3 ** (step - 1))


def thesis_scene(step: int, seed: int = 1) -> Scene:
    """The thesis room with 2*3^(step-1) boxes (24*3^(step-1) triangles) plus the room's 12, placed
    by `seed` (the CLI's --scene-seed; 1 is every committed run's).

    Boxes occupy distinct cells of a grid over the box region, each randomly rotated and sized to
    fit inside its cell's inscribed sphere, so they never overlap and all stay in the region.
    """
    if not 1 <= step <= MAX_STEP:
        raise SceneError(f"step must be in 1..{MAX_STEP}, got {step}")
    n = box_count(step)
    rng = np.random.default_rng([seed, step])
    size = REGION_MAX - REGION_MIN
    cell = float((np.prod(size) / n) ** (1.0 / 3.0))
    dims = np.maximum(1, np.floor(size / cell)).astype(np.int64)
    while int(np.prod(dims)) < n:  # grow the tightest axis until there are enough cells
        dims[np.argmax(size / dims)] += 1
    cell_size = size / dims
    chosen = rng.choice(int(np.prod(dims)), size=n, replace=False)
    idx = np.stack(np.unravel_index(chosen, tuple(dims)), axis=-1)
    centres = REGION_MIN + (idx + 0.5) * cell_size
    inscribed = 0.5 * float(cell_size.min())
    half = inscribed * rng.uniform(0.45, 0.55, size=n) / np.sqrt(3.0)  # circumradius half*sqrt3
    slack = inscribed - half * np.sqrt(3.0)
    centres += rng.uniform(-1.0, 1.0, size=(n, 3)) * (slack[:, None] / np.sqrt(3.0))
    local = (CUBE_CORNERS - 0.5) * 2.0  # corners of [-1, 1]^3
    rot = random_rotations(rng, n)
    box_vertices = centres[:, None, :] + half[:, None, None] * np.einsum("nij,cj->nci", rot, local)

    room_vertices, room_faces = room()
    box_faces = (CUBE_FACES[None, :, :] + 8 * np.arange(n)[:, None, None] + 8).reshape(-1, 3)
    vertices = np.concatenate([room_vertices, box_vertices.reshape(-1, 3)]).astype(np.float32)
    faces = np.concatenate([room_faces, box_faces]).astype(np.int32)
    hues = rng.uniform(0.0, 1.0, size=n)
    box_albedo = np.repeat(_hue_to_rgb(hues), 12, axis=0)
    albedo = np.concatenate([WALL_ALBEDO, box_albedo]).astype(np.float32)
    ranges = np.concatenate([[[0, 12]], np.stack([12 + 12 * np.arange(n), np.full(n, 12)], axis=-1)])
    return Scene(
        name=f"thesis-step{step}",
        vertices=vertices,
        faces=faces,
        albedo=albedo,
        object_ranges=ranges.astype(np.uint32),
        camera=Camera(CAMERA_EYE, CAMERA_TARGET, CAMERA_UP, CAMERA_FOV_Y_DEG),
        light=Light(LIGHT_CENTER, LIGHT_RADIUS),
        enclosure_triangles=12,
        placement_seed=seed,
        closed=True,  # closed boxes in a closed room
    )


def _hue_to_rgb(h: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    k = (np.array([5.0, 3.0, 1.0])[None, :] + 6.0 * h[:, None]) % 6.0
    rgb = 1.0 - np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)  # hsv with s = 1, v = 1
    return np.asarray(0.25 + 0.6 * rgb, dtype=np.float64)
