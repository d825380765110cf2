"""Scenes as numpy arrays: the thesis room with its boxes, or a user's mesh placed in the room.

A scene is triangles (vertices + faces), an albedo per face, and objects: contiguous face ranges,
each with a bounding sphere (the thesis's per-object cull). Object 0 is always the room.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import numpy as np
import numpy.typing as npt

from .native import FrameConfig, Renderer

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

# Faces of a unit cube on corners 0..7 (bit 0 = x, bit 1 = y, bit 2 = z), wound outward.
_CUBE_FACES = np.array(
    [
        [0, 2, 3], [0, 3, 1],  # -z
        [4, 5, 7], [4, 7, 6],  # +z
        [0, 4, 6], [0, 6, 2],  # -x
        [1, 3, 7], [1, 7, 5],  # +x
        [0, 1, 5], [0, 5, 4],  # -y
        [2, 6, 7], [2, 7, 3],  # +y
    ],
    dtype=np.int32,
)  # fmt: skip
_CUBE_CORNERS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.float64)

# Room wall colours in _CUBE_FACES order, two triangles a wall: back, front, left, right, floor, ceiling.
_WALL_ALBEDO = np.repeat(
    np.array(
        [[0.75, 0.75, 0.72], [0.75, 0.75, 0.72], [0.72, 0.25, 0.22], [0.25, 0.62, 0.30], [0.80, 0.78, 0.74],
         [0.85, 0.85, 0.85]]
    ),
    2,
    axis=0,
)  # fmt: skip

MESH_OBJECT_TRIANGLES = 64  # a user mesh is cut into objects of this many faces, by Morton order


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
    # Every mesh in the scene closed (watertight)? Recorded for the converged reference's cache key;
    # the horizon skip no longer depends on it (shadow.comp's behind-the-receiver rule).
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


def _room() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int32]]:
    corners = ROOM_MIN + _CUBE_CORNERS * (ROOM_MAX - ROOM_MIN)
    return corners, _CUBE_FACES[:, ::-1].copy()  # wound inward: the room is seen from inside


def _random_rotations(rng: np.random.Generator, n: int) -> npt.NDArray[np.float64]:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def box_count(step: int) -> int:
    return int(2 * 3 ** (step - 1))


def thesis_scene(step: int, seed: int = 1) -> Scene:
    """The thesis room with 2*3^(step-1) boxes (24*3^(step-1) triangles) plus the room's 12.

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
    local = (_CUBE_CORNERS - 0.5) * 2.0  # corners of [-1, 1]^3
    rot = _random_rotations(rng, n)
    box_vertices = centres[:, None, :] + half[:, None, None] * np.einsum("nij,cj->nci", rot, local)

    room_vertices, room_faces = _room()
    box_faces = (_CUBE_FACES[None, :, :] + 8 * np.arange(n)[:, None, None] + 8).reshape(-1, 3)
    vertices = np.concatenate([room_vertices, box_vertices.reshape(-1, 3)]).astype(np.float32)
    faces = np.concatenate([room_faces, box_faces]).astype(np.int32)
    hues = rng.uniform(0.0, 1.0, size=n)
    box_albedo = np.repeat(_hue_to_rgb(hues), 12, axis=0)
    albedo = np.concatenate([_WALL_ALBEDO, box_albedo]).astype(np.float32)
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
        closed=True,  # closed boxes in a closed room
    )


def _hue_to_rgb(h: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    k = (np.array([5.0, 3.0, 1.0])[None, :] + 6.0 * h[:, None]) % 6.0
    rgb = 1.0 - np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)  # hsv with s = 1, v = 1
    return 0.25 + 0.6 * rgb


def _morton_order(points: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    q = ((points - lo) / np.where(hi > lo, hi - lo, 1.0) * 1023).astype(np.uint64)
    code = np.zeros(len(points), dtype=np.uint64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


def mesh_scene(path: str | os.PathLike[str]) -> Scene:
    """A user's mesh (OBJ, PLY, STL, GLB, ... via trimesh), scaled into the box region of the room."""
    import trimesh  # imported here: only mesh scenes need it

    p = Path(path)
    if p.is_dir():
        raise SceneError(f"mesh {p} is a folder, not a file")
    if not p.is_file():
        raise SceneError(f"mesh file not found: {p}")
    try:
        loaded = trimesh.load(str(p), force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for corrupt files
        detail = str(e).splitlines()[0] if str(e) else ""
        raise SceneError(f"cannot read mesh {p.name}: {type(e).__name__}: {detail}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise SceneError(f"mesh {p.name} holds no triangles")
    return _place(*_checked_mesh(loaded.vertices, loaded.faces, p.name), name=p.stem)


def _checked_mesh(vertices: object, faces: object, label: str) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Vertices (N, 3) finite and faces (M >= 1, 3) of integers in 0..N-1, or a SceneError naming the fault."""
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or not np.issubdtype(v.dtype, np.number):
        raise SceneError(f"mesh {label}: vertices must be an (N, 3) array of numbers, got {v.dtype} {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not (np.issubdtype(f.dtype, np.integer) or f.size == 0):
        raise SceneError(f"mesh {label}: faces must be an (M, 3) array of integers, got {f.dtype} {f.shape}")
    if len(f) == 0 or len(v) == 0:
        raise SceneError(f"mesh {label} is empty (no faces)")
    if f.min() < 0 or f.max() >= len(v):
        bad = int(np.argmax(((f < 0) | (f >= len(v))).any(axis=1)))
        raise SceneError(f"mesh {label}: triangle {bad} indexes a vertex outside 0..{len(v) - 1}: {f[bad].tolist()}")
    v = v.astype(np.float64)
    bad_tri = ~np.isfinite(v[f]).all(axis=(1, 2))
    if bad_tri.any():
        raise SceneError(f"mesh {label}: triangle {int(np.argmax(bad_tri))} has a non-finite vertex")
    return v, f.astype(np.int64)


def place_mesh(v: npt.ArrayLike, f: npt.ArrayLike, name: str = "mesh") -> Scene:
    """Scales and centres a mesh into the box region and cuts it into objects for the sphere cull."""
    return _place(*_checked_mesh(v, f, name), name=name)


def _place(v: npt.NDArray[np.float64], f: npt.NDArray[np.int64], name: str) -> Scene:
    import trimesh  # only mesh scenes need it

    lo, hi = v.min(axis=0), v.max(axis=0)
    region = REGION_MAX - REGION_MIN
    centre = 0.5 * (REGION_MIN + REGION_MAX)
    with np.errstate(over="ignore", invalid="ignore"):  # near float64's limit: refused just below
        span = float((hi - lo).max())
        scale = float(region.min()) / span if span > 0 else 1.0
        placed = (v - 0.5 * (lo + hi)) * scale + centre
    if not np.isfinite(placed.astype(np.float32)).all():
        raise SceneError(f"mesh {name}: coordinates up to {np.abs(v).max():g} are too large to scale into the room")
    order = _morton_order(placed[f].mean(axis=1))
    f = f[order]
    m = len(f)
    firsts = np.arange(0, m, MESH_OBJECT_TRIANGLES)
    counts = np.minimum(MESH_OBJECT_TRIANGLES, m - firsts)
    room_vertices, room_faces = _room()
    vertices = np.concatenate([room_vertices, placed]).astype(np.float32)
    faces = np.concatenate([room_faces, f + 8]).astype(np.int32)
    albedo = np.concatenate([_WALL_ALBEDO, np.tile([[0.8, 0.7, 0.45]], (m, 1))]).astype(np.float32)
    ranges = np.concatenate([[[0, 12]], np.stack([12 + firsts, counts], axis=-1)]).astype(np.uint32)
    return Scene(
        name=name,
        vertices=vertices,
        faces=faces,
        albedo=albedo,
        object_ranges=ranges,
        camera=Camera(CAMERA_EYE, CAMERA_TARGET, CAMERA_UP, CAMERA_FOV_Y_DEG),
        light=Light(LIGHT_CENTER, LIGHT_RADIUS),
        enclosure_triangles=12,
        closed=bool(trimesh.Trimesh(vertices=v, faces=f, process=False).is_watertight),
    )


# Skips on by default per mode: none and spheres are the thesis's baselines and run as it did.
# bvh skips the enclosure (0.33x, 0.72x, 0.92x the shadow pass at steps 1, 5, 10) but not the horizon
# pixels: exact, yet 1.01-1.04x slower on lavapipe since rays behind the receiver are answered
# without tracing anyway, and a SIMD group waits for its slowest lane (results/skips.csv); nor the
# certainly-lit pixels: exact too, but 1.46-1.57x slower at steps 5 and 10, spp 3, paying only at
# step 1 (0.80x) and spp 64 (0.89x at step 5) (results/skip-lit.csv).
DEFAULT_SKIPS: dict[str, tuple[str, ...]] = {"none": (), "spheres": (), "bvh": ("enclosure",)}


def default_skips(accel: str) -> tuple[str, ...]:
    """The mode's default skips. `horizon` is exact for every scene: a light point behind the
    receiver's tangent plane counts as blocked in every pass (shadow.comp), so a light ball wholly
    behind it is factor 1 whether or not rays are cast."""
    return DEFAULT_SKIPS.get(accel, ())


def upload(renderer: Renderer, scene: Scene) -> float:
    """Sends the scene to the device; returns the upload time in ms."""
    return renderer.set_scene(
        scene.triangles(),
        scene.face_normals(),
        scene.albedo,
        scene.object_spheres(),
        scene.object_ranges,
        enclosure_triangles=scene.enclosure_triangles,
    )


def frame_config(
    scene: Scene,
    width: int,
    height: int,
    *,
    spp: int = 3,
    accel: str = "none",
    primary: str = "raster",
    seed: int = 1,
    skips: tuple[str, ...] | None = None,
    sampler: str = "cone",
    intersect: str = "watertight",
    origin: str = "ulp",
    adaptive: int = 0,
) -> FrameConfig:
    extent = scene.extent()
    return FrameConfig(
        width=width,
        height=height,
        spp=spp,
        accel=accel,
        primary=primary,
        seed=seed,
        eye=scene.camera.eye,
        target=scene.camera.target,
        up=scene.camera.up,
        fov_y_deg=scene.camera.fov_y_deg,
        z_near=1e-3 * extent,
        z_far=4.0 * extent,
        light_center=scene.light.center,
        light_radius=scene.light.radius,
        shadow_offset=shadow_offset(scene),
        skips=default_skips(accel) if skips is None else skips,
        sampler=sampler,
        intersect=intersect,
        origin=origin,
        adaptive=adaptive,
    )


def shadow_offset(scene: Scene) -> float:
    """Fixed shadow-ray origin offset along the normal: 1e-4 of the scene's size."""
    return 1e-4 * scene.extent()


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Writes through a temporary file in the same folder, then renames: never a half-written file.
    A Ctrl-C meanwhile takes effect once the file is whole, so no temporary file is left either."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with _ctrl_c_deferred():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
        os.close(fd)
        try:
            write(Path(tmp))
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are ordinary files
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


@contextlib.contextmanager
def _ctrl_c_deferred() -> Iterator[None]:
    """Holds SIGINT back until the block ends, then raises it as the previous handler would."""
    if threading.current_thread() is not threading.main_thread():  # only the main thread may set handlers
        yield
        return
    pending: list[FrameType | None] = []
    previous = signal.signal(signal.SIGINT, lambda _sig, frame: pending.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pending and callable(previous):
        previous(signal.SIGINT, pending[0])
    elif pending:
        signal.raise_signal(signal.SIGINT)  # SIG_DFL or SIG_IGN, as restored


def export_scene(scene: Scene, path: Path) -> None:
    """Writes scene.npz (arrays + camera + light) or scene.obj (geometry only)."""
    if path.suffix == ".npz":

        def write_npz(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez(
                    fh,
                    vertices=scene.vertices,
                    faces=scene.faces,
                    albedo=scene.albedo,
                    object_ranges=scene.object_ranges,
                    camera_eye=np.array(scene.camera.eye, dtype=np.float32),
                    camera_target=np.array(scene.camera.target, dtype=np.float32),
                    camera_up=np.array(scene.camera.up, dtype=np.float32),
                    camera_fov_y_deg=np.float32(scene.camera.fov_y_deg),
                    light_center=np.array(scene.light.center, dtype=np.float32),
                    light_radius=np.float32(scene.light.radius),
                )

        atomic_write(path, write_npz)
    elif path.suffix == ".obj":

        def write_obj(tmp: Path) -> None:
            with open(tmp, "w") as fh:
                fh.write(f"# hybridvk scene {scene.name}: {scene.triangle_count} triangles\n")
                np.savetxt(fh, scene.vertices, fmt="v %.9g %.9g %.9g")
                np.savetxt(fh, scene.faces + 1, fmt="f %d %d %d")

        atomic_write(path, write_obj)
    else:
        raise SceneError(f"export format must be .npz or .obj, got {path.suffix or 'no suffix'}")
