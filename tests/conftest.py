"""Fixtures shared by every test module."""

from __future__ import annotations

import contextlib
import os

import pytest

TORCH_TEST_PREFIXES = ("test_agent", "test_attention", "test_persondet")


@pytest.fixture(autouse=True)
def one_torch_thread(request):
    """Tests of the torch parts (agent, attention model, person detector) run torch on one
    intra-op thread: on a shared 2-core machine two threads ran ~40x slower under load. Other
    tests do not import torch (runtime and sim do not need it)."""
    if not request.module.__name__.startswith(TORCH_TEST_PREFIXES):
        yield
        return
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _ppid(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return 0


class _ShmWatch:
    """The inodes of the /dev/shm files that processes of this session map, seen every second.

    On a shared machine other jobs create and leak entries too; what this session's own
    processes (pytest and its descendants) had mapped is what the final check holds us to.
    Inodes, not names: glibc's sem_open maps a temporary file and renames it, so /proc/PID/maps
    names a semaphore by its temporary name ("sem.XXXXXX (deleted)")."""

    def __init__(self):
        import threading

        self.me = os.getpid()
        self.seen: set[int] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _ours(self) -> list[int]:
        parents = {}
        for d in os.listdir("/proc"):
            if d.isdigit():
                parents[int(d)] = _ppid(int(d))
        out = []
        for pid in parents:
            p = pid
            while p > 1 and p != self.me:
                p = parents.get(p, 0)
            if p == self.me:
                out.append(pid)
        return out

    def scan(self) -> None:
        for pid in self._ours():
            try:
                with open(f"/proc/{pid}/maps") as f:
                    for line in f:
                        if "/dev/shm/" in line:
                            self.seen.add(int(line.split()[4]))
            except OSError:
                continue

    def _run(self) -> None:
        while not self._stop.wait(1.0):
            self.scan()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


@pytest.fixture(autouse=True, scope="session")
def dev_shm_left_as_found():
    """The suite leaves /dev/shm as it found it: no segment and no named semaphore (sem.mp-*) that
    a process of this session made outlives it. Left behind = new, not a live run's segment, and
    either seen mapped by this session's processes or a segment of a run id with pytest's pid."""
    from pathlib import Path

    from avsn.runtime.cleanup import segments_in_use

    shm = Path("/dev/shm")
    if not shm.is_dir():
        yield
        return
    before = {p.name for p in shm.iterdir()}
    watch = _ShmWatch()
    yield
    watch.stop()
    watch.scan()
    new = sorted({p.name for p in shm.iterdir()} - before)
    left = set(new) - segments_in_use(new)  # live runs of other jobs map their segments
    inodes = {}
    for name in left:
        with contextlib.suppress(OSError):
            inodes[name] = (shm / name).stat().st_ino
    ours = sorted(
        n
        for n, ino in inodes.items()
        if ino in watch.seen or (n.startswith("avsn.") and str(os.getpid()) in n)
    )
    assert not ours, f"the test suite left {len(ours)} entries in /dev/shm: {ours[:10]}"


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray (2 CPUs, no dashboard, workers' output not copied) for every Ray test of the
    session: starting Ray takes seconds. Skips where the ``ray`` extra is not installed."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="warning")
    yield ray
    ray.shutdown()
