"""Keep numpy's large temporary arrays on the heap instead of fresh mmap pages (glibc only).

A wavefront tracer allocates and frees many arrays of 0.1-10 MB per bounce. glibc serves blocks above
its mmap threshold with fresh mmap pages and returns them on free, so every temporary pays page faults
and zeroing; with two threads the faults also contend on the process's address-space lock. Measured
on the fibre benchmark scene: batches of 65536 rays ran 5x slower than batches of 16384 until the
thresholds were raised. :func:`tune` raises the mmap and trim thresholds once per process; memory
freed by a finished observation stays reserved for the next one (up to the trim threshold) instead of
going back to the system. Elsewhere than glibc it does nothing.
"""

import ctypes
import ctypes.util
import sys
import threading

_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_MMAP_THRESHOLD = 32 << 20  # glibc's largest accepted value on 64-bit
_TRIM_THRESHOLD = 512 << 20
_TOP_PAD = 64 << 20
_lock = threading.Lock()
_tuned = None


def tune():
    """Apply the thresholds (idempotent); returns True when glibc accepted them."""
    global _tuned
    with _lock:
        if _tuned is None:
            _tuned = _apply()
        return _tuned


def _apply():
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return all(mallopt(option, value) == 1 for option, value in (
        (_M_MMAP_THRESHOLD, _MMAP_THRESHOLD), (_M_TRIM_THRESHOLD, _TRIM_THRESHOLD), (_M_TOP_PAD, _TOP_PAD)))
