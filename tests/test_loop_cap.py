"""lavapipe silently ends all loops of a shader invocation after 65535 iterations in total
(gallivm's LP_MAX_TGSI_LOOP_ITERATIONS). A configuration certain to pass it is refused; one that
passes it at run time is caught by the counting pass. Neither may become a benchmark figure."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_vk.native import HVK_ERROR_UNSUPPORTED, NativeError, Renderer
from hybrid_vk.scene import frame_config, thesis_scene, upload


@pytest.fixture
def capped(renderer: Renderer) -> Renderer:
    if renderer.device.loop_iteration_cap == 0:
        pytest.skip(f"{renderer.device.name} has no loop cap")
    assert renderer.device.loop_iteration_cap == 65535
    return renderer


def test_brute_force_past_the_cap_is_refused(capped: Renderer) -> None:
    scene = thesis_scene(8)  # 52 500 triangles x 3 spp = 157 500 iterations
    upload(capped, scene)
    with pytest.raises(NativeError) as e:
        capped.configure(frame_config(scene, 16, 12, accel="none"))
    assert e.value.status == HVK_ERROR_UNSUPPORTED and "65535" in str(e.value) and "157500" in str(e.value)
    capped.configure(frame_config(scene, 16, 12, accel="none", spp=1))  # 52 500: under the cap, accepted
    capped.render(1)
    assert capped.count_tests().truncated_pixels == 0


def test_truncation_at_run_time_is_detected(capped: Renderer) -> None:
    scene = thesis_scene(9)  # spheres: 3 x 13 123 objects plus the 8 lanes' inner loops pass 65535
    upload(capped, scene)
    capped.configure(frame_config(scene, 32, 24, accel="spheres"))
    capped.render(1)
    truncated_shadow = capped.read_shadow()
    assert capped.count_tests().truncated_pixels > 0
    capped.configure(frame_config(scene, 32, 24, accel="bvh", skips=()))
    capped.render(1)
    assert capped.count_tests().truncated_pixels == 0
    assert not np.array_equal(capped.read_shadow(), truncated_shadow)  # the cut-short answer was wrong
