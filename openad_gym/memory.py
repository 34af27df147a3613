"""Hand freed heap memory back to the operating system (glibc's ``malloc_trim``).

Every env reset compiles a new MuJoCo model and data for the drawn object (their sizes vary
with the object), and drops the old ones. glibc keeps the freed blocks in its heap, fragmented,
so a long run's resident memory (RSS) creeps up although nothing leaks: over a 40k-step soak of
one env config, 25 MB of RSS was freed memory that one ``malloc_trim(0)`` returned (bench/soak.py
measures it). :func:`trim_heap` is called once per reset; elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_UNSET = object()
_trim = _UNSET


def _load_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        fn = libc.malloc_trim
    except (OSError, AttributeError):  # musl and other C libraries have no malloc_trim
        return None
    fn.argtypes, fn.restype = [ctypes.c_size_t], ctypes.c_int
    return fn


def trim_heap() -> bool:
    """Return freed heap pages to the OS; ``True`` if the C library did release memory."""
    global _trim
    if _trim is _UNSET:
        _trim = _load_trim()
    return bool(_trim(0)) if _trim is not None else False
