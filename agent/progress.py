"""What a training run shows while it runs, and how it stops when asked.

- :func:`progress_text`: the progress bar's text (env steps, updates, both rates, latest return);
  :class:`RateMeter` gives the rates over the last seconds, so the line moves between log points.
- :class:`StopRequest`: SIGINT and SIGTERM set a flag instead of raising in the middle of an update;
  the loop checks it between iterations, saves a checkpoint and exits 0.
"""

from __future__ import annotations

import signal
import time
from collections import deque


def progress_text(
    env_steps: int, updates: int, env_rate: float, update_rate: float, last_return: float | None
) -> str:
    """e.g. ``env 12,345 (24.1/s) | upd 1,203 (0.80/s) | ret 3.21`` (``ret -`` before any episode)."""
    ret = "-" if last_return is None else f"{last_return:.2f}"
    return f"env {env_steps:,} ({env_rate:.1f}/s) | upd {updates:,} ({update_rate:.2f}/s) | ret {ret}"


class RateMeter:
    """Rates of two counters over a sliding window of ``window_s`` seconds."""

    def __init__(self, window_s: float = 30.0, clock=time.monotonic):
        self.window_s, self.clock = window_s, clock
        self.samples: deque[tuple[float, int, int]] = deque()

    def add(self, a: int, b: int) -> tuple[float, float]:
        now = self.clock()
        self.samples.append((now, a, b))
        while len(self.samples) > 2 and now - self.samples[1][0] >= self.window_s:
            self.samples.popleft()
        t0, a0, b0 = self.samples[0]
        dt = now - t0
        return ((a - a0) / dt, (b - b0) / dt) if dt > 0 else (0.0, 0.0)


class StopRequest:
    """While active, SIGINT/SIGTERM only set :attr:`signal_name`; the previous handlers come back on exit."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signal_name: str | None = None
        self._old: dict[int, object] = {}

    def __bool__(self) -> bool:
        return self.signal_name is not None

    def _handle(self, signum, _frame) -> None:
        self.signal_name = signal.Signals(signum).name

    def __enter__(self) -> StopRequest:
        for s in self.SIGNALS:
            self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
