"""The line every run ends with: how many frames each role put out, and at what rate.

The rate is over the time since the role's first output (model loading and world building at
start are not frames), which is what ``--duration`` runs of different clocks can be compared by.
"""

from __future__ import annotations

import time


class FrameCounter:
    """Each role's first output block (its publish count survives restarts) and when it first grew."""

    def __init__(self, blocks: dict, children: list):
        self.outputs = {}
        for c in children:
            out = next(
                (b for n, b in blocks.items() if b.spec.writer == c.name and not n.startswith("status_")),
                None,
            )
            if out is not None:
                self.outputs[c.name] = out
        self.first: dict[str, tuple[float, int]] = {}

    def update(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        for name, b in self.outputs.items():
            if name not in self.first:
                n = b.publish_count
                if n:
                    self.first[name] = (now, n)

    def line(self, uptime_s: float, now: float | None = None) -> str:
        """``frames: sim 150 (10.0/s since its first), ... over 15.0 s``."""
        now = time.monotonic() if now is None else now
        parts = []
        for name, b in self.outputs.items():
            n = b.publish_count
            t0, n0 = self.first.get(name, (now, n))
            rate = (n - n0) / (now - t0) if now > t0 else 0.0
            parts.append(f"{name} {n} ({rate:.1f}/s)")
        if not parts:
            return ""
        return f"frames: {', '.join(parts)}; rates since each role's first output; run {uptime_s:.1f} s"


def failure_summary(children: list) -> str:
    """Every role that failed during the run (even once, then restarted), or "" when none did."""
    return "; ".join(
        f"role '{c.name}' failed {len(c.failures) or c.restarts} time(s) (last: {c.last_reason}); "
        f"log: {c.log_path}"
        for c in children
        if c.restarts or c.failures
    )
