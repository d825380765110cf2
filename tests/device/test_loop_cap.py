"""lavapipe before Mesa 24 silently ends all loops of a shader invocation after 65535 iterations in
total (gallivm's loop limiter); Mesa 25 does not. Whether a device has such a cap is probed when a
renderer is made, never assumed. On a capped driver, a configuration certain to pass the cap is
refused and one that passes it at run time is caught by the counting pass: neither may become a
benchmark figure. The capped cases run in a child process on Debian 12's own lavapipe 22.3
(conftest.old_lavapipe); the uncapped ones on the installed driver."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap

import numpy as np
import pytest

from hybrid_vk.frame import frame_config, upload
from hybrid_vk.native import Renderer
from hybrid_vk.scene import thesis_scene


def run_on(env: dict[str, str], code: str) -> dict[str, object]:
    """Runs `code` in a child process with `env` (outside the source tree: it imports the installed
    package) and returns the JSON object its last line prints."""
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=dict(os.environ, **env),
                       cwd=tempfile.gettempdir(), capture_output=True, text=True, check=False, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    out: dict[str, object] = json.loads(p.stdout.splitlines()[-1])
    return out


def test_the_old_driver_is_probed_capped(old_lavapipe: dict[str, str]) -> None:
    out = run_on(
        old_lavapipe,
        """
        import json
        from hybrid_vk.native import Renderer
        with Renderer(validation=2) as r:
            print(json.dumps({"driver": r.device.driver, "cap": r.device.loop_iteration_cap,
                              "messages": r.validation_messages()[0]}))
    """,
    )
    assert "Mesa 22.3" in str(out["driver"]) and out["cap"] == 65535 and out["messages"] == 0, out


def test_brute_force_past_the_cap_is_refused(old_lavapipe: dict[str, str]) -> None:
    out = run_on(
        old_lavapipe,
        """
        import json
        from hybrid_vk.native import NativeError, Renderer
        from hybrid_vk.frame import frame_config, upload
        from hybrid_vk.scene import thesis_scene
        scene = thesis_scene(8)  # 52 500 triangles x 3 spp = 157 500 iterations
        with Renderer(validation=2) as r:
            upload(r, scene)
            errors = []
            for call in (r.check, r.configure):  # the library's check says what configure does
                try:
                    call(frame_config(scene, 16, 12, accel="none"))
                except NativeError as e:
                    errors.append([e.status, str(e)])
            r.configure(frame_config(scene, 16, 12, accel="none", spp=1))  # 52 500: under the cap, accepted
            r.render(1)
            print(json.dumps({"errors": errors, "truncated": r.count_tests().truncated_pixels,
                              "messages": r.validation_messages()[0]}))
    """,
    )
    errors = out["errors"]
    assert isinstance(errors, list) and len(errors) == 2
    for status, message in errors:
        assert status == 4 and "65535" in message and "157500" in message, out
    assert out["truncated"] == 0 and out["messages"] == 0, out


def test_grid_is_refused_on_a_capped_driver(old_lavapipe: dict[str, str]) -> None:
    """A grid walk's iterations have no bound short of every cell and reference: refused outright
    on a capped driver, even for the 36-triangle scene (the check and configure alike)."""
    out = run_on(
        old_lavapipe,
        """
        import json
        from hybrid_vk.native import NativeError, Renderer
        from hybrid_vk.frame import frame_config, upload
        from hybrid_vk.scene import thesis_scene
        scene = thesis_scene(1)
        with Renderer(validation=2) as r:
            upload(r, scene)
            errors = []
            for call in (r.check, r.configure):
                try:
                    call(frame_config(scene, 16, 12, accel="grid"))
                except NativeError as e:
                    errors.append([e.status, str(e)])
            print(json.dumps({"errors": errors, "messages": r.validation_messages()[0]}))
    """,
    )
    errors = out["errors"]
    assert isinstance(errors, list) and len(errors) == 2, out
    for status, message in errors:
        assert status == 4 and "--accel grid needs a driver without a loop cap" in message and "65535" in message
    assert out["messages"] == 0, out


def test_auto_never_picks_a_refused_mode(old_lavapipe: dict[str, str]) -> None:
    out = run_on(
        old_lavapipe,
        """
        import json
        from hybrid_vk.cost import choose_accel
        from hybrid_vk.frame import upload
        from hybrid_vk.native import Renderer
        from hybrid_vk.options import RayOptions
        from hybrid_vk.scene import thesis_scene
        notes = {}
        with Renderer() as r:
            for step in (7, 8, 10):
                scene = thesis_scene(step)
                upload(r, scene)
                notes[step] = choose_accel(r, scene, 64, 48, RayOptions(), frames=1)[1]
        print(json.dumps(notes))
    """,
    )
    # Mesa 22.3's lavapipe has no ray queries and a loop cap: rayquery and grid are refused at every step.
    assert "refused by the device: rayquery, grid)" in str(out["7"])
    assert "refused by the device: none, rayquery, grid)" in str(out["8"])  # 3 x 52 500 triangles pass the cap
    assert "refused by the device: none, spheres, rayquery, grid)" in str(out["10"])  # 3 x 39 367 objects too


def test_truncation_at_run_time_is_detected(old_lavapipe: dict[str, str]) -> None:
    out = run_on(
        old_lavapipe,
        """
        import json
        import numpy as np
        from hybrid_vk.native import Renderer
        from hybrid_vk.frame import frame_config, upload
        from hybrid_vk.scene import thesis_scene
        scene = thesis_scene(9)  # spheres: 3 x 13 123 objects plus the 8 lanes' inner loops pass 65535
        with Renderer(validation=2) as r:
            upload(r, scene)
            r.configure(frame_config(scene, 32, 24, accel="spheres"))
            r.render(1)
            truncated_shadow = r.read_shadow()
            capped = r.count_tests().truncated_pixels
            r.configure(frame_config(scene, 32, 24, accel="bvh", skips=()))
            r.render(1)
            print(json.dumps({"capped": capped, "bvh": r.count_tests().truncated_pixels,
                              "same": bool(np.array_equal(r.read_shadow(), truncated_shadow)),
                              "messages": r.validation_messages()[0]}))
    """,
    )
    assert int(str(out["capped"])) > 0 and out["bvh"] == 0, out
    assert out["same"] is False, "the cut-short answer was wrong, and must differ from bvh's"
    assert out["messages"] == 0, out


def test_an_uncapped_driver_runs_what_the_cap_cut(renderer: Renderer) -> None:
    """Where the probe finds no cap, the configuration truncated on Mesa 22.3 runs whole and agrees
    with bvh bit for bit."""
    if renderer.device.loop_iteration_cap != 0:
        pytest.skip(f"{renderer.device.driver} has a loop cap")
    scene = thesis_scene(9)
    upload(renderer, scene)
    renderer.configure(frame_config(scene, 32, 24, accel="spheres"))
    renderer.render(1)
    spheres = renderer.read_shadow()
    assert renderer.count_tests().truncated_pixels == 0
    renderer.configure(frame_config(scene, 32, 24, accel="bvh", skips=()))
    renderer.render(1)
    assert np.array_equal(renderer.read_shadow(), spheres)
