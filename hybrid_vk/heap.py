"""The process's heap policy while a renderer is open: glibc keeps the memory lavapipe frees.

lavapipe allocates and frees its per-frame working memory (the rasterizer's bins and scene data,
command state) every frame. By default glibc returns the freed top of each arena to the system
once it passes a threshold, so the next frame faults the same pages in again: a third of the
step-10 raster pass's queue thread was in the kernel (page faults and cleared pages;
docs/results.md, "Both cores at work"). Told to keep it (mallopt M_TRIM_THRESHOLD and M_TOP_PAD,
the same as glibc's MALLOC_TRIM_THRESHOLD_ and MALLOC_TOP_PAD_), the frames reuse their pages
(the A/B is in the same section).

A process-wide setting, made when a Renderer opens (the process's heap then stays at its peak):
`HYBRIDVK_HEAP=keep` (the default) or `system` (glibc's own policy, to repeat the A/B). Where the
C library is not glibc (no mallopt), nothing is changed and the policy reads `system`.
"""

from __future__ import annotations

import ctypes
import os

POLICIES = ("keep", "system")

# glibc's <malloc.h>
_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3
# Never trim (mallopt takes an int: its largest), and grow an arena by 256 MiB beyond each request.
_TRIM_THRESHOLD = 2**31 - 1
_TOP_PAD = 256 << 20
# Blocks from this size on are mapped apart and unmapped when freed: glibc's default. Setting the
# two above freezes the threshold where it stands (glibc stops raising it as large blocks are
# freed), and by the time a renderer opens the process's numpy arrays may have raised it up to
# 32 MiB; set back to the default, the policy is the measured one whatever came before.
_MMAP_THRESHOLD = 128 << 10


class HeapPolicyError(ValueError):
    """A bad HYBRIDVK_HEAP value."""


def requested_policy() -> str:
    """HYBRIDVK_HEAP, checked: `keep` unless set."""
    text = os.environ.get("HYBRIDVK_HEAP", "") or "keep"
    if text not in POLICIES:
        raise HeapPolicyError(f"bad HYBRIDVK_HEAP {text!r}: expected {' or '.join(POLICIES)}")
    return text


def apply_policy() -> str:
    """Sets the requested policy for this process (setting it again is harmless) and returns the
    one in force: `keep`, or `system` where it was asked for or the C library has no mallopt."""
    if requested_policy() == "system":
        return "system"
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is None:
        return "system"
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    settings = ((_M_TRIM_THRESHOLD, _TRIM_THRESHOLD), (_M_TOP_PAD, _TOP_PAD), (_M_MMAP_THRESHOLD, _MMAP_THRESHOLD))
    kept = all(mallopt(param, value) == 1 for param, value in settings)
    return "keep" if kept else "system"
