"""The run config: which roles run, their parameters, the clock and the restart policy (YAML).

Loaded with the shared typed config system (avsn/config.py), so a typo is an error that names the
key. ``blocks`` adds block declarations (same form as shm_layout.yaml) for roles that are not part
of the AVSN pipeline, e.g. the benchmark graph's test-pattern frames.
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from avsn.config import ConfigError, load_yaml

from .sched import Scheduling


@dataclasses.dataclass(frozen=True)
class RestartPolicy:
    max_restarts: int = 5  # failures tolerated within window_s; one more stops the run
    window_s: float = 60.0
    backoff_initial_s: float = 0.2  # doubled per consecutive failure ...
    backoff_max_s: float = 5.0  # ... up to this
    healthy_after_s: float = 10.0  # running this long resets the backoff

    def __post_init__(self):
        if self.max_restarts < 0 or self.window_s <= 0 or self.backoff_initial_s < 0:
            raise ValueError("max_restarts >= 0, window_s > 0 and backoff_initial_s >= 0 are required")


@dataclasses.dataclass(frozen=True)
class RoleConfig:
    name: str  # instance name: status block status_<name>, writer name in the layout
    kind: str  # registry name (avsn.runtime.registry) or "package.module:Class"
    rate_hz: float = 10.0  # loop rate of rate-driven roles (sources); triggered roles follow input
    heartbeat_s: float = 0.2  # status written at least this often; hung after 2.5 periods
    startup_timeout_s: float = 30.0  # setup() may take this long before heartbeats are expected
    stop_timeout_s: float = 3.0  # after a stop request, then SIGTERM, then SIGKILL
    params: dict[str, Any] = dataclasses.field(default_factory=dict)
    # the rate its first output block should be written at (the status table marks a role below
    # 90 % of it with '<'); None: not checked
    expected_hz: float | None = None
    # how the role waits for an input: futex (sleep in the kernel until the write), or poll
    # (spin, yield, sleep: 50 us naps), e.g. for a baseline measurement
    wait: Literal["futex", "spin", "yield", "sleep"] = "futex"
    # how the kernel schedules the process (runtime/sched.py): fair (default, no privilege
    # needed), nice (a lower nice value) or fifo (SCHED_FIFO: preempts fair processes when woken)
    scheduling: Scheduling = dataclasses.field(default_factory=Scheduling)

    def __post_init__(self):
        if self.scheduling.policy == "fifo" and self.wait == "spin":
            # a spinning FIFO process never lets a fair one run on its core (until RT throttling)
            raise ValueError(f"role '{self.name}': scheduling.policy fifo with wait spin would hog a core")
        if self.expected_hz is not None and self.expected_hz <= 0:
            raise ValueError(f"role '{self.name}': expected_hz must be > 0, got {self.expected_hz}")
        if self.rate_hz <= 0:
            raise ValueError(f"role '{self.name}': rate_hz must be > 0, got {self.rate_hz}")
        if self.heartbeat_s <= 0:
            raise ValueError(f"role '{self.name}': heartbeat_s must be > 0, got {self.heartbeat_s}")


@dataclasses.dataclass(frozen=True)
class RunConfig:
    roles: list[RoleConfig]
    clock: Literal["realtime", "lockstep"] = "realtime"
    lockstep_tick_limit: int = -1  # lockstep: frames the clock owner emits (-1: unlimited)
    layout: str | None = None  # layout file; None: the packaged shm_layout.yaml
    blocks: dict[str, Any] = dataclasses.field(default_factory=dict)
    restart: RestartPolicy = dataclasses.field(default_factory=RestartPolicy)
    status_interval_s: float = 0.5  # live table refresh on a TTY (a plain snapshot every 5 s otherwise)

    def __post_init__(self):
        if not self.roles:
            raise ValueError("a run needs at least one role")
        names = [r.name for r in self.roles]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate role name '{dup[0]}'")


def default_run_config_path() -> Path:
    """The packaged default run config: the AVSN pipeline (sim, frame_acquisition, fusion, rl)."""
    return Path(str(resources.files("avsn.runtime") / "run_avsn.yaml"))


def load_run_config(path: str | Path | None) -> RunConfig:
    path = default_run_config_path() if path is None else Path(path)
    return load_yaml(RunConfig, path)


__all__ = [
    "ConfigError",
    "RestartPolicy",
    "RoleConfig",
    "RunConfig",
    "default_run_config_path",
    "load_run_config",
]
