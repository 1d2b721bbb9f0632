"""Busy processes for measuring under load (``--load N``): each spins on a core until stopped."""

from __future__ import annotations

import os
import subprocess
import sys


class BusyLoad:
    """``with BusyLoad(4):`` four pure-Python busy loops at normal priority, killed at exit."""

    def __init__(self, n: int):
        self.n = n
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> BusyLoad:
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()


def load_average() -> float:
    return os.getloadavg()[0]
