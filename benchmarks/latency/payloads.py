"""The benchmark payloads: 64 B, the r1_observation and fisheye_frame layouts, 8 MiB."""

from __future__ import annotations

import os
import struct
import time

import numpy as np

from avsn.runtime.layout import build_block_spec, load_layout

HDR = struct.Struct("<qq")  # frame k, t0_ns at the start of every byte payload
MiB = 1 << 20


def payload_specs() -> dict[str, object]:
    layout = load_layout()
    return {
        "64B": build_block_spec("bench_64b", [("x", "uint8", (64,))], writer="bench", max_age_ms=1000),
        "r1_observation": layout.blocks["r1_observation"],
        "fisheye_frame": layout.blocks["fisheye_frame"],
        "8MiB": build_block_spec("bench_8mib", [("x", "uint8", (8 * MiB,))], writer="bench", max_age_ms=1000),
    }


def fill(spec) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    out = {}
    for f in spec.fields.values():
        raw = rng.integers(0, 255, size=f.nbytes, dtype=np.uint8)
        out[f.name] = (
            raw.view(f.dtype).reshape(f.shape) if f.dtype.kind != "b" else raw.astype(bool)[: f.nbytes]
        )
        if f.dtype.kind == "b":
            out[f.name] = out[f.name].reshape(f.shape)
    return out


def renamed(spec, name):
    fields = [(f.name, f.dtype.name, f.shape) for f in spec.fields.values()]
    return build_block_spec(name, fields, writer="bench", max_age_ms=1e6, slots=spec.slots)


def poll_waiter(strategy: str):
    if strategy == "spin":
        return lambda: None
    if strategy == "yield":
        return os.sched_yield
    return lambda: time.sleep(50e-6)


def stats(ns) -> dict:
    us = np.asarray(ns, np.float64) * 1e-3
    if us.size == 0:
        return {}
    p50, p99, p999 = np.percentile(us, [50, 99, 99.9])
    return {"p50": p50, "p99": p99, "p99.9": p999, "max": float(us.max())}
