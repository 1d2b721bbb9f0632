"""Shared helpers of the runtime tests: unique run ids and a /dev/shm sweep that always runs."""

from __future__ import annotations

import os
import uuid

from avsn.runtime.shm import list_segments, unlink_segment


def unique_run_id(tag: str = "t") -> str:
    return f"{tag}{os.getpid()}-{uuid.uuid4().hex[:8]}"


def sweep(run_id: str) -> list[str]:
    """Unlink whatever a test left behind for ``run_id``; returns what was there."""
    left = list_segments(run_id)
    for name in left:
        unlink_segment(name)
    return left
