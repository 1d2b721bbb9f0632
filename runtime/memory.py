"""Give freed heap memory back to the OS: glibc's ``malloc_trim`` through ctypes.

A role that allocates and frees many short-lived buffers (numpy temporaries, torch tensors in a
model's forward pass) leaves glibc's heaps fragmented: freed chunks stay mapped, and with one
arena per thread (torch's) the process's RSS creeps up over hours without any live object
growing. The supervisor starts roles with ``MALLOC_ARENA_MAX=2`` (fewer arenas to fragment,
unless the user set it) and the role loop calls :func:`trim` every :data:`TRIM_PERIOD_S`.
"""

from __future__ import annotations

import ctypes
import ctypes.util

TRIM_PERIOD_S = 30.0
ROLE_ENV = {"MALLOC_ARENA_MAX": "2"}  # defaults for role processes; the user's environment wins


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
