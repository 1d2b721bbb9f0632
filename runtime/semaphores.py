"""Named POSIX semaphores that a killed process of ours leaves in /dev/shm, and their removal.

multiprocessing's spawn and forkserver contexts give every Lock, Semaphore, Queue and Pool named
semaphores (``/dev/shm/sem.mp-XXXXXXXX``: children open them by name). A process that exits
normally unlinks them, and so does multiprocessing's resource tracker when its parent is killed;
but ``killpg(SIGKILL)`` (a killed job, Ctrl-\\, a test's cleanup) takes the tracker down with
the rest and the names stay forever. Nothing else can tell whose they are, so a process of ours
that makes them writes their names down first (:func:`record`), keyed by its pid and start time;
:func:`sweep` (run by ``avsn-supervisor clean``, the supervisor's start and ``avsn-eval run``)
unlinks the names of records whose process is gone, and :func:`forget` drops a record at a
normal exit.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from multiprocessing.synchronize import SemLock
from pathlib import Path
from typing import Any


def records_dir() -> Path:
    return Path(tempfile.gettempdir()) / f"avsn-{os.getuid()}" / "semaphores"


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks (tells a reused pid from the one recorded)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def semaphore_names(*objects: Any, depth: int = 3) -> list[str]:
    """The names of the named semaphores inside multiprocessing objects (a Pool, a Queue, ...)."""
    names: list[str] = []
    seen: set[int] = set()

    def visit(obj: Any, d: int) -> None:
        if id(obj) in seen or d < 0:
            return
        seen.add(id(obj))
        if isinstance(obj, SemLock):
            name = getattr(obj._semlock, "name", None)
            if name:
                names.append(name)
            return
        if isinstance(obj, (list, tuple)):
            for item in obj:
                visit(item, d - 1)
            return
        attrs = getattr(obj, "__dict__", None)
        if attrs and type(obj).__module__.startswith("multiprocessing"):
            for value in attrs.values():
                visit(value, d - 1)

    for obj in objects:
        visit(obj, depth)
    return sorted(set(names))


def record(*objects: Any) -> Path:
    """Write down the semaphore names of ``objects`` for this process (call right after making them)."""
    d = records_dir()
    d.mkdir(parents=True, exist_ok=True)
    pid = os.getpid()
    path = d / f"{pid}.json"
    names = semaphore_names(*objects)
    with contextlib.suppress(OSError, ValueError):
        names = sorted(set(names) | set(json.loads(path.read_text())["names"]))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"pid": pid, "start": _start_time(pid), "names": names}))
    os.replace(tmp, path)
    return path


def forget() -> None:
    """This process is exiting normally (its semaphores are unlinked by multiprocessing)."""
    with contextlib.suppress(FileNotFoundError):
        (records_dir() / f"{os.getpid()}.json").unlink()


def sweep() -> list[str]:
    """Unlink the semaphores recorded by processes that are gone; returns the names removed."""
    import _multiprocessing

    removed: list[str] = []
    d = records_dir()
    if not d.is_dir():
        return removed
    for path in sorted(d.glob("*.json")):
        try:
            rec = json.loads(path.read_text())
            pid, start, names = int(rec["pid"]), rec.get("start"), list(rec["names"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if start is not None and _start_time(pid) == start:
            continue  # still running
        for name in names:
            try:
                _multiprocessing.sem_unlink(name)
                removed.append(name)
            except FileNotFoundError:
                pass  # unlinked at exit, or by the resource tracker
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    return removed
