"""Atomic file writes: write beside the target, then rename, so a reader never sees half a file.

The one helper for the JSON manifests and summaries of datasets and evaluations (torch files have
:func:`avsn.checkpoint.save_atomic`). The temporary name carries the writer's pid, so concurrent
writers of the same file (evaluation workers) never share one; the last complete file wins.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def write_json_atomic(path: str | Path, data: Any, *, indent: int = 1, durable: bool = False) -> Path:
    """``json.dump(data)`` to ``path`` atomically; ``durable`` also fsyncs before the rename (a
    manifest that must name only episodes whose data is already on disk)."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=indent)
        if durable:
            f.flush()
            os.fsync(f.fileno())
    os.replace(tmp, path)
    return path
