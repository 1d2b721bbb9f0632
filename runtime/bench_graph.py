"""The benchmark graph: a test-pattern source, relays and a sink, real traffic for the runtime.

It runs before the simulator and perception exist, so the supervisor, the commands and the latency
benchmark have something to move. The source writes a moving pattern whose every pixel is a known
function of the frame id (``(x + 2y + 85c + 3k) mod 256``), stamped with ``capture_ns`` at the
moment it is made; relays copy it through, carrying ``capture_ns`` and ``frame_id``; the sink
checks the pattern, measures capture-to-sink latency and answers each frame in its ``answer``
block (so the graph exercises the lockstep clock exactly as sim -> ... -> rl -> sim will).
The image size is the shape of the source's output block, declared in the run config.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .role import Role
from .wiring import Wiring


def pattern_base(shape: tuple[int, ...]) -> np.ndarray:
    """Frame 0 of the test pattern: uint8 [H, W, C], (x + 2y + 85c) mod 256."""
    h, w, c = shape
    y, x, ch = np.ogrid[:h, :w, :c]
    return ((x + 2 * y + 85 * ch) % 256).astype(np.uint8)


def pattern(base: np.ndarray, frame_id: int) -> np.ndarray:
    """Frame ``frame_id`` of the pattern: uint8 addition wraps, which is the mod 256."""
    return base + np.uint8((3 * frame_id) % 256)


class TestPatternSource(Role):
    """Rate-driven source of ``image`` frames; the lockstep clock owner of the benchmark graph."""

    @dataclasses.dataclass(frozen=True)
    class Params:
        output: str = "bench_frame"
        answer: str = "bench_answer"  # lockstep: frame k+1 is made once this block answers k

    def __init__(self, ctx, params):
        super().__init__(ctx, params)
        self.wiring = Wiring(outputs=[params.output], answer=params.answer)

    def setup(self):
        shape = self.ctx.layout.blocks[self.params.output].fields["image"].shape
        self._base = pattern_base(shape)

    def step(self, inputs):
        image = pattern(self._base, self.frame_id)
        # stamped just before the write, like a camera driver stamping the exposure
        self.write(
            self.params.output, {"image": image}, capture_ns=time.monotonic_ns(), frame_id=self.frame_id
        )


class Relay(Role):
    """Copies its input block to its output block, keeping capture_ns and frame_id."""

    @dataclasses.dataclass(frozen=True)
    class Params:
        input: str
        output: str
        # a block fed back from downstream (like fusion reading r1_action), read as the latest
        # value: in lockstep it must not be waited for
        feedback: str | None = None

    def __init__(self, ctx, params):
        super().__init__(ctx, params)
        feedback = [params.feedback] if params.feedback else []
        self.wiring = Wiring(
            inputs=[params.input, *feedback],
            required=[params.input],
            outputs=[params.output],
            trigger=params.input,
            latest=feedback,
        )

    def step(self, inputs):
        s = inputs[self.params.input]
        self.write(self.params.output, s.data, capture_ns=s.capture_ns, frame_id=s.frame_id, valid=s.valid)


class Sink(Role):
    """Checks the pattern, measures capture-to-sink latency, answers each frame."""

    @dataclasses.dataclass(frozen=True)
    class Params:
        input: str
        answer: str = "bench_answer"
        verify: bool = True

    def __init__(self, ctx, params):
        super().__init__(ctx, params)
        self.wiring = Wiring(
            inputs=[params.input], required=[params.input], outputs=[params.answer], trigger=params.input
        )

    def setup(self):
        self.latencies_ms: list[float] = []
        self.frames = 0
        self.skipped = 0
        self.bad = 0
        self.last = -1
        self._base = None

    def step(self, inputs):
        s = inputs[self.params.input]
        latency_ms = (time.monotonic_ns() - s.capture_ns) * 1e-6
        img = s.data["image"]
        if self.params.verify:
            if self._base is None:
                self._base = pattern_base(img.shape)
            if not np.array_equal(img, pattern(self._base, s.frame_id)):
                self.bad += 1
        if self.last >= 0 and s.frame_id > self.last + 1:
            self.skipped += s.frame_id - self.last - 1
        self.last = s.frame_id
        self.frames += 1
        self.latencies_ms.append(latency_ms)
        self.write(
            self.params.answer,
            {
                "answered_frame_id": np.int64(s.frame_id),
                "latency_ms": np.float32(latency_ms),
                "frames_seen": np.int64(self.frames),
                "frames_skipped": np.int64(self.skipped),
                "verify_failures": np.int64(self.bad),
            },
            capture_ns=s.capture_ns,
            frame_id=s.frame_id,
        )

    def on_unusable_inputs(self, inputs, missing):
        # like rl's safety stop: publish "no meaningful answer" rather than nothing
        self.write(self.params.answer, None, valid=False, frame_id=max(self.last, 0))

    def teardown(self):
        if self.latencies_ms:
            p50, p99 = np.percentile(self.latencies_ms, [50, 99])
            self.log.info(
                "sink: %d frames, %d skipped, %d failed the pattern check; "
                "capture->sink p50 %.3f ms p99 %.3f ms",
                self.frames,
                self.skipped,
                self.bad,
                p50,
                p99,
            )
