"""The center-view history the attention model reads: frames picked by time, not by count (paper
3.1: offsets {0, -0.5, -1.0, -1.5, -2.0} s).

A camera does not deliver frames on a perfect 10 Hz grid, and a process that runs the model at its
own rate must not assume it saw every frame. So each pushed frame carries its time, and
:meth:`FrameHistory.select` takes, for every offset, the frame whose time is nearest to
``newest + offset``; the history counts as full only when every pick lies within ``tolerance_s``
of its target time. The default, 0.075 s, is three quarters of a 10 Hz frame period: a jittery
camera still fills it, but 1.9 s of frames never pass for 2.0 s, and a dropped frame empties it
rather than shifting an offset by a whole period. The same class serves the
``attention_inference`` role (times from ``capture_ns``, or the frame clock in lockstep) and the
environment (sim time).
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

PAST_OFFSETS_S = (-2.0, -1.5, -1.0, -0.5, 0.0)  # oldest first, as the model reads them


class HistoryError(ValueError):
    """A frame was pushed out of time order or with the wrong shape."""


@dataclasses.dataclass(frozen=True)
class HistoryPick:
    times_s: tuple[float, ...]  # the chosen frames' times, oldest first
    rgb: np.ndarray  # uint8 [T,H,W,3]
    mask: np.ndarray  # uint8 [T,H,W]
    tags: tuple  # what the caller pushed with each chosen frame (e.g. frame_id, capture_ns)


class FrameHistory:
    def __init__(self, offsets_s=PAST_OFFSETS_S, tolerance_s: float = 0.075):
        offsets = tuple(float(o) for o in offsets_s)
        if not offsets or list(offsets) != sorted(offsets) or offsets[-1] != 0.0:
            raise HistoryError(f"offsets_s must be increasing and end at 0.0, got {offsets_s}")
        if tolerance_s <= 0:
            raise HistoryError(f"tolerance_s must be positive, got {tolerance_s}")
        self.offsets_s = offsets
        self.tolerance_s = float(tolerance_s)
        self._frames: collections.deque = collections.deque()  # (time_s, rgb, mask, tag)

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def newest_time_s(self) -> float | None:
        return self._frames[-1][0] if self._frames else None

    def clear(self) -> None:
        self._frames.clear()

    def push(self, time_s: float, rgb: np.ndarray, mask: np.ndarray, tag=None) -> None:
        if self._frames and time_s <= self._frames[-1][0]:
            raise HistoryError(
                f"frame time {time_s:.6f} s is not after the newest one ({self._frames[-1][0]:.6f} s); "
                "clear() the history when the clock restarts"
            )
        if rgb.ndim != 3 or mask.shape != rgb.shape[:2]:
            raise HistoryError(f"rgb must be [H,W,3] and mask [H,W] alike, got {rgb.shape} and {mask.shape}")
        self._frames.append((float(time_s), rgb, mask, tag))
        # keep one frame older than the oldest target: it may still be the nearest one
        oldest_needed = time_s + self.offsets_s[0] - self.tolerance_s
        while len(self._frames) > 1 and self._frames[1][0] <= oldest_needed:
            self._frames.popleft()

    def select(self) -> HistoryPick | None:
        """The frames nearest to ``newest + offset`` for every offset; None until each is within
        ``tolerance_s`` of its target time (the history is not full yet, or has a gap)."""
        if not self._frames:
            return None
        times = np.array([f[0] for f in self._frames])
        newest = times[-1]
        picks = []
        for off in self.offsets_s:
            target = newest + off
            i = int(np.argmin(np.abs(times - target)))
            if abs(times[i] - target) > self.tolerance_s:
                return None
            picks.append(i)
        frames = [self._frames[i] for i in picks]
        return HistoryPick(
            times_s=tuple(f[0] for f in frames),
            rgb=np.stack([f[1] for f in frames]),
            mask=np.stack([f[2] for f in frames]),
            tags=tuple(f[3] for f in frames),
        )
