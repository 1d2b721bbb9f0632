"""An opt-in memory diagnostic for role processes: ``AVSN_MEMTRACE=<seconds>[,figures]``.

With the variable set (in the environment of ``avsn-supervisor start``, which every role inherits),
each role loop starts :mod:`tracemalloc` after its setup and, every ``<seconds>``, logs to its role
log one line of figures and the allocation sites that grew most:

    memtrace 600 s: rss 297.1 MB (anon 170.2, file 118.1, shmem 9.5); heap in use 41.2, free 3.1,
    mmapped 0.0 MB; python live 2.31 MB (+0.02 since the baseline)
    memtrace   +12.4 KiB     +53 blocks  avsn/perception/...py:88 <- ...

That tells a leak from the allocator's behaviour: live Python memory (tracemalloc) and glibc's
heap in use grow with live objects; glibc's free heap grows with fragmentation; RssFile grows as
library code is paged in; RssShmem as more of the run's segments are touched. The baseline is the
first report's snapshot (after one period, so that first-step allocations do not count). Tracing
costs CPU on every Python allocation and memory of its own (a report takes about a second), and
it hides CPython's small-object allocator from ``sys._debugmallocstats``: with ``,figures`` the
loop does not trace and logs the figures only, pymalloc's arenas included, so that the memory
measured is the process's own (``AVSN_MEMTRACE=300,figures``).
"""

from __future__ import annotations

import logging
import os
import time
import tracemalloc
from collections.abc import Callable, Mapping

from . import memory

ENV = "AVSN_MEMTRACE"
TRACE_FRAMES = 8  # traceback depth kept per allocation: enough to see the caller in our code


class MemTraceError(ValueError):
    """``AVSN_MEMTRACE`` is not a positive number of seconds."""


FIGURES_ONLY = "figures"


def settings_from_env(environ: Mapping[str, str] = os.environ) -> tuple[float, bool] | None:
    """``(period_s, trace)`` from ``AVSN_MEMTRACE``, or None when it is unset or empty."""
    raw = environ.get(ENV, "").strip()
    if not raw:
        return None
    period_txt, _, mode = (x.strip() for x in raw.partition(","))
    try:
        period_s = float(period_txt)
    except ValueError:
        period_s = -1.0
    if not period_s > 0 or mode not in ("", FIGURES_ONLY):
        raise MemTraceError(
            f"{ENV} must be a number of seconds > 0 (the report period), optionally followed by "
            f"',{FIGURES_ONLY}' (no tracemalloc), got {raw!r}"
        )
    return period_s, mode != FIGURES_ONLY


def _ignored(traceback: tracemalloc.Traceback) -> bool:
    """The tracer's own snapshots and the import machinery: not the role's memory. (A check on the
    allocating frame: ``Snapshot.filter_traces`` runs fnmatch on every trace and takes seconds.)"""
    where = traceback[-1].filename
    return where == tracemalloc.__file__ or where.startswith("<frozen importlib")


class MemoryTrace:
    """Starts tracemalloc; :meth:`tick` (called once per role step) reports every ``period_s``."""

    def __init__(
        self,
        period_s: float,
        log: logging.Logger,
        top: int = 5,
        clock: Callable[[], float] = time.monotonic,
        trace: bool = True,
    ):
        if not period_s > 0:
            raise MemTraceError(f"the memtrace period must be > 0 s, got {period_s}")
        self.period_s = float(period_s)
        self.log = log
        self.top = int(top)
        self.clock = clock
        self._t0 = clock()
        self._next = self._t0 + self.period_s
        self._baseline: tracemalloc.Snapshot | None = None
        self._baseline_mb = 0.0
        self.reports = 0
        self.trace = trace
        if trace and not tracemalloc.is_tracing():
            tracemalloc.start(TRACE_FRAMES)

    def tick(self) -> bool:
        """Report when the period is up; True when it did."""
        now = self.clock()
        if now < self._next:
            return False
        self.report(now)
        self._next = self.clock() + self.period_s  # from the report's end: a report takes ~1 s
        return True

    def report(self, now: float | None = None) -> list[str]:
        """Log (and return) one figures line and the top growing allocation sites."""
        now = self.clock() if now is None else now
        snap = tracemalloc.take_snapshot() if self.trace else None
        live_mb = tracemalloc.get_traced_memory()[0] / 2**20
        if self._baseline is None:
            self._baseline, self._baseline_mb = snap, live_mb
        live_txt = (
            f"; python live {live_mb:.2f} MB ({live_mb - self._baseline_mb:+.2f} since the baseline)"
            if self.trace
            else ""
        )
        rss = memory.rss_parts_mb()
        heap = memory.heap_stats()
        heap_txt = (
            f"heap in use {heap.in_use_mb:.1f}, free {heap.free_mb:.1f}, mmapped {heap.mmapped_mb:.1f} MB"
            if heap is not None
            else "heap stats unavailable (not glibc 2.33+)"
        )
        py = memory.pymalloc_stats()
        py_txt = (
            f"; pymalloc {py.arenas} arenas (highwater {py.arenas_highwater}, reclaimed "
            f"{py.arenas_reclaimed}), {py.allocated_mb:.1f} MB in use, {py.available_mb:.1f} MB free"
            if py is not None
            else ""
        )
        lines = [
            f"memtrace {now - self._t0:.0f} s: rss {rss.get('VmRSS', 0):.1f} MB "
            f"(anon {rss.get('RssAnon', 0):.1f}, file {rss.get('RssFile', 0):.1f}, "
            f"shmem {rss.get('RssShmem', 0):.1f}); {heap_txt}{live_txt}{py_txt}"
        ]
        grown = []
        if snap is not None:
            diffs = snap.compare_to(self._baseline, "traceback")
            grown = [d for d in diffs if d.size_diff > 0 and not _ignored(d.traceback)][: self.top]
        for d in grown:
            where = " <- ".join(f"{_short(f.filename)}:{f.lineno}" for f in reversed(d.traceback[-3:]))
            lines.append(f"memtrace {d.size_diff / 1024:+9.1f} KiB {d.count_diff:+7d} blocks  {where}")
        for line in lines:
            self.log.info("%s", line)
        self.reports += 1
        return lines


def _short(path: str) -> str:
    """The file's last two path parts (the log lines stay readable)."""
    return "/".join(path.replace("\\", "/").split("/")[-2:])


def from_env(log: logging.Logger, environ: Mapping[str, str] = os.environ) -> MemoryTrace | None:
    """A :class:`MemoryTrace` when ``AVSN_MEMTRACE`` asks for one (raises MemTraceError on a bad value)."""
    settings = settings_from_env(environ)
    if settings is None:
        return None
    period_s, trace = settings
    return MemoryTrace(period_s, log, trace=trace)
