"""What a dead run leaves behind and what ``avsn-supervisor clean`` may remove of it.

Segments: a run with a manifest is dead when its supervisor pid is; segments without a manifest
(left by a test or a benchmark that was killed) are removed only when no live process maps them.
Only segments this user owns are touched (another user's are not ours to remove).

Run directories: the supervisor writes ``run.json`` into its run dir when the run starts
(``owner_uid``, host, supervisor pid) and records the run's ``outcome`` when it ends. ``clean``
removes a directory only when that file says this user on this host made it and the run
ended ``clean``; a run that failed, or whose supervisor was killed (no outcome), keeps its
directory and the role logs the error messages pointed to. Anything else under the runs folder
(no ``run.json``: another tool's or another job's) is left alone.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import socket
from pathlib import Path

from . import manifest as mf
from .shm import SHM_DIR, list_segments, pid_alive, run_ids_in_shm, unlink_segment

RUN_RECORD = "run.json"


def segments_in_use(names: list[str]) -> set[str]:
    """Which of these /dev/shm names some live process has mapped (scans /proc/*/maps)."""
    wanted = {f"/dev/shm/{n}" for n in names}
    used = set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps") as f:
                for line in f:
                    path = line.rstrip("\n").split(maxsplit=5)[-1] if line.count(" ") >= 5 else ""
                    path = path.removesuffix(" (deleted)")
                    if path in wanted:
                        used.add(path[len("/dev/shm/") :])
        except OSError:
            continue
    return used


def sweep_dead_runs() -> list[str]:
    """Unlink the segments of every run whose supervisor is dead; returns what was removed.

    A run with a manifest is dead when its supervisor pid is. Segments without a manifest (left by
    a test or a benchmark that was killed) are removed only if no live process maps them.
    """
    removed = []
    for run_id in run_ids_in_shm():
        names = [n for n in list_segments(run_id) if _owned(n)]
        if not names:
            continue
        try:
            m = mf.read_manifest(run_id)
            dead = not pid_alive(int(m.get("supervisor_pid", 0)))
            candidates = names if dead else []
        except (mf.ManifestError, ValueError):
            dead = True
            in_use = segments_in_use(names)
            candidates = [n for n in names if n not in in_use]
        for name in candidates:
            if unlink_segment(name):
                removed.append(name)
        if dead:
            with contextlib.suppress(ValueError):
                mf.remove_manifest(run_id)
    return removed


def _owned(name: str) -> bool:
    try:
        return (SHM_DIR / name).stat().st_uid == os.getuid()
    except OSError:
        return False


def write_run_record(run_dir: Path, supervisor_pid: int, outcome: str | None = None) -> None:
    """``run.json``: who made this run dir, and (at the end) how the run ended."""
    path = run_dir / RUN_RECORD
    record = {"owner_uid": os.getuid(), "host": socket.gethostname(), "supervisor_pid": supervisor_pid}
    if outcome is not None:
        record["outcome"] = outcome
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record))
    os.replace(tmp, path)


@dataclasses.dataclass
class CleanReport:
    segments: list[str] = dataclasses.field(default_factory=list)
    removed_dirs: list[Path] = dataclasses.field(default_factory=list)
    kept_failed: list[Path] = dataclasses.field(default_factory=list)  # their logs are kept
    not_ours: list[Path] = dataclasses.field(default_factory=list)


def clean_runs() -> CleanReport:
    """Sweep dead runs' segments, remove the dirs of our runs that ended cleanly (module doc)."""
    report = CleanReport(segments=sweep_dead_runs())
    root = mf.runs_root()
    if not root.is_dir():
        return report
    live = {m["run_id"] for m in mf.live_runs()}
    for d in sorted(root.iterdir()):
        if not d.is_dir() or d.name in live or list_segments(d.name):
            continue
        try:
            record = json.loads((d / RUN_RECORD).read_text())
        except (OSError, ValueError):
            report.not_ours.append(d)
            continue
        if record.get("owner_uid") != os.getuid() or record.get("host") != socket.gethostname():
            report.not_ours.append(d)
        elif pid_alive(int(record.get("supervisor_pid", 0))) and "outcome" not in record:
            continue  # starting right now (no manifest yet)
        elif record.get("outcome") == "clean":
            mf.remove_run_dir(d.name)
            report.removed_dirs.append(d)
        else:
            report.kept_failed.append(d)
    return report
