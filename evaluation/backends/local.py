"""The default backend: a pool of spawned worker processes on this machine (no Ray)."""

from __future__ import annotations

import multiprocessing as mp
import queue
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from avsn.runtime import semaphores

from ..units import EvalSettings, Unit, _init_worker, _run_unit_star


class LocalBackend:
    """``workers`` spawned processes, each with one environment and one policy at a time."""

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    def run_units(
        self, units: Sequence[Unit], settings: EvalSettings, on_steps: Callable[[int], Any]
    ) -> Iterator[dict[str, Any]]:
        ctx = mp.get_context("spawn")
        q = ctx.Queue()

        def drain() -> None:
            while True:
                try:
                    _, n = q.get_nowait()
                except queue.Empty:
                    return
                on_steps(n)

        with ctx.Pool(self.workers, initializer=_init_worker, initargs=(q,)) as pool:
            semaphores.record(q, pool)  # named semaphores: swept by the next run if we are killed
            pending = pool.imap_unordered(_run_unit_star, [(u, settings) for u in units])
            remaining = len(units)
            while remaining:
                try:
                    summary = pending.next(timeout=0.5)
                except mp.TimeoutError:
                    drain()
                    continue
                remaining -= 1
                drain()
                yield summary
        drain()
