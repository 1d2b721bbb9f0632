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
import dataclasses
import os
import re
import sys
import tempfile

TRIM_PERIOD_S = 30.0
# defaults for role processes; the user's environment wins
ROLE_ENV = {"MALLOC_ARENA_MAX": "2", "MALLOC_MMAP_THRESHOLD_": "131072"}


class _MallInfo2(ctypes.Structure):
    # glibc's struct mallinfo2 (2.33+): every field a size_t, summed over all arenas
    _fields_ = [
        (n, ctypes.c_size_t)
        for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
                  "fordblks", "keepcost")
    ]  # fmt: skip


def _load():
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        fn = libc.malloc_trim
    except (OSError, AttributeError, TypeError):
        return None, None  # not glibc (musl, macOS): nothing to trim with
    fn.argtypes = [ctypes.c_size_t]
    fn.restype = ctypes.c_int
    info = getattr(libc, "mallinfo2", None)  # glibc < 2.33 has only the int-sized mallinfo
    if info is not None:
        info.argtypes = []
        info.restype = _MallInfo2
    return fn, info


_malloc_trim, _mallinfo2 = _load()


def trim() -> bool:
    """Release free heap pages at the top and inside glibc's arenas; True when some were released."""
    return bool(_malloc_trim(0)) if _malloc_trim is not None else False


@dataclasses.dataclass(frozen=True)
class HeapStats:
    """glibc's view of this process's malloc heap (all arenas), in MB.

    ``in_use_mb`` grows with live allocations (Python objects, C buffers: a leak); ``free_mb`` with
    freed chunks the heap keeps (fragmentation); ``mmapped_mb`` is the large blocks that have their
    own mappings (model temporaries while a model runs)."""

    in_use_mb: float  # uordblks
    free_mb: float  # fordblks
    mmapped_mb: float  # hblkhd


def heap_stats() -> HeapStats | None:
    """The heap's in-use / free / mmapped bytes now; None where glibc has no ``mallinfo2``."""
    if _mallinfo2 is None:
        return None
    m = _mallinfo2()
    mb = 1.0 / (1024 * 1024)
    return HeapStats(m.uordblks * mb, m.fordblks * mb, m.hblkhd * mb)


RSS_PARTS = ("VmRSS", "RssAnon", "RssFile", "RssShmem")


def rss_parts_mb(pid: int | str = "self") -> dict[str, float]:
    """VmRSS and its parts from ``/proc/PID/status`` in MB: RssAnon (heap, stacks, anonymous
    mappings), RssFile (mapped files: libraries' code and data), RssShmem (shared memory touched).
    Raises OSError when the process is gone."""
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key = line.split(":", 1)[0]
            if key in RSS_PARTS:
                out[key] = int(line.split()[1]) / 1024
    return out


@dataclasses.dataclass(frozen=True)
class PymallocStats:
    """CPython's small-object allocator (objects up to 512 B): its 1 MiB arenas are mmapped on their
    own, outside glibc's heap, and given back only when every object in them is gone, so a few
    long-lived objects spread over many arenas keep them all (fragmentation)."""

    arenas: int  # allocated now (1 MiB each)
    arenas_highwater: int
    arenas_reclaimed: int  # given back to the OS so far
    allocated_mb: float  # bytes in allocated blocks: the live small objects
    available_mb: float  # free blocks inside the arenas' pools


_PYMALLOC_KEYS = {
    "arenas allocated current": "arenas",
    "arenas highwater mark": "arenas_highwater",
    "arenas reclaimed": "arenas_reclaimed",
    "bytes in allocated blocks": "allocated_mb",
    "bytes in available blocks": "available_mb",
}


def pymalloc_stats() -> PymallocStats | None:
    """``sys._debugmallocstats()`` parsed (it writes to the C stderr, captured here for the moment
    of the call); None where the interpreter has no pymalloc or the function."""
    fn = getattr(sys, "_debugmallocstats", None)
    if fn is None:
        return None
    sys.stderr.flush()
    with tempfile.TemporaryFile(mode="w+") as tmp:
        saved = os.dup(2)
        try:
            os.dup2(tmp.fileno(), 2)
            fn()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read()
    return parse_pymalloc_stats(text)


def parse_pymalloc_stats(text: str) -> PymallocStats | None:
    got: dict[str, float] = {}
    for m in re.finditer(r"^# ([a-z ]+?)\s*=\s*([\d,]+)\s*$", text, re.MULTILINE):
        key = _PYMALLOC_KEYS.get(m.group(1))
        if key is not None and key not in got:
            value = int(m.group(2).replace(",", ""))
            got[key] = value / 2**20 if key.endswith("_mb") else value
    if len(got) != len(_PYMALLOC_KEYS):
        return None
    return PymallocStats(**got)
