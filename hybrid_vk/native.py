"""ctypes binding of the native host (native/include/hybridvk.h).

The library is found beside this package (``HYBRIDVK_LIB`` overrides); every function gets its
``argtypes``/``restype``; every failing status becomes a :class:`NativeError` carrying the native
message. Arrays cross the boundary as contiguous numpy arrays.
"""

from __future__ import annotations

import ctypes
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from . import heap
from .constants import enum, value

HVK_OK = value("HVK_OK")
HVK_ERROR_VULKAN = value("HVK_ERROR_VULKAN")
HVK_ERROR_INVALID_ARGUMENT = value("HVK_ERROR_INVALID_ARGUMENT")
HVK_ERROR_OUT_OF_MEMORY = value("HVK_ERROR_OUT_OF_MEMORY")
HVK_ERROR_UNSUPPORTED = value("HVK_ERROR_UNSUPPORTED")

# Every option of the frame the native side enumerates, {name: value} (hvk_constants.h).
ACCEL_MODES = enum("HVK_ACCEL_")
SKIPS = enum("HVK_SKIP_")  # work that provably cannot change the answer (bits)
NODE_FETCH = enum("HVK_FETCH_")  # where --accel bvh reads its nodes, and ray tests their triangles
SAMPLERS = enum("HVK_SAMPLER_")  # where shadow rays end on the light (glsl/common/samplers.glsl)
INTERSECTS = enum("HVK_INTERSECT_")  # ray-triangle test (watertight: + robust boxes)
ORIGINS = enum("HVK_ORIGIN_")  # where shadow rays start
PRIMARY_MODES = enum("HVK_PRIMARY_")
AS_ORDERS = enum("HVK_AS_ORDER_")
# rays, map-hard, map-pcf, map-pcss: how the shadow factor is made (the CLI's spelling, with dashes)
SHADOWS = {name.replace("_", "-"): v for name, v in enum("HVK_SHADOWS_").items()}
MAP_FACES = ("+x", "-x", "+y", "-y", "+z", "-z")  # the cube's layers, bit k of map_faces_skipped
DENOISE_MODES = enum("HVK_DENOISE_")  # a filter of the shadow factor before the composite (none: off)
TRAVERSALS = enum("HVK_TRAVERSAL_")  # how --accel bvh's shadow rays walk the tree: per ray or per bundle
BUNDLE_BOUNDS = enum("HVK_BUNDLE_BOUND_")  # the planes of a bundle's shaft
ANY_HIT_WALKS = enum("HVK_WALK_")  # how --accel bvh's any-hit rays walk the tree: threaded or with a stack
# the raster pass's object order: the scene's, or nearest first
DRAW_ORDERS = {name.replace("_", "-"): v for name, v in enum("HVK_DRAW_ORDER_").items()}
BVH_SAHS = enum("HVK_BVH_SAH_")  # what the BVH builder's SAH weighs a box by: surface area or the light's view
BUNDLE_HISTOGRAM_BINS = value("HVK_BUNDLE_HISTOGRAM_BINS")
MAX_PASSES = value("HVK_MAX_PASSES")
PASS_NAME_BYTES = value("HVK_PASS_NAME_BYTES")
DEVICE_TYPES = {0: "other", 1: "integrated-gpu", 2: "discrete-gpu", 3: "virtual-gpu", 4: "cpu"}


# The shadow map's normal offset in texel footprints (glsl/shadow_map.comp "Bias"): the least that
# leaves a lit floor without acne for all three techniques at light elevations 30..0.1 degrees, level
# and tilted, maps 256..4096 (scripts/measure_shadow_maps.py bias, results/shadow-map-bias.csv:
# map-hard and map-pcss are clean from 0.75, map-pcf from 1.25). Each quarter texel more loses about
# 0.5 % more of a resting box's contact shadow (3.3 % at 1.25).
MAP_BIAS = 1.25


class NativeError(RuntimeError):
    """A native call failed; ``status`` is the HVK_* code, the message names the failing call."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


class _DeviceInfo(ctypes.Structure):
    _fields_ = [
        ("device_name", ctypes.c_char * 256),
        ("driver_name", ctypes.c_char * 256),
        ("driver_info", ctypes.c_char * 256),
        ("api_version", ctypes.c_uint32),
        ("driver_version", ctypes.c_uint32),
        ("vendor_id", ctypes.c_uint32),
        ("device_id", ctypes.c_uint32),
        ("device_type", ctypes.c_uint32),
        ("max_image_dimension_2d", ctypes.c_uint32),
        ("max_storage_buffer_range", ctypes.c_uint32),
        ("max_compute_work_group_invocations", ctypes.c_uint32),
        ("subgroup_size", ctypes.c_uint32),
        ("timestamp_valid_bits", ctypes.c_uint32),
        ("timestamp_period_ns", ctypes.c_float),
        ("max_texel_buffer_elements", ctypes.c_uint32),
        ("loop_iteration_cap", ctypes.c_uint32),
        ("shader_float64", ctypes.c_uint32),
        ("ray_query", ctypes.c_uint32),
        ("subgroup_operations", ctypes.c_uint32),
        ("max_memory_allocation_size", ctypes.c_uint64),
        ("device_local_heap_bytes", ctypes.c_uint64),
        ("max_image_dimension_cube", ctypes.c_uint32),
        ("depth_compare_linear", ctypes.c_uint32),
    ]


class _Config(ctypes.Structure):
    _fields_ = [
        ("width", ctypes.c_uint32),
        ("height", ctypes.c_uint32),
        ("spp", ctypes.c_uint32),
        ("accel", ctypes.c_uint32),
        ("primary", ctypes.c_uint32),
        ("seed", ctypes.c_uint32),
        ("skips", ctypes.c_uint32),
        ("bvh_node_fetch", ctypes.c_uint32),
        ("shadow_group_x", ctypes.c_uint32),
        ("shadow_group_y", ctypes.c_uint32),
        ("sampler", ctypes.c_uint32),
        ("intersect", ctypes.c_uint32),
        ("origin", ctypes.c_uint32),
        ("adaptive", ctypes.c_uint32),
        ("sample_lanes", ctypes.c_uint32),
        ("triangle_fetch", ctypes.c_uint32),
        ("as_order", ctypes.c_uint32),
        ("shadows", ctypes.c_uint32),
        ("map_size", ctypes.c_uint32),
        ("map_taps", ctypes.c_uint32),
        ("denoise", ctypes.c_uint32),
        ("traversal", ctypes.c_uint32),
        ("bundle_capacity", ctypes.c_uint32),
        ("bundle_rows", ctypes.c_uint32),
        ("bundle_bound", ctypes.c_uint32),
        ("any_hit_walk", ctypes.c_uint32),
        ("bvh_sah", ctypes.c_uint32),
        ("draw_order", ctypes.c_uint32),
        ("eye", ctypes.c_float * 3),
        ("target", ctypes.c_float * 3),
        ("up", ctypes.c_float * 3),
        ("fov_y_deg", ctypes.c_float),
        ("z_near", ctypes.c_float),
        ("z_far", ctypes.c_float),
        ("light_center", ctypes.c_float * 3),
        ("light_radius", ctypes.c_float),
        ("shadow_offset", ctypes.c_float),
        ("map_bias", ctypes.c_float),
        ("ambient", ctypes.c_float),
        ("diffuse", ctypes.c_float),
        ("specular", ctypes.c_float),
        ("shininess", ctypes.c_float),
        ("denoise_mu", ctypes.c_float),
    ]


class _SceneStats(ctypes.Structure):
    _fields_ = [
        ("bvh_build_ms", ctypes.c_double),
        ("as_build_ms", ctypes.c_double),
        ("as_bytes", ctypes.c_uint64),
        ("bvh_nodes", ctypes.c_uint32),
        ("bvh_leaves", ctypes.c_uint32),
        ("bvh_depth", ctypes.c_uint32),
        ("enclosure_triangles", ctypes.c_uint32),
        ("bvh_bytes", ctypes.c_uint64),
        ("device_bytes", ctypes.c_uint64),
        ("device_peak_bytes", ctypes.c_uint64),
        ("enclosure_skip_applied", ctypes.c_uint32),
        ("bvh_reused", ctypes.c_uint32),
        ("map_faces_skipped", ctypes.c_uint32),
        ("map_triangles", ctypes.c_uint32),
        ("map_compare_linear", ctypes.c_uint32),
        ("backface_skip_applied", ctypes.c_uint32),
        ("occluded_objects", ctypes.c_uint32),
        ("occluded_skip_applied", ctypes.c_uint32),
        ("light_backface_skip_applied", ctypes.c_uint32),
        ("bvh_light_backfaces", ctypes.c_uint32),
        ("grid_build_ms", ctypes.c_double),
        ("grid_cells", ctypes.c_uint32),
        ("grid_references", ctypes.c_uint32),
        ("grid_bytes", ctypes.c_uint64),
        ("grid_light_backfaces", ctypes.c_uint32),
    ]


class _BvhInfo(ctypes.Structure):
    _fields_ = [
        ("node_count", ctypes.c_uint32),
        ("leaf_count", ctypes.c_uint32),
        ("depth", ctypes.c_uint32),
        ("max_depth", ctypes.c_uint32),
        ("triangle_count", ctypes.c_uint32),
        ("build_ms", ctypes.c_double),
    ]


class _FrameTiming(ctypes.Structure):
    _fields_ = [
        ("pass_ms", ctypes.c_double * MAX_PASSES),
        ("gpu_ms", ctypes.c_double),
        ("wall_ms", ctypes.c_double),
    ]


class _ShadowCounts(ctypes.Structure):
    _fields_ = [
        ("triangle_tests", ctypes.c_uint64),
        ("shadow_rays", ctypes.c_uint64),
        ("rays_cast", ctypes.c_uint64),
        ("truncated_pixels", ctypes.c_uint64),
        ("box_tests", ctypes.c_uint64),
        ("walks", ctypes.c_uint64),
        ("overflowed_walks", ctypes.c_uint64),
        ("bundle_pixels", ctypes.c_uint64),
        ("fallback_pixels", ctypes.c_uint64),
        ("shaft_box_tests", ctypes.c_uint64),
        ("candidates", ctypes.c_uint64),
        ("candidate_histogram", ctypes.c_uint64 * BUNDLE_HISTOGRAM_BINS),
        ("walk_box_tests", ctypes.c_uint64),
        ("walk_slots", ctypes.c_uint64),
    ]


class _Abi(ctypes.Structure):
    _fields_ = [
        ("version", ctypes.c_uint32),
        ("device_info_bytes", ctypes.c_uint32),
        ("config_bytes", ctypes.c_uint32),
        ("scene_stats_bytes", ctypes.c_uint32),
        ("bvh_info_bytes", ctypes.c_uint32),
        ("frame_timing_bytes", ctypes.c_uint32),
        ("shadow_counts_bytes", ctypes.c_uint32),
    ]


# The library's structs against these mirrors, checked once at load: a stale library would
# otherwise misread them silently.
_MIRRORS = {"device_info": _DeviceInfo, "config": _Config, "scene_stats": _SceneStats, "bvh_info": _BvhInfo,
            "frame_timing": _FrameTiming, "shadow_counts": _ShadowCounts}  # fmt: skip


@dataclass(frozen=True)
class DeviceInfo:
    index: int
    name: str
    driver_name: str
    driver_info: str
    api_version: str
    device_type: str
    max_image_dimension_2d: int
    max_storage_buffer_range: int
    max_compute_work_group_invocations: int
    subgroup_size: int
    timestamp_valid_bits: int
    timestamp_period_ns: float
    loop_iteration_cap: int  # of a Renderer: all loops of an invocation stop after this many (probed; 0: none)
    shader_float64: bool  # listed: supported; of a Renderer: enabled (watertight ties settled in double)
    ray_query: bool  # VK_KHR_ray_query with acceleration structures: listed, supported; of a Renderer, enabled
    subgroup_operations: int  # VkSubgroupFeatureFlags of compute shaders (bundle traversal needs four of them)
    max_memory_allocation_size: int
    device_local_heap_bytes: int
    max_image_dimension_cube: int  # the largest shadow-map face
    depth_compare_linear: bool  # D32 filters linearly: each PCF tap is a 2x2 filtered comparison

    @property
    def driver(self) -> str:
        return f"{self.driver_name} {self.driver_info}".strip()

    @property
    def label(self) -> str:
        """The device and its driver, each said once: "llvmpipe (LLVM 15.0.6, 256 bits), Mesa 25.0.7"
        rather than the name, then the driver name and info that repeat it."""
        info = self.driver_info
        for part in re.findall(r"\([^)]*\)", info):
            if part.strip("()") in self.name:
                info = info.replace(part, "")
        info = " ".join(info.split())
        name_words = self.name.split()
        driver = info if self.driver_name in name_words[:1] else f"{self.driver_name} {info}".strip()
        return f"{self.name}, {driver}" if driver else self.name


@dataclass(frozen=True)
class FrameConfig:
    """One configuration of the frame: resolution, shadow sampling, modes, camera and light."""

    width: int
    height: int
    spp: int
    accel: str
    primary: str
    seed: int
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_y_deg: float
    z_near: float
    z_far: float
    light_center: tuple[float, float, float]
    light_radius: float
    shadow_offset: float
    skips: tuple[str, ...] = ()
    bvh_node_fetch: str = "texel"  # measured faster on lavapipe (docs/decisions.md)
    shadow_group: tuple[int, int] = (0, 0)  # shadow-pass workgroup shape; (0, 0): the native default
    sampler: str = "cone"
    # Robust by default: 0 leaks through edges, no acne at any scale; "mt"/"fixed" are the thesis's
    # rules, kept for comparison (docs/decisions.md, "Watertight intersection").
    intersect: str = "watertight"  # see INTERSECTS
    origin: str = "ulp"  # see ORIGINS
    adaptive: int = 0  # 0: off; else rays cast first, more only where they disagree (must be < spp)
    sample_lanes: bool = False  # a pixel's rays in neighbouring lanes (measured slower: docs/decisions.md)
    triangle_fetch: str = "storage"  # see NODE_FETCH; texel measured slower (docs/decisions.md)
    # AS_ORDERS: the triangles' order for the driver's builder (--accel rayquery); our BVH's leaf order
    # measured 0.74x and 0.72x the Morton order's shadow pass at steps 5 and 7 (docs/decisions.md)
    as_order: str = "leaf"
    shadows: str = "rays"  # see SHADOWS: rays, or a cube shadow map looked up hard, with PCF or with PCSS
    map_size: int = 1024  # texels along a cube face (256..4096)
    map_taps: int = 16  # PCF and blocker-search taps (1..64)
    map_bias: float = MAP_BIAS  # lookups start this many texel footprints off the surface along n
    denoise: str = "none"  # see DENOISE_MODES: a denoise pass between shadow and composite
    denoise_mu: float = 2.0  # the denoiser's strength (> 0): larger is narrower (less bias, more noise)
    traversal: str = "ray"  # see TRAVERSALS (--accel bvh only)
    bundle_capacity: int = 0  # bundle traversal: candidate leaves before a bundle falls back; 0: the native default
    bundle_rows: int = 0  # bundle traversal: pixels a lane shades down its column; 0: the default (8; 4 from spp 8)
    bundle_bound: str = "frustum"  # see BUNDLE_BOUNDS
    any_hit_walk: str = "threaded"  # see ANY_HIT_WALKS; measured faster (docs/decisions.md)
    bvh_sah: str = "light"  # see BVH_SAHS; measured faster (docs/decisions.md)
    draw_order: str = "near-first"  # see DRAW_ORDERS; measured faster (docs/decisions.md)
    ambient: float = 0.15
    diffuse: float = 0.75
    specular: float = 0.25
    shininess: float = 32.0


_F32P = ctypes.POINTER(ctypes.c_float)
_U32P = ctypes.POINTER(ctypes.c_uint32)
_U64P = ctypes.POINTER(ctypes.c_uint64)
_F64P = ctypes.POINTER(ctypes.c_double)


def library_path() -> Path:
    override = os.environ.get("HYBRIDVK_LIB")
    if override:
        return Path(override)
    return Path(__file__).with_name("libhybridvk.so")


_lib: ctypes.CDLL | None = None


def _load() -> ctypes.CDLL:
    global _lib  # noqa: PLW0603 - the loaded library is process-wide by nature, like the loader
    if _lib is not None:
        return _lib
    path = library_path()
    if not path.exists():
        raise NativeError(
            HVK_ERROR_UNSUPPORTED,
            f"native library not found at {path}; build it with `pip install .` (or set HYBRIDVK_LIB)",
        )
    lib = ctypes.CDLL(str(path))
    c_int, c_u32, c_i32, vp = ctypes.c_int, ctypes.c_uint32, ctypes.c_int32, ctypes.c_void_p
    signatures: dict[str, tuple[list[object], object]] = {
        "hvk_last_error": ([], ctypes.c_char_p),
        "hvk_abi_get": ([ctypes.POINTER(_Abi)], None),
        "hvk_check_config": ([vp, ctypes.POINTER(_Config)], c_int),
        "hvk_frame_passes": ([vp, ctypes.c_char_p, c_u32, _U32P], c_int),
        "hvk_list_devices": ([ctypes.POINTER(_DeviceInfo), c_u32, _U32P], c_int),
        "hvk_create": ([c_i32, c_i32, ctypes.POINTER(vp)], c_int),
        "hvk_destroy": ([vp], None),
        "hvk_device_info_get": ([vp, ctypes.POINTER(_DeviceInfo)], c_int),
        "hvk_validation_messages": ([vp, ctypes.c_char_p, ctypes.c_size_t], c_u32),
        "hvk_set_scene": ([vp, _F32P, _F32P, _F32P, c_u32, _F32P, _U32P, c_u32, c_u32, _F64P], c_int),
        "hvk_scene_stats_get": ([vp, ctypes.POINTER(_SceneStats)], c_int),
        "hvk_bvh_build": ([_F32P, c_u32, c_u32, _F32P, _F32P, c_u32, _U32P, ctypes.POINTER(_BvhInfo)], c_int),
        "hvk_bvh_thread": ([_F32P, c_u32, _F32P, _F32P, c_u32, _U32P], c_int),
        "hvk_configure": ([vp, ctypes.POINTER(_Config), _F64P], c_int),
        "hvk_render": ([vp, c_u32, ctypes.POINTER(_FrameTiming)], c_int),
        "hvk_count_tests": ([vp, _U64P, _U64P, _U64P, _U64P], c_int),
        "hvk_count_shadow": ([vp, ctypes.POINTER(_ShadowCounts)], c_int),
        "hvk_read_shadow": ([vp, _F32P], c_int),
        "hvk_read_raw_shadow": ([vp, _F32P], c_int),
        "hvk_read_shadow_aux": ([vp, _F32P], c_int),
        "hvk_read_gbuffer": ([vp, _F32P, _F32P], c_int),
        "hvk_read_shading": ([vp, _F32P, _F32P], c_int),
        "hvk_read_final": ([vp, ctypes.POINTER(ctypes.c_uint8)], c_int),
    }
    try:
        for name, (argtypes, restype) in signatures.items():
            fn = getattr(lib, name)
            fn.argtypes = argtypes
            fn.restype = restype
    except AttributeError as e:
        detail = f"{path} is a stale build ({e}); rebuild with `pip install .`"
        raise NativeError(HVK_ERROR_UNSUPPORTED, detail) from None
    _check_abi(lib, path)
    _lib = lib
    return lib


def _check_abi(lib: ctypes.CDLL, path: Path) -> None:
    abi = _Abi()
    lib.hvk_abi_get(ctypes.byref(abi))
    want = value("HVK_ABI_VERSION")
    if abi.version != want:
        raise NativeError(HVK_ERROR_UNSUPPORTED, f"{path} has ABI version {abi.version}, this package needs {want}; "
                          "rebuild with `pip install .`")  # fmt: skip
    for name, mirror in _MIRRORS.items():
        native = getattr(abi, f"{name}_bytes")
        if native != ctypes.sizeof(mirror):
            raise NativeError(HVK_ERROR_UNSUPPORTED, f"{path}: hvk_{name} is {native} bytes, its mirror in "
                              f"native.py {ctypes.sizeof(mirror)}; rebuild with `pip install .`")  # fmt: skip


def _check(status: int) -> None:
    if status != HVK_OK:
        message = _load().hvk_last_error().decode("utf-8", "replace")
        raise NativeError(status, message or f"native call failed with status {status}")


def _ptr(a: npt.NDArray[np.generic], ctype: type) -> object:
    return a.ctypes.data_as(ctypes.POINTER(ctype))


def _rows(a: npt.ArrayLike, tail: tuple[int, ...], dtype: type[np.generic], what: str) -> npt.NDArray[np.generic]:
    """`a` as a contiguous (n, prod(tail)) array of dtype; a NativeError naming it if its shape is not (n, *tail)."""
    arr = np.asarray(a)
    if arr.shape[1:] != tail or not np.issubdtype(arr.dtype, np.number):
        shape = ", ".join(map(str, tail))
        raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"{what} must be numbers of shape (n, {shape}), got "
                          f"{arr.dtype} {arr.shape}")  # fmt: skip
    return np.ascontiguousarray(arr, dtype=dtype).reshape(len(arr), int(np.prod(tail)))


def _describe(index: int, d: _DeviceInfo) -> DeviceInfo:
    v = d.api_version
    return DeviceInfo(
        index=index,
        name=d.device_name.decode(),
        driver_name=d.driver_name.decode(),
        driver_info=d.driver_info.decode(),
        api_version=f"{v >> 22}.{(v >> 12) & 0x3FF}.{v & 0xFFF}",
        device_type=DEVICE_TYPES.get(d.device_type, "other"),
        max_image_dimension_2d=d.max_image_dimension_2d,
        max_storage_buffer_range=d.max_storage_buffer_range,
        max_compute_work_group_invocations=d.max_compute_work_group_invocations,
        subgroup_size=d.subgroup_size,
        timestamp_valid_bits=d.timestamp_valid_bits,
        timestamp_period_ns=d.timestamp_period_ns,
        loop_iteration_cap=d.loop_iteration_cap,
        shader_float64=bool(d.shader_float64),
        ray_query=bool(d.ray_query),
        subgroup_operations=d.subgroup_operations,
        max_memory_allocation_size=d.max_memory_allocation_size,
        device_local_heap_bytes=d.device_local_heap_bytes,
        max_image_dimension_cube=d.max_image_dimension_cube,
        depth_compare_linear=bool(d.depth_compare_linear),
    )


def list_devices() -> list[DeviceInfo]:
    lib = _load()
    count = ctypes.c_uint32(0)
    _check(lib.hvk_list_devices(None, 0, ctypes.byref(count)))
    infos = (_DeviceInfo * max(count.value, 1))()
    _check(lib.hvk_list_devices(infos, count.value, ctypes.byref(count)))
    return [_describe(i, infos[i]) for i in range(count.value)]


def resolve_device(selector: str | None) -> int:
    """Device index for a selector: None/"" (default choice), an index, or a name substring."""
    if selector is None or selector == "":
        return -1
    devices = list_devices()
    if selector.isdigit():
        index = int(selector)
        if index >= len(devices):
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"device index {index} out of range ({len(devices)} devices)")
        return index
    for d in devices:
        if selector.lower() in d.name.lower() or selector.lower() in d.driver_name.lower():
            return d.index
    names = ", ".join(f"{d.index}: {d.name}" for d in devices)
    raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"no device matches {selector!r} (have {names})")


@dataclass(frozen=True)
class TestCounts:
    triangle_tests: int
    shadow_rays: int  # pixel samples with a surface: the "effective" rays of a rays/s figure
    rays_cast: int  # of those, the ones no skip answered
    truncated_pixels: int  # pixels whose loops the driver cut short: their shadow factor is wrong


@dataclass(frozen=True)
class ShadowCounts:
    """Every total of the counting shadow pass (Renderer.count_shadow; hybridvk.h hvk_shadow_counts)."""

    triangle_tests: int
    shadow_rays: int
    rays_cast: int
    truncated_pixels: int
    box_tests: int  # the rays' BVH slab tests (a walk: two a node; a bundle's ray: one a listed leaf), or spheres
    walks: int  # bundle traversal: walks of the tree for a bundle's shaft (one a bundle with rays)
    overflowed_walks: int  # of those, the ones whose leaves overflowed the capacity
    bundle_pixels: int  # pixels that cast rays in a bundle
    fallback_pixels: int  # of those, the ones whose rays walked the tree each (their walk overflowed)
    shaft_box_tests: int  # box-shaft tests of the walks
    candidates: int  # leaves listed, summed over the walks that did not overflow
    candidate_histogram: tuple[int, ...]  # those walks by leaves listed: bin 0 none, bin k [2^(k-1), 2^k)
    walk_box_tests: int  # of box_tests, those of per-ray walks (traversal ray, an overflowed bundle's rays)
    walk_slots: int  # the lane-slots those walks took: per walk a subgroup ran, its size times its most slab tests

    @property
    def walk_lane_use(self) -> float:
        """The per-ray walks' SIMD use: their slab tests over the lane-slots their subgroups took
        (1: every lane of a subgroup walked as long as its slowest; 0 when there were none)."""
        return self.walk_box_tests / self.walk_slots if self.walk_slots else 0.0

    @property
    def tests_per_ray(self) -> float:
        return self.triangle_tests / self.rays_cast if self.rays_cast else 0.0

    @property
    def box_tests_per_ray(self) -> float:
        return self.box_tests / self.rays_cast if self.rays_cast else 0.0

    @property
    def fallback_share(self) -> float:
        """The fraction of the bundles' pixels whose rays fell back to per-ray walks."""
        return self.fallback_pixels / self.bundle_pixels if self.bundle_pixels else 0.0


@dataclass(frozen=True)
class SceneStats:
    bvh_build_ms: float
    as_build_ms: float  # the driver's acceleration structures (--accel rayquery)
    as_bytes: int
    bvh_nodes: int
    bvh_leaves: int
    bvh_depth: int
    enclosure_triangles: int
    bvh_bytes: int
    device_bytes: int
    device_peak_bytes: int
    enclosure_skip_applied: int
    bvh_reused: int
    map_faces_skipped: int  # bit k: cube face MAP_FACES[k] has no geometry in its frustum, not rendered
    map_triangles: int  # triangles drawn into the shadow map per frame, all faces
    map_compare_linear: int  # PCF taps are 2x2 filtered comparisons
    backface_skip_applied: int  # the raster pass culls back faces (closed meshes seen from outside)
    occluded_objects: int  # objects the raster pass leaves out as hidden from the eye (the occluded skip)
    occluded_skip_applied: int  # the raster pass runs the occluded skip (never with primary rays)
    light_backface_skip_applied: int  # the shadow BVH or grid leaves out the faces the light ball is wholly behind
    bvh_light_backfaces: int  # how many faces the BVH leaves out
    grid_build_ms: float  # the grid (--accel grid), 0 until one is made
    grid_cells: int
    grid_references: int  # object entries over all cells
    grid_bytes: int
    grid_light_backfaces: int  # how many faces the grid's references leave out

    def build_ms(self, accel: str) -> float | None:
        """The build of accel mode `accel`'s structure: the BVH's, the driver's (rayquery) or the
        grid's; None for none and spheres, which build none."""
        return {"bvh": self.bvh_build_ms, "rayquery": self.as_build_ms, "grid": self.grid_build_ms}.get(accel)

    @property
    def skipped_faces(self) -> str:
        """The skipped cube faces as '+y' or '+y -z', '-' for none (a shadow-map frame)."""
        return " ".join(f for k, f in enumerate(MAP_FACES) if self.map_faces_skipped >> k & 1) or "-"


@dataclass(frozen=True)
class BvhArrays:
    """A BVH as the builder makes it: nodes (N, 4, 4) float32 in the BvhNode layout, the same bits
    as uint32 (child references and counts live in the w lanes; thread_bvh gives the nodes and
    threaded entries the device gets for a light), and the leaf order: each distinct triangle once
    (exact duplicates of a lower-numbered triangle are left out)."""

    nodes: npt.NDArray[np.float32]
    node_bits: npt.NDArray[np.uint32]
    order: npt.NDArray[np.uint32]
    depth: int
    max_depth: int
    leaf_count: int
    build_ms: float


def build_bvh(
    triangles: npt.NDArray[np.float32], sah: str = "surface", light: tuple[float, float, float, float] | None = None
) -> BvhArrays:
    """Builds the device BVH on the host and returns it, for inspection (no device needed): for
    `sah` (see BVH_SAHS), with "light" the light ball's centre and radius."""
    lib = _load()
    tris = np.ascontiguousarray(triangles, dtype=np.float32).reshape(-1, 9)
    if sah not in BVH_SAHS:
        raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"unknown bvh_sah {sah!r}: choose from {', '.join(BVH_SAHS)}")
    if (light is None) == (sah == "light"):
        raise NativeError(HVK_ERROR_INVALID_ARGUMENT, "a light (centre and radius) goes with bvh_sah 'light' only")
    where = None if light is None else np.ascontiguousarray(np.asarray(light, dtype=np.float32).reshape(4))
    light_ptr = None if where is None else _ptr(where, ctypes.c_float)
    info = _BvhInfo()
    _check(
        lib.hvk_bvh_build(
            _ptr(tris, ctypes.c_float), len(tris), BVH_SAHS[sah], light_ptr, None, 0, None, ctypes.byref(info)
        )
    )
    nodes = np.empty((info.node_count, 4, 4), dtype=np.float32)
    order = np.empty(info.triangle_count, dtype=np.uint32)
    _check(
        lib.hvk_bvh_build(
            _ptr(tris, ctypes.c_float), len(tris), BVH_SAHS[sah], light_ptr, _ptr(nodes, ctypes.c_float), len(nodes),
            _ptr(order, ctypes.c_uint32), ctypes.byref(info),
        )
    )  # fmt: skip
    return BvhArrays(nodes, nodes.view(np.uint32), order, info.depth, info.max_depth, info.leaf_count, info.build_ms)


def thread_bvh(
    nodes: npt.NDArray[np.float32], light: npt.ArrayLike
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """The nodes threaded for `light` as a configuration threads them: the nodes with each interior
    child's entry texel in its max.w, and the threaded entries (E, 2, 4) float32 (layouts.hpp
    BvhThreadEntry), whose texels follow the nodes' (entry k at texel 4 N + 2 k)."""
    lib = _load()
    out = np.ascontiguousarray(nodes, dtype=np.float32).copy()
    where = np.ascontiguousarray(np.asarray(light, dtype=np.float32).reshape(3))
    count = ctypes.c_uint32()
    _check(
        lib.hvk_bvh_thread(
            _ptr(out, ctypes.c_float), len(out), _ptr(where, ctypes.c_float), None, 0, ctypes.byref(count)
        )
    )
    entries = np.empty((count.value, 2, 4), dtype=np.float32)
    _check(
        lib.hvk_bvh_thread(
            _ptr(out, ctypes.c_float), len(out), _ptr(where, ctypes.c_float), _ptr(entries, ctypes.c_float),
            len(entries), ctypes.byref(count),
        )
    )  # fmt: skip
    return out, entries


@dataclass(frozen=True)
class FrameTimings:
    """Per-frame times in milliseconds, one entry per timed frame: each pass's (timestamps around
    it; by the pass's name, in frame order), the device's first to last timestamp, and the host's
    submit to fence."""

    passes: dict[str, npt.NDArray[np.float64]]
    gpu_ms: npt.NDArray[np.float64]
    wall_ms: npt.NDArray[np.float64]

    @property
    def shadow_ms(self) -> npt.NDArray[np.float64]:
        return self.passes["shadow"]


# FrameConfig's enumerated fields: (field, the names it may take).
_ENUM_FIELDS: tuple[tuple[str, dict[str, int]], ...] = (
    ("accel", ACCEL_MODES), ("primary", PRIMARY_MODES), ("bvh_node_fetch", NODE_FETCH), ("sampler", SAMPLERS),
    ("intersect", INTERSECTS), ("origin", ORIGINS), ("triangle_fetch", NODE_FETCH), ("as_order", AS_ORDERS),
    ("shadows", SHADOWS), ("denoise", DENOISE_MODES), ("traversal", TRAVERSALS), ("bundle_bound", BUNDLE_BOUNDS),
    ("any_hit_walk", ANY_HIT_WALKS), ("bvh_sah", BVH_SAHS), ("draw_order", DRAW_ORDERS),
)  # fmt: skip


def _native_config(cfg: FrameConfig) -> _Config:
    """The hvk_config of a FrameConfig. Only what ctypes cannot carry is checked here (names, vector
    lengths, integer ranges); every rule is the library's (hvk_check_config)."""
    c = _Config()
    for field, names in _ENUM_FIELDS:
        name = getattr(cfg, field)
        if name not in names:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"unknown {field} {name!r}: choose from {', '.join(names)}")
        setattr(c, field, names[name])
    unknown = set(cfg.skips) - set(SKIPS)
    if unknown:
        raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"unknown skip {sorted(unknown)[0]!r}")
    c.skips = sum(SKIPS[s] for s in set(cfg.skips))
    for what, vec, n in (("eye", cfg.eye, 3), ("target", cfg.target, 3), ("up", cfg.up, 3),
                         ("light_center", cfg.light_center, 3), ("shadow_group", cfg.shadow_group, 2)):  # fmt: skip
        if len(vec) != n:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"{what} has {len(vec)} components: {vec!r}")
    group_x, group_y = cfg.shadow_group
    for what, v in (("width", cfg.width), ("height", cfg.height), ("spp", cfg.spp), ("adaptive", cfg.adaptive),
                    ("shadow_group x", group_x), ("shadow_group y", group_y), ("map size", cfg.map_size),
                    ("map taps", cfg.map_taps), ("bundle_capacity", cfg.bundle_capacity),
                    ("bundle_rows", cfg.bundle_rows)):  # fmt: skip
        if not isinstance(v, (int, np.integer)) or not 0 <= v <= 0xFFFFFFFF:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"{what} {v!r} is not an integer in 0..2^32-1")
    c.width, c.height, c.spp, c.seed, c.adaptive = cfg.width, cfg.height, cfg.spp, cfg.seed & 0xFFFFFFFF, cfg.adaptive
    c.shadow_group_x, c.shadow_group_y = group_x, group_y
    c.map_size, c.map_taps, c.map_bias = cfg.map_size, cfg.map_taps, cfg.map_bias
    c.bundle_capacity, c.bundle_rows = cfg.bundle_capacity, cfg.bundle_rows
    c.sample_lanes = 1 if cfg.sample_lanes else 0
    c.eye[:], c.target[:], c.up[:] = cfg.eye, cfg.target, cfg.up
    c.fov_y_deg, c.z_near, c.z_far = cfg.fov_y_deg, cfg.z_near, cfg.z_far
    c.light_center[:] = cfg.light_center
    c.light_radius, c.shadow_offset = cfg.light_radius, cfg.shadow_offset
    c.ambient, c.diffuse, c.specular, c.shininess = cfg.ambient, cfg.diffuse, cfg.specular, cfg.shininess
    c.denoise_mu = cfg.denoise_mu
    return c


class Renderer:
    """One Vulkan device with a scene and a frame configuration. Use as a context manager."""

    def __init__(self, device: int = -1, validation: int = 0) -> None:
        self._handle: ctypes.c_void_p | None = None  # set first: __del__ runs even if creation fails
        try:
            self.heap = heap.apply_policy()  # before lavapipe's first allocation (heap.py)
        except heap.HeapPolicyError as e:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, str(e)) from None
        lib = _load()
        self._lib = lib
        handle = ctypes.c_void_p()
        _check(lib.hvk_create(device, validation, ctypes.byref(handle)))
        self._handle = handle
        info = _DeviceInfo()
        _check(lib.hvk_device_info_get(handle, ctypes.byref(info)))
        self.device = _describe(device, info)
        self._config: FrameConfig | None = None
        self._passes: list[str] = []

    def close(self) -> None:
        if self._handle is not None:
            self._lib.hvk_destroy(self._handle)
            self._handle = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    @property
    def _h(self) -> ctypes.c_void_p:
        if self._handle is None:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, "renderer is closed")
        return self._handle

    def validation_messages(self) -> tuple[int, str]:
        buf = ctypes.create_string_buffer(4096)
        n = self._lib.hvk_validation_messages(self._h, buf, len(buf))
        return int(n), buf.value.decode("utf-8", "replace")

    def set_scene(
        self,
        positions: npt.NDArray[np.float32],
        normals: npt.NDArray[np.float32],
        albedo: npt.NDArray[np.float32],
        spheres: npt.NDArray[np.float32],
        ranges: npt.NDArray[np.uint32],
        *,
        enclosure_triangles: int = 0,
    ) -> float:
        """Uploads triangles (M,3,3), face normals (M,3), albedo (M,3), object spheres (K,4) and
        triangle ranges (K,2); the first `enclosure_triangles` (object 0) may form a convex
        enclosure around camera and light. Returns the upload time in ms."""
        pos = _rows(positions, (3, 3), np.float32, "positions")
        nrm = _rows(normals, (3,), np.float32, "normals")
        alb = _rows(albedo, (3,), np.float32, "albedo")
        sph = _rows(spheres, (4,), np.float32, "spheres")
        rng = _rows(ranges, (2,), np.uint32, "ranges")
        if not (len(pos) == len(nrm) == len(alb)) or len(sph) != len(rng):
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, "scene arrays disagree in length")
        if not 0 <= enclosure_triangles <= len(pos):
            detail = f"enclosure_triangles {enclosure_triangles} not in 0..{len(pos)}"
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, detail)
        ms = ctypes.c_double(0.0)
        _check(
            self._lib.hvk_set_scene(
                self._h,
                _ptr(pos, ctypes.c_float),
                _ptr(nrm, ctypes.c_float),
                _ptr(alb, ctypes.c_float),
                len(pos),
                _ptr(sph, ctypes.c_float),
                _ptr(rng, ctypes.c_uint32),
                len(sph),
                enclosure_triangles,
                ctypes.byref(ms),
            )
        )
        self._config = None
        return ms.value

    def configure(self, cfg: FrameConfig) -> float:
        """Builds images, pipelines and the frame's command buffer; returns pipeline creation ms."""
        c = _native_config(cfg)
        ms = ctypes.c_double(0.0)
        _check(self._lib.hvk_configure(self._h, ctypes.byref(c), ctypes.byref(ms)))
        self._config = cfg
        self._passes = self._pass_names()
        return ms.value

    def check(self, cfg: FrameConfig) -> None:
        """Raises the NativeError configure() would raise before allocating anything (input
        ranges, the device's limits, the loop cap, image sizes), for the current scene."""
        c = _native_config(cfg)
        _check(self._lib.hvk_check_config(self._h, ctypes.byref(c)))

    def _pass_names(self) -> list[str]:
        names = ctypes.create_string_buffer(MAX_PASSES * PASS_NAME_BYTES)
        count = ctypes.c_uint32(0)
        _check(self._lib.hvk_frame_passes(self._h, names, MAX_PASSES, ctypes.byref(count)))
        cells = [names.raw[i * PASS_NAME_BYTES : (i + 1) * PASS_NAME_BYTES] for i in range(count.value)]
        return [cell.split(b"\0")[0].decode() for cell in cells]

    @property
    def config(self) -> FrameConfig:
        if self._config is None:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, "renderer is not configured")
        return self._config

    @property
    def passes(self) -> list[str]:
        """The configured frame's passes, in the order they run (their times: FrameTimings.passes)."""
        self.config  # noqa: B018 - raises when not configured
        return list(self._passes)

    def render(self, frames: int = 1) -> FrameTimings:
        if not isinstance(frames, (int, np.integer)) or not 1 <= frames <= 0xFFFFFFFF:
            raise NativeError(HVK_ERROR_INVALID_ARGUMENT, f"frames must be an integer >= 1, got {frames!r}")
        out = (_FrameTiming * frames)()
        # One native call per frame: Python sees Ctrl-C between frames, not only after all of them.
        for i in range(frames):
            _check(self._lib.hvk_render(self._h, 1, ctypes.byref(out[i])))
        return FrameTimings(
            passes={name: np.array([t.pass_ms[k] for t in out]) for k, name in enumerate(self.passes)},
            gpu_ms=np.array([t.gpu_ms for t in out]),
            wall_ms=np.array([t.wall_ms for t in out]),
        )

    def scene_stats(self) -> SceneStats:
        s = _SceneStats()
        _check(self._lib.hvk_scene_stats_get(self._h, ctypes.byref(s)))
        return SceneStats(**{f[0]: getattr(s, f[0]) for f in _SceneStats._fields_ if f[0] != "reserved"})

    def count_tests(self) -> TestCounts:
        """One shadow pass counted exactly on the device (an extra, untimed pass)."""
        out = [ctypes.c_uint64(0) for _ in range(4)]
        _check(self._lib.hvk_count_tests(self._h, *(ctypes.byref(v) for v in out)))
        return TestCounts(*(int(v.value) for v in out))

    def count_shadow(self) -> ShadowCounts:
        """One counting shadow pass (untimed), with every total: count_tests's and bundle traversal's."""
        c = _ShadowCounts()
        _check(self._lib.hvk_count_shadow(self._h, ctypes.byref(c)))
        values = {f[0]: getattr(c, f[0]) for f in _ShadowCounts._fields_}
        values["candidate_histogram"] = tuple(int(v) for v in c.candidate_histogram)
        return ShadowCounts(**values)

    def read_shadow(self) -> npt.NDArray[np.float32]:
        """(H, W) the shadow factor the composite used: the denoised one when a denoiser is on."""
        return self._read_plane(self._lib.hvk_read_shadow)

    def read_raw_shadow(self) -> npt.NDArray[np.float32]:
        """(H, W) the shadow pass's own estimate (read_shadow's image when no denoiser is on)."""
        return self._read_plane(self._lib.hvk_read_raw_shadow)

    def read_shadow_aux(self) -> npt.NDArray[np.float32]:
        """(H, W, 4) the shadow pass's outputs for the denoiser (a denoiser must be on): blocked
        count, rays cast, variance estimate of the factor, nearest blocker's distance (world units;
        -1: none seen, or not traced for: only denoise "aaf" asks for closest hits)."""
        cfg = self.config
        out = np.empty((cfg.height, cfg.width, 4), dtype=np.float32)
        _check(self._lib.hvk_read_shadow_aux(self._h, _ptr(out, ctypes.c_float)))
        return out

    def _read_plane(self, read: Callable[..., int]) -> npt.NDArray[np.float32]:
        cfg = self.config
        out = np.empty((cfg.height, cfg.width), dtype=np.float32)
        _check(read(self._h, _ptr(out, ctypes.c_float)))
        return out

    def read_gbuffer(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """(position, normal), each (H, W, 4); position.w is 1 where a surface was hit."""
        return self._read_rgba_pair(self._lib.hvk_read_gbuffer)

    def read_shading(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """(phong, ambient), each (H, W, 4): the composite's lit and shadowed colours."""
        return self._read_rgba_pair(self._lib.hvk_read_shading)

    def _read_rgba_pair(self, read: Callable[..., int]) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        cfg = self.config
        a, b = (np.empty((cfg.height, cfg.width, 4), dtype=np.float32) for _ in range(2))
        _check(read(self._h, _ptr(a, ctypes.c_float), _ptr(b, ctypes.c_float)))
        return a, b

    def read_final(self) -> npt.NDArray[np.uint8]:
        cfg = self.config
        out = np.empty((cfg.height, cfg.width, 4), dtype=np.uint8)
        _check(self._lib.hvk_read_final(self._h, _ptr(out, ctypes.c_uint8)))
        return out
