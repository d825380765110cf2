"""Shared fixtures. Every test that touches Vulkan in this process does so through `renderer`, which
has the Khronos validation layer (with synchronization validation) on; any message fails the test.
CLI tests run the command through `cli` (tests/support.py), in subprocesses with the same layer on.

Markers, applied here from the fixtures a test uses (so they cannot drift): `device` (a Vulkan
device: `renderer`, or a child process on one: `cli`, `old_lavapipe`), `cli`; `slow` and
`sanitize` are set by hand. Select with -m, e.g. `pytest -m "not device"` runs what needs no
device, `make sanitize` runs `-m sanitize`."""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from support import Cli

from hybrid_vk.native import Renderer
from hybrid_vk.scene import Scene, thesis_scene

# A fresh shader cache for this run, shared by its xdist workers and CLI children (they inherit the
# variable): no test times anything, and lavapipe then compiles each pipeline variant once per run
# instead of once per process and configuration (a CLI render's first frame: 15.4 s compiling,
# 0.24 s from the cache). Fresh, so no run reads what another build cached; a caller's own
# MESA_SHADER_CACHE_DIR or MESA_SHADER_CACHE_DISABLE is kept.
if "MESA_SHADER_CACHE_DIR" not in os.environ and "MESA_SHADER_CACHE_DISABLE" not in os.environ:
    os.environ["MESA_SHADER_CACHE_DIR"] = tempfile.mkdtemp(prefix="hybridvk-test-shader-cache-")
    atexit.register(shutil.rmtree, os.environ["MESA_SHADER_CACHE_DIR"], ignore_errors=True)
# Under `make sanitize` the CLI subprocesses run without LeakSanitizer (this process, whose
# sanitizer read its options at start-up, keeps it): scripts/sanitize.sh says why.
if "HYBRIDVK_CHILD_ASAN_OPTIONS" in os.environ:
    os.environ["ASAN_OPTIONS"] = os.environ["HYBRIDVK_CHILD_ASAN_OPTIONS"]


@pytest.fixture(scope="session")
def _session_renderer() -> Iterator[Renderer]:
    with Renderer(device=int(os.environ.get("HYBRIDVK_TEST_DEVICE", "-1")), validation=2) as r:
        yield r


@pytest.fixture
def renderer(_session_renderer: Renderer) -> Iterator[Renderer]:
    before, _ = _session_renderer.validation_messages()
    yield _session_renderer
    after, first = _session_renderer.validation_messages()
    assert after == before, f"{after - before} validation message(s); first of the session: {first}"


@pytest.fixture(scope="session")
def step_scenes() -> dict[int, Scene]:
    return {k: thesis_scene(k, seed=1) for k in range(1, 5)}


@pytest.fixture(scope="session")
def old_lavapipe() -> dict[str, str]:
    """Environment that runs a child process on Debian 12's own lavapipe (Mesa 22.3, unpacked by
    scripts/old-lavapipe.sh, not installed): the driver with the loop cap. Skips where apt has no
    such package (not Debian 12)."""
    # Beside the converged references' default cache, never inside $HYBRIDVK_CACHE: that variable
    # names the references' own folder (hybrid_vk/references/converged.py default_cache_dir).
    cache = Path.home() / ".cache" / "hybridvk" / "lavapipe-22.3"
    script = Path(__file__).resolve().parent.parent / "scripts" / "old-lavapipe.sh"
    p = subprocess.run([str(script), str(cache)], capture_output=True, text=True, check=False, timeout=300)
    if p.returncode != 0:
        pytest.skip(f"Mesa 22.3 lavapipe not available: {p.stderr.strip()}")
    return {"VK_DRIVER_FILES": p.stdout.strip(), "VK_ICD_FILENAMES": p.stdout.strip()}


@pytest.fixture(scope="session")
def cli() -> Cli:
    return Cli()


DEVICE_FIXTURES = {"renderer", "_session_renderer", "cli", "old_lavapipe"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        if used & DEVICE_FIXTURES:
            item.add_marker(pytest.mark.device)
        if "cli" in used:
            item.add_marker(pytest.mark.cli)
