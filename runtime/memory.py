"""Give freed heap memory back to the OS: glibc's ``malloc_trim`` through ctypes.

A role that allocates and frees many short-lived buffers (numpy temporaries, torch tensors in a
model's forward pass) leaves glibc's heaps fragmented: freed chunks stay mapped, and with one
arena per thread (torch's) the process's RSS creeps up over hours without any live object
growing. glibc also raises its mmap threshold to the size of every large block freed (up to 32
MiB), after which a model's multi-megabyte temporaries come from the heap instead of their own
mappings. The supervisor starts roles with ``MALLOC_ARENA_MAX=2`` (fewer arenas to fragment) and
``MALLOC_MMAP_THRESHOLD_=131072`` (a fixed threshold: blocks of 128 KiB and more are mmapped and
unmapped when freed), unless the user set them, and the role loop calls :func:`trim` every
:data:`TRIM_PERIOD_S`. ``python -m avsn.benchmarks.attention_memory`` measures what each does.
"""

from __future__ import annotations

import ctypes
import ctypes.util

TRIM_PERIOD_S = 30.0
# defaults for role processes; the user's environment wins
ROLE_ENV = {"MALLOC_ARENA_MAX": "2", "MALLOC_MMAP_THRESHOLD_": "131072"}


def _load():
    name = ctypes.util.find_library("c")
    try:
        fn = ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError, TypeError):
        return None  # not glibc (musl, macOS): nothing to trim with
    fn.argtypes = [ctypes.c_size_t]
    fn.restype = ctypes.c_int
    return fn


_malloc_trim = _load()


def trim() -> bool:
    """Release free heap pages at the top and inside glibc's arenas; True when some were released."""
    return bool(_malloc_trim(0)) if _malloc_trim is not None else False
