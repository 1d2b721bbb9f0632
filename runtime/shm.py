"""Named POSIX shared-memory segments without Python's resource tracker.

``multiprocessing.shared_memory.SharedMemory`` registers every segment it opens (even one it only
attaches to, on Python < 3.13) with the resource tracker, which unlinks it when *that* process exits
and prints "leaked shared_memory objects" warnings. In AVSN only the supervisor unlinks, and roles
come and go (restarts) while the run lives, so tracking would destroy live blocks. On 3.13+ we pass
``track=False``; before that we open the segment with the tracker's ``register`` call switched off
for the duration of the constructor (under a lock), which also avoids starting a tracker process per
role. Unlinking goes straight to ``shm_unlink`` for the same reason (``SharedMemory.unlink`` would
send an unregister for a name the tracker never saw).

Segment names are ``avsn.<run_id>.<block>`` (files under ``/dev/shm`` on Linux).
"""

from __future__ import annotations

import os
import re
import sys
import threading
from multiprocessing import resource_tracker
from multiprocessing.shared_memory import SharedMemory
from pathlib import Path

SHM_DIR = Path("/dev/shm")
PREFIX = "avsn."
RUN_ID_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_tracker_lock = threading.Lock()


def segment_name(run_id: str, block: str) -> str:
    return f"{PREFIX}{run_id}.{block}"


def check_run_id(run_id: str) -> str:
    if not isinstance(run_id, str) or not RUN_ID_RE.match(run_id):
        raise ValueError(f"bad run id {run_id!r} (expected 1-64 letters, digits, '_' or '-')")
    return run_id


def open_segment(name: str, create: bool, size: int = 0) -> SharedMemory:
    """Create (``create=True``, fails if it exists) or attach a segment, never tracked."""
    if sys.version_info >= (3, 13):
        return SharedMemory(name=name, create=create, size=size, track=False)
    with _tracker_lock:
        register = resource_tracker.register
        resource_tracker.register = lambda *args, **kwargs: None
        try:
            return SharedMemory(name=name, create=create, size=size)
        finally:
            resource_tracker.register = register


def unlink_segment(name: str) -> bool:
    """Remove a segment by name; ``False`` when it did not exist."""
    try:
        import _posixshmem

        _posixshmem.shm_unlink("/" + name)
        return True
    except FileNotFoundError:
        return False


def list_segments(run_id: str | None = None) -> list[str]:
    """Names of existing ``avsn.`` segments (of one run, or all)."""
    if not SHM_DIR.is_dir():
        return []
    prefix = PREFIX + (f"{run_id}." if run_id else "")
    return sorted(p.name for p in SHM_DIR.iterdir() if p.name.startswith(prefix))


def run_ids_in_shm() -> list[str]:
    """Run ids that own at least one segment."""
    ids = set()
    for name in list_segments():
        parts = name.split(".")
        if len(parts) >= 3:
            ids.add(parts[1])
    return sorted(ids)


def pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie is dead for our purposes
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True
