"""pybullet without its banner: ``pybullet build time: ...`` is printed by its C code at import.

The banner goes to file descriptor 2 (stderr) through C stdio, so no Python setting hides it.
Every module of ours that uses pybullet imports it through :func:`import_pybullet`, which points
fds 1 and 2 at /dev/null for the import alone and flushes C stdio before pointing them back (on
a pipe a buffered line would otherwise come out later). An import error still raises as usual.
"""

from __future__ import annotations

import ctypes
import os
import sys
import types


def import_pybullet() -> types.ModuleType:
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(devnull, fd)
        import pybullet

        ctypes.CDLL(None).fflush(None)  # anything C buffered goes to /dev/null too
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
    return pybullet
