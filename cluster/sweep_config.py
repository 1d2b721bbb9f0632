"""The sweep file of ``avsn-sweep``: conditions x seeds, and the command each job runs.

    seeds: [0, 1, 2]
    max_retries: 2                      # reruns of a job that exited non-zero or whose node died
    command: ["{python}", "-m", "avsn.train_cli", "curriculum", "--config", "{config}", "--logdir",
              "{logdir}", "--seed", "{seed}", "--device", "{device}", "--no-progress", "{overrides}"]
    conditions:
      - name: active_vision             # the folder ROOT/<name>/seed<k>
        config: configs/curriculum/active_vision.yaml   # relative to this file's folder
        set: ["train.batch_size=16"]    # each becomes "--set key=value" where {overrides} stands
        device: gpu                     # cpu | gpu (the job asks Ray for one GPU; {device} is cuda)
        cpus: 4                         # CPUs the job asks Ray for

``command`` is the template of every job's argument list (default: the curriculum command above;
``--no-progress`` because a job's output goes to a log file, its progress to ``progress.json``).
Its fields: ``{python}`` (the running node's interpreter), ``{config}`` (absolute path), ``{logdir}``,
``{seed}``, ``{device}`` (``cpu`` or ``cuda``), ``{condition}``; an item that is exactly
``{overrides}`` expands into ``--set KEY=VALUE`` pairs, one per ``set`` entry. The command must
resume from its ``--logdir`` when rerun and keep ``<logdir>/progress.json`` up to date
(:mod:`avsn.cluster.sweep_status` reads it).
"""

from __future__ import annotations

import dataclasses
import re
import string
from pathlib import Path
from typing import Literal

from avsn.config import ConfigError, load_yaml

DEFAULT_COMMAND = (
    "{python}", "-m", "avsn.train_cli", "curriculum", "--config", "{config}", "--logdir", "{logdir}",
    "--seed", "{seed}", "--device", "{device}", "--no-progress", "{overrides}",
)  # fmt: skip
FIELDS = frozenset({"python", "config", "logdir", "seed", "device", "condition"})
OVERRIDES = "{overrides}"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclasses.dataclass(frozen=True)
class ConditionSpec:
    name: str
    config: str
    set: list[str] = dataclasses.field(default_factory=list)  # "key=value" overrides
    device: Literal["cpu", "gpu"] = "cpu"
    cpus: float = 1.0

    def __post_init__(self):
        if not _NAME.match(self.name):
            raise ValueError(f"condition name {self.name!r}: expected letters, digits, '_', '.', '-' only")
        if self.cpus <= 0:
            raise ValueError(f"condition {self.name!r}: cpus must be > 0, got {self.cpus}")
        bad = [s for s in self.set if "=" not in s]
        if bad:
            raise ValueError(f"condition {self.name!r}: set entries must be KEY=VALUE, got {bad}")


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    conditions: list[ConditionSpec]
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    command: list[str] = dataclasses.field(default_factory=lambda: list(DEFAULT_COMMAND))
    max_retries: int = 2

    def __post_init__(self):
        if not self.conditions:
            raise ValueError("conditions: expected at least one condition")
        names = [c.name for c in self.conditions]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"conditions: names must be unique, repeated: {dup}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds: expected distinct seeds, got {self.seeds}")
        if not self.command:
            raise ValueError("command: expected a non-empty argument list")
        for item in self.command:
            if item == OVERRIDES:
                continue
            used = {f for _, f, _, _ in string.Formatter().parse(item) if f is not None}
            unknown = sorted(used - FIELDS)
            if unknown:
                raise ValueError(
                    f"command item {item!r}: unknown field(s) {unknown} "
                    f"(known: {sorted(FIELDS)} and a lone {OVERRIDES})"
                )
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")


def load_sweep(path: str | Path) -> SweepConfig:
    """The sweep file at ``path``, its condition configs made absolute (relative to the file's folder)."""
    path = Path(path).resolve()
    cfg = load_yaml(SweepConfig, path)
    conds = []
    for i, c in enumerate(cfg.conditions):
        config = (path.parent / c.config).resolve()
        if not config.is_file():
            raise ConfigError(f"conditions[{i}].config", f"no such file: {config}", str(path))
        conds.append(dataclasses.replace(c, config=str(config)))
    return dataclasses.replace(cfg, conditions=conds)
