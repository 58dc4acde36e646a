"""glibc heap settings for CPU training: large activation buffers are reused, not re-mapped."""

from __future__ import annotations

import ctypes
import ctypes.util

#: glibc ``mallopt`` parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def tune_cpu_allocator(threshold_bytes: int = 1 << 30) -> bool:
    """Keep large freed buffers in the glibc heap instead of returning them to the OS.

    The encoder's activations (tens of MB a batch) are otherwise ``mmap``-ed and page-
    faulted afresh on every step, which costs about a fifth of a CPU training step.
    Process-wide; call it once in a training or benchmark process, after the data are read:
    arrays allocated before keep mappings of their own, so a split freed later goes back to
    the OS instead of leaving a hole in the heap. Returns whether glibc accepted the
    settings (False on other C libraries, where it does nothing).
    """
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, threshold_bytes)) and bool(
        mallopt(_M_TRIM_THRESHOLD, threshold_bytes)
    )


def release_cpu_memory() -> bool:
    """Hand the heap's free pages back to the OS (glibc ``malloc_trim``).

    :func:`tune_cpu_allocator` keeps freed activation buffers for the next step; once
    training is over they only inflate the job's resident set, so the end of a job (the
    test pass, the checkpoint, the figure) runs on a trimmed heap. Returns whether glibc
    trimmed anything (False on other C libraries).
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"))
        return bool(libc.malloc_trim(0))
    except (OSError, AttributeError, TypeError):
        return False
