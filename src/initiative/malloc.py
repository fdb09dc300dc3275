"""glibc malloc settings that keep torch's large, short-lived tensors off fresh kernel pages.

Why: a learned baseline's training step allocates and frees tensors of tens to hundreds of MB (STREAK's
decoder over every node pair: [256, 1, 5,551, 20] floats, 113 MB). glibc serves any block above its mmap
threshold (at most 32 MB) with a fresh ``mmap`` and gives it back on ``free``, so every step pays the kernel to
map and zero that memory again: on a 15-day STREAK run a third of the time was system time. With mmap off and
trimming raised, freed blocks stay in the heap and are reused. No arithmetic changes, so results are identical
(``benchmarks/malloc_settings.py`` checks that and prints the times); the price is that a process keeps its peak
memory until it exits.

The settings apply to this process (``mallopt``) and, through ``MALLOC_MMAP_MAX_`` and
``MALLOC_TRIM_THRESHOLD_``, to the worker processes it starts (glibc reads them at start-up). Set
``INITIATIVE_MALLOC=system`` to leave malloc as the system configured it. Elsewhere than glibc (macOS, musl)
nothing is done.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform

ENV_SWITCH = "INITIATIVE_MALLOC"
_M_TRIM_THRESHOLD = -1  # <malloc.h>
_M_MMAP_MAX = -4
TRIM_THRESHOLD = 2**31 - 1  # mallopt takes an int: the largest it can say
SETTINGS = {"MALLOC_MMAP_MAX_": "0", "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD)}


def tune() -> str:
    """Apply the settings; returns what was done: "tuned", "system" (switched off), "user" (the user set a
    ``MALLOC_*`` variable of these: theirs stand) or "not glibc"."""
    if os.environ.get(ENV_SWITCH, "").strip().lower() == "system":
        return "system"
    if any(k in os.environ for k in SETTINGS):
        return "user"
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return "not glibc"
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        ok = libc.mallopt(_M_MMAP_MAX, 0) == 1 and libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    except (OSError, AttributeError):
        return "not glibc"
    if not ok:
        return "not glibc"
    os.environ.update(SETTINGS)
    return "tuned"
