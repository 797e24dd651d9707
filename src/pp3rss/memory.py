"""How the ``pp3rss`` program's file commands ask the C library's allocator to keep memory.

A file command streams a motion in pieces of 8,192 samples (:mod:`pp3rss.pipeline`), and every
piece allocates the same arrays again: the pose, rate and acceleration blocks (8,192 x 6
doubles, 393 KB each), the kernels' outputs, check's 8,192 x 23 admissibility columns (1.5 MB
each).  glibc's malloc serves blocks above its mmap threshold (128 KB, raised only as such
blocks are freed) by ``mmap`` and returns them with ``munmap``, and trims the heap's free top
beyond 128 KB: each new piece then faults its pages in again, zeroed by the kernel.  With
the thresholds below only the start-up and the first pieces fault their pages in, and the
peak memory stays the same, since the pieces are all the same size (the measured counts are
in docs/performance.md).

This is a setting of the whole process, so the library never makes it on its own: the
``pp3rss`` program calls :func:`retain_freed_memory` before a file command, and a program
that streams long motions through :mod:`pp3rss.pipeline` may call it too.
"""
from __future__ import annotations

#: mallopt parameters (glibc's malloc.h)
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3

#: blocks up to this size come from the heap, not from mmap [bytes]: glibc's largest allowed
#: value on 64-bit systems (HEAP_MAX_SIZE / 2)
MMAP_THRESHOLD = 32 << 20

#: free memory at the heap's top kept for reuse, not returned to the system [bytes]
TRIM_THRESHOLD = 256 << 20


def retain_freed_memory() -> bool:
    """Ask the C library's allocator to keep freed blocks for reuse (module doc): mmap
    threshold :data:`MMAP_THRESHOLD`, trim threshold :data:`TRIM_THRESHOLD` (which also stops
    glibc from moving the mmap threshold itself).  True where both were accepted (glibc);
    False, changing nothing, where the C library has no ``mallopt`` (macOS, Windows, a
    static or missing libc) or refuses the values."""
    import ctypes
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    return mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1 and ok
