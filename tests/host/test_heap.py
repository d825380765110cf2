"""The heap policy (hybrid_vk/heap.py), no device: with `keep` glibc holds on to freed memory that
its default returns to the system, and HYBRIDVK_HEAP is checked. Each case runs in a fresh
interpreter, since the policy is the process's."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hybrid_vk import heap

ROOT = Path(__file__).resolve().parents[2]

# Frees 64 MiB of 64 KiB blocks (each below glibc's mmap threshold, so they come from the arena)
# and prints the policy in force and how many bytes the main arena still holds from the system.
CHILD = """
import ctypes, sys
from hybrid_vk import heap
policy = heap.apply_policy()
libc = ctypes.CDLL(None)
libc.malloc.restype = ctypes.c_void_p
libc.free.argtypes = [ctypes.c_void_p]
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]
libc.mallinfo2.restype = Info
blocks = [libc.malloc(64 << 10) for _ in range(1024)]
for b in reversed(blocks):
    libc.free(b)
print(policy, libc.mallinfo2().arena)
"""


def run_child(policy: str | None) -> tuple[str, int]:
    env = {k: v for k, v in os.environ.items() if k != "HYBRIDVK_HEAP"}
    if policy is not None:
        env["HYBRIDVK_HEAP"] = policy
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    name, arena = out.stdout.split()
    return name, int(arena)


# What the child calls: mallopt (the policy) and mallinfo2 (glibc 2.33 on).
GLIBC = all(hasattr(ctypes.CDLL(None), f) for f in ("mallopt", "mallinfo2"))


@pytest.mark.skipif(not GLIBC, reason="the policy is glibc's mallopt; the child reads glibc's mallinfo2")
def test_keep_holds_freed_memory_the_default_returns() -> None:
    kept, kept_arena = run_child(None)  # unset: keep
    system, system_arena = run_child("system")
    assert (kept, system) == ("keep", "system")
    assert kept_arena >= 64 << 20  # the 64 MiB freed stayed in the process
    assert system_arena < 16 << 20  # glibc's own policy gave it back


def test_the_policy_is_checked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HYBRIDVK_HEAP", "forever")
    with pytest.raises(heap.HeapPolicyError, match="bad HYBRIDVK_HEAP 'forever': expected keep or system"):
        heap.apply_policy()
    monkeypatch.setenv("HYBRIDVK_HEAP", "system")
    assert heap.apply_policy() == "system"
    monkeypatch.setenv("HYBRIDVK_HEAP", "")
    assert heap.requested_policy() == "keep"
