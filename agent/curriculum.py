"""A training curriculum as data: stages of environments, each with an advance criterion and a cap.

Paper section 3.5: one policy, its joint 180-action coupling fixed throughout, carried from stage to
stage (same weights, optimizer and replay); only the environments change. A curriculum file::

    train_preset: avsn                 # train_presets.yaml: model size, batch, ratio, CNN, threads
    env_modules: [avsn.envs]           # modules that register the environment ids
    env_kwargs: {heat: attention}      # shared by every stage
    stages:
      - name: goals
        env: avsn/Inspection-v0
        env_kwargs: {density_scale: 0.3, num_pedestrians: 0}
        advance: {success: {attempts: 40, at_least: 0.6}}   # or {plateau: {...}}
        max_steps: 150000
        learner_threads: 2             # optional: the learner's torch threads in this stage
        guide: {policy: goal_seek_scan, envs: 1}   # optional: a scripted guide drives env 0 (.guide)

A stage ends when its criterion holds or after ``max_steps`` env steps; both are written to the
run's ``curriculum.json`` with the step and the reason. A stage marked ``branch: true`` keeps the
training state at its end in ``branches/<k>_<name>/``; another curriculum (an ablation) with
``start_from:`` that folder continues from it through its own stages. Criteria:

- ``success``: of the last ``attempts`` goal attempts in this stage (goal reached or 207 s timeout),
  at least ``at_least`` reached;
- ``plateau``: the mean reward per env step over the last ``window_steps`` improved by less than
  ``min_gain`` over the window before (after at least ``min_steps`` in the stage).

:func:`load_curriculum` checks everything before a run starts: unknown keys (by key path), an
unknown environment id, a keyword the environment does not take, a stage without a criterion.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from avsn.config import ConfigError, from_dict

from .guide import GuideConfig, GuideError, check_guide
from .train_config import TrainConfig


class CurriculumError(ValueError):
    """A curriculum file that cannot run (names the file, the stage and what is wrong)."""


@dataclass(frozen=True)
class SuccessCriterion:
    attempts: int = 40
    at_least: float = 0.6


@dataclass(frozen=True)
class PlateauCriterion:
    window_steps: int = 20_000
    min_gain: float = 0.002
    min_steps: int = 40_000


@dataclass(frozen=True)
class Advance:
    success: SuccessCriterion | None = None
    plateau: PlateauCriterion | None = None


@dataclass(frozen=True)
class Stage:
    name: str
    env: str
    max_steps: int
    advance: Advance = field(default_factory=Advance)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    # keep the training state at the end of this stage (branches/<k>_<name>/) for runs that
    # start from it (a curriculum's start_from)
    branch: bool = False
    # the learner's torch threads in this stage (default: the train preset's ``threads``): a stage
    # whose environments leave a core idle (no attention model) lends it to the learner
    learner_threads: int | None = None
    # a scripted policy that drives environments 0 .. envs-1 of this stage (demonstrations in the
    # replay; kept out of the criterion and the learning curve: agent/guide.py)
    guide: GuideConfig | None = None


@dataclass(frozen=True)
class Curriculum:
    stages: list[Stage]
    train_preset: str = "avsn"
    env_modules: list[str] = field(default_factory=list)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    # TrainConfig fields over the preset (e.g. envs, replay_size), then DreamerConfig --set strings
    train: dict[str, Any] = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)
    # a branch folder of another run (RUN/branches/<k>_<name>): this run starts from its training
    # state (weights, optimizer, replay, counters) and goes through its own stages from there
    start_from: str | None = None

    def stage_kwargs(self, stage: Stage) -> dict[str, Any]:
        return {**self.env_kwargs, **stage.env_kwargs}


def train_presets() -> dict[str, dict]:
    """The training presets of ``train_presets.yaml`` (name -> TrainConfig fields)."""
    return yaml.safe_load(resources.files("avsn.agent").joinpath("train_presets.yaml").read_text())


def _accepted_kwargs(env_id: str) -> set[str] | None:
    """The keywords the environment's constructor takes (None: it takes any)."""
    entry = gym.spec(env_id).entry_point
    if isinstance(entry, str):
        module, _, name = entry.partition(":")
        entry = getattr(importlib.import_module(module), name)
    params = inspect.signature(entry).parameters.values()
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return {p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}


def check_curriculum(cur: Curriculum, source: str) -> None:
    if not cur.stages:
        raise CurriculumError(f"{source}: stages: expected at least one stage")
    if cur.train_preset not in train_presets():
        known = ", ".join(train_presets())
        raise CurriculumError(f"{source}: train_preset: unknown preset {cur.train_preset!r} (known: {known})")
    for name in cur.env_modules:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise CurriculumError(f"{source}: env_modules: cannot import {name!r} ({e})") from e
    if cur.start_from is not None and not (Path(cur.start_from) / "checkpoint.pt").is_file():
        raise CurriculumError(
            f"{source}: start_from: {cur.start_from} holds no checkpoint.pt (a run's branches/ folder)"
        )
    names = [s.name for s in cur.stages]
    if len(set(names)) != len(names):
        raise CurriculumError(f"{source}: stages: stage names must be unique, got {names}")
    for i, st in enumerate(cur.stages):
        where = f"{source}: stages[{i}] ({st.name})"
        if st.env not in gym.registry:
            raise CurriculumError(f"{where}: env: unknown environment {st.env!r}")
        accepted = _accepted_kwargs(st.env)
        unknown = sorted(set(cur.stage_kwargs(st)) - accepted) if accepted is not None else []
        if unknown:
            raise CurriculumError(
                f"{where}: env_kwargs: {st.env} takes no {', '.join(map(repr, unknown))} "
                f"(it takes {', '.join(sorted(accepted))})"
            )
        if st.advance.success is None and st.advance.plateau is None:
            raise CurriculumError(f"{where}: advance: give a criterion (success or plateau)")
        if st.max_steps <= 0:
            raise CurriculumError(f"{where}: max_steps: expected a positive step cap, got {st.max_steps}")
        if st.guide is not None:
            envs = {**train_presets()[cur.train_preset], **cur.train}.get("envs", TrainConfig().envs)
            try:
                check_guide(st.guide, envs)
            except GuideError as e:
                raise CurriculumError(f"{where}: {e}") from None
        if st.learner_threads is not None and st.learner_threads < 1:
            raise CurriculumError(
                f"{where}: learner_threads: expected a positive thread count, got {st.learner_threads}"
            )


def load_curriculum(path: str | Path) -> Curriculum:
    """Read and check a curriculum file (:class:`CurriculumError` or ``ConfigError`` on bad input)."""
    path = Path(path)
    if not path.is_file():
        raise CurriculumError(f"{path}: no such curriculum file")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ConfigError("", "expected a mapping with 'stages'", str(path))
    cur = from_dict(Curriculum, data, source=str(path))
    check_curriculum(cur, str(path))
    return cur


def criterion_met(
    adv: Advance, outcomes: list[int], reward_log: list[tuple[int, float]], stage_steps: int
) -> str | None:
    """Why the stage may end now (a sentence), or None. ``outcomes``: this stage's goal attempts
    (1 reached, 0 timed out); ``reward_log``: (stage env steps, cumulative reward) samples."""
    s = adv.success
    if s is not None and len(outcomes) >= s.attempts:
        rate = sum(outcomes[-s.attempts :]) / s.attempts
        if rate >= s.at_least:
            return f"success {rate:.2f} >= {s.at_least} over the last {s.attempts} goal attempts"
    p = adv.plateau
    if p is not None and stage_steps >= max(p.min_steps, 2 * p.window_steps):
        now_steps, now_total = reward_log[-1]
        mid = _sample_at(reward_log, now_steps - p.window_steps)
        old = _sample_at(reward_log, now_steps - 2 * p.window_steps)
        if mid is not None and old is not None:
            recent = (now_total - mid[1]) / max(1, now_steps - mid[0])
            before = (mid[1] - old[1]) / max(1, mid[0] - old[0])
            if recent - before < p.min_gain:
                return (
                    f"plateau: reward per step {recent:.4f} over the last {p.window_steps} steps vs "
                    f"{before:.4f} before (gain < {p.min_gain})"
                )
    return None


def _sample_at(log: list[tuple[int, float]], steps: int) -> tuple[int, float] | None:
    """The last sample at or before ``steps``."""
    best = None
    for s, v in log:
        if s <= steps:
            best = (s, v)
    return best
