"""Keep freed CPU memory for reuse, so a CQL update's large temporaries do not page-fault every time.

PyTorch allocates CPU tensors with plain `malloc`. glibc hands blocks above its mmap threshold back to
the kernel when they are freed, and trims the top of the heap once more than twice that threshold is
free; the next tensor of the same size then faults in every one of its pages again. A CQL update on the
CPU creates and frees its [E, B * K, 512] activations (32 MB at batch 256) dozens of times: about
20,000 page faults per update (`benchmarks/bench_cql.py` measures the update rate with and without
this setting). Like PyTorch's CUDA caching allocator, we keep the memory:
blocks up to glibc's largest mmap threshold (32 MiB) come from the heap, and the heap is never trimmed,
so the process holds on to its peak heap size.

This changes the allocator of the whole process, so it is applied only where asked for (the CQL family's
`retain_cpu_memory` config field, on by default for CPU training) and only on glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

# mallopt parameters from glibc's <malloc.h>.
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_MAX = 32 * 1024 * 1024  # glibc refuses larger values on 64-bit systems
NEVER_TRIM = 2**31 - 1


@functools.cache
def retain_freed_cpu_memory() -> bool:
    """Tell glibc's malloc to keep freed blocks for reuse (once per process). False where not glibc."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        if not hasattr(libc, "gnu_get_libc_version"):
            return False
        return bool(libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX)) and bool(
            libc.mallopt(M_TRIM_THRESHOLD, NEVER_TRIM)
        )
    except OSError:
        return False
