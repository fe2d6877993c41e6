"""Keep freed memory in the process heap during training (glibc only).

A learn round allocates and frees tens of MB of temporaries; between rounds, the 100 env
steps' small allocations let glibc trim the heap top or unmap the chunks, so the next
round faults the same pages in again (1,000-3,000 minor page faults per round, measured
in the prediction loop; none with this setting). Numerics are untouched: only where the
allocator takes memory from changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3


def keep_heap() -> bool:
    """Raise glibc's trim and mmap thresholds and its top pad; False where there is no
    glibc (macOS, musl) or it refuses, which only costs speed."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    settings = ((M_MMAP_THRESHOLD, 1 << 30), (M_TRIM_THRESHOLD, 1 << 34), (M_TOP_PAD, 1 << 28))
    return all(mallopt(key, value) == 1 for key, value in settings)
