"""The supervisor's record of one role process (its state, restarts and failures)."""

from __future__ import annotations

import collections
import dataclasses
import subprocess
from pathlib import Path

from .states import ChildState


@dataclasses.dataclass
class Child:
    name: str
    index: int
    config: object
    external: bool
    log_path: Path
    proc: subprocess.Popen | None = None
    state: ChildState = ChildState.PENDING
    started_at: float = 0.0
    restart_at: float = 0.0
    restarts: int = 0
    consecutive: int = 0
    failures: collections.deque = dataclasses.field(default_factory=collections.deque)
    last_reason: str = ""


def tail_of(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""
