"""Wall-clock timing for the benchmarks: one helper, so every bench warms up and times alike."""

from __future__ import annotations

import time
from collections.abc import Callable


def timed_runs(fn: Callable[[], object], runs: int, warmup: int = 0) -> list[float]:
    """Seconds of each of ``runs`` calls of ``fn``, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times
