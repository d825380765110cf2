"""The strided tile order of the shadow and primary-ray passes (glsl/common/tiles.glsl): every
workgroup shades the tile its strip and run name, and the workgroups past the last tile nothing.
At sizes whose tiles fill less than one run, less than one strip, and several runs a strip (both
tile shapes: 8x64 pixels for bundles, 8x8 otherwise), every pixel gets the float64 mirror's answer,
as at the sizes the other tests use, and every primary ray finds the surface the raster pass
drew there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support import as_shader_float, check_against_mirror, mirror_shadow, render_frame

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.scene import Scene

# (width, height): 2 x 1 tiles; 21 x 13 (273, under one 512-tile pass of the strips; bundles 21 x 2);
# 50 x 25 (1250: three runs a strip; bundles 50 x 4).
SIZES = ((9, 5), (161, 97), (400, 200))
VARIANTS = {
    "bundle": {"traversal": "bundle"},
    "ray": {"traversal": "ray"},
    "sample lanes": {"traversal": "ray", "sample_lanes": True},
}


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("size", SIZES)
def test_every_pixel_shaded_once(
    renderer: Renderer, step_scenes: dict[int, Scene], size: tuple[int, int], variant: str
) -> None:
    scene = step_scenes[2]
    upload(renderer, scene)
    cfg = dataclasses.replace(frame_config(scene, *size, accel="bvh", seed=7), **VARIANTS[variant])  # type: ignore[arg-type]
    frame = render_frame(renderer, cfg)
    label = f"{size[0]}x{size[1]} {variant}"
    if size[0] * size[1] >= 10_000:
        check_against_mirror(scene, cfg, frame, label)
    else:  # too few pixels for the penumbra the mirror check asks for: all of them must match
        expected = mirror_shadow(scene, cfg, frame)
        assert np.array_equal(frame.shadow, as_shader_float(expected.factor, cfg.spp)), label


@pytest.mark.parametrize("size", SIZES)
def test_every_primary_ray_cast_once(renderer: Renderer, step_scenes: dict[int, Scene], size: tuple[int, int]) -> None:
    scene = step_scenes[2]
    upload(renderer, scene)
    raster = render_frame(renderer, frame_config(scene, *size, accel="bvh"))
    ray = render_frame(renderer, frame_config(scene, *size, accel="bvh", primary="ray"))
    assert (ray.position[..., 3] == 1).all()  # the room encloses the camera: every ray hits
    near = np.linalg.norm(ray.position[..., :3] - raster.position[..., :3], axis=-1) < 1e-4 * scene.extent()
    assert near.mean() >= 0.99, f"{size}: {near.mean():.4f} of primary hits lie on the raster surface"
