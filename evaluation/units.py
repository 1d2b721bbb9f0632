"""One unit of the evaluation: what it is, where its files go, and running it (in any worker).

A unit is ``segment_minutes`` of one condition in one world for one seed (see
:mod:`avsn.evaluation.runner`). :func:`run_unit` is what every backend's worker calls; it stores
``units/<id>.npz`` (raw per-step records) and ``units/<id>.json`` (its summary) atomically.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from avsn.atomic import write_json_atomic

from .conditions import Condition, get_condition
from .records import StepRecorder, save_records

log = logging.getLogger(__name__)
CONTROL_HZ = 10
PROGRESS_EVERY = 200  # steps between progress messages from a worker


@dataclasses.dataclass(frozen=True)
class Unit:
    condition: str
    world: str
    seed: int
    segment: int
    steps: int
    slug: str

    @property
    def uid(self) -> str:
        return f"{self.slug}__{self.world}__s{self.seed}__k{self.segment:03d}"

    @property
    def episode_seed(self) -> int:
        return self.seed * 1000 + self.segment


@dataclasses.dataclass(frozen=True)
class EvalSettings:
    out_dir: str
    conditions: tuple[str, ...]
    worlds: tuple[str, ...]
    minutes: float
    seeds: tuple[int, ...]
    segment_minutes: float = 10.0
    workers: int = 1
    source: str = "env"  # "env" (AVSNEnv.step_command) or "sim" (sensor-only, no camera)
    world_seed: int = 0
    num_pedestrians: int | None = None  # None: the world's own
    density_scale: float | None = None
    checkpoints: tuple[tuple[str, str], ...] = ()  # (condition, checkpoint path)


def plan_units(settings: EvalSettings) -> tuple[list[Unit], dict[str, str]]:
    """Every unit of the plan, and the conditions that cannot run with the reason."""
    ckpt = dict(settings.checkpoints)
    total = round(settings.minutes * 60 * CONTROL_HZ)
    seg = round(settings.segment_minutes * 60 * CONTROL_HZ)
    if total <= 0 or seg <= 0:
        raise ValueError(f"minutes ({settings.minutes}) and segment_minutes must be > 0")
    units, missing = [], {}
    for name in settings.conditions:
        cond = get_condition(name, ckpt.get(name))
        if cond.policy is None:
            missing[name] = f"no policy yet: needs {cond.needs}"
            continue
        for world in settings.worlds:
            for seed in settings.seeds:
                for k, start in enumerate(range(0, total, seg)):
                    units.append(Unit(name, world, seed, k, min(seg, total - start), cond.slug))
    return units, missing


def unit_paths(out_dir: Path, unit: Unit) -> tuple[Path, Path]:
    base = Path(out_dir) / "units" / unit.uid
    return base.with_suffix(".npz"), base.with_suffix(".json")


def is_done(out_dir: Path, unit: Unit) -> bool:
    npz, meta = unit_paths(out_dir, unit)
    return npz.exists() and meta.exists()


# ---------------------------------------------------------------------- worker side
_progress: Any = None


def _init_worker(progress_queue) -> None:
    global _progress
    _progress = progress_queue
    # Ctrl-C reaches the whole process group: the parent alone handles it (it terminates the pool)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s [eval-worker] %(levelname)s %(message)s")


def _report(uid: str, steps: int) -> None:
    if _progress is not None:
        _progress.put((uid, steps))


def condition_unavailable() -> tuple[type[BaseException], ...]:
    """The failures that make a condition *missing* rather than fail the run: its checkpoint or
    weights file is absent or of another format, a resource it names is not installed
    (:class:`avsn.errors.Unavailable`, e.g. the attention weights) or needs a package that is
    not installed."""
    from avsn.errors import CheckpointFormatError, Unavailable
    from avsn.registry import RegistryLoadError

    return (FileNotFoundError, CheckpointFormatError, Unavailable, RegistryLoadError)


def drive(
    policy, source, steps: int, episode_seed: int, progress=None, on_step=None
) -> tuple[dict[str, np.ndarray], float]:
    """``policy`` drives ``source`` for ``steps`` control steps from ``source.reset(episode_seed)``:
    the per-step records (:class:`StepRecorder`) and the seconds spent in ``policy.act``.
    ``progress(n)`` hears of every ``PROGRESS_EVERY`` steps done; ``on_step(info)`` sees every
    step's ``info`` (for what the records leave out, e.g. pedestrian positions)."""
    inputs, _ = source.reset(episode_seed)
    policy.reset()
    rec = StepRecorder()
    policy_s = 0.0
    for k in range(steps):
        t0 = time.perf_counter()
        cmd = policy.act(inputs)
        policy_s += time.perf_counter() - t0
        inputs, info = source.step(cmd)
        rec.add(info)
        if on_step is not None:
            on_step(info)
        if info["events"]["timed_out"]:  # respawned elsewhere: as the rl role does, start afresh
            policy.reset()
        if progress is not None and (k + 1) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)
    if progress is not None:
        progress(steps % PROGRESS_EVERY)
    return rec.arrays(), policy_s


def run_unit(unit: Unit, settings: EvalSettings) -> dict[str, Any]:
    """Run one unit to the end and store it; returns its summary (also written as JSON)."""
    from avsn.agent.policy import load_policy
    from avsn.registry import EPISODE_SOURCES

    cond: Condition = get_condition(unit.condition, dict(settings.checkpoints).get(unit.condition))
    t_start = time.perf_counter()
    make_source = EPISODE_SOURCES.load(settings.source, where="source")
    try:
        policy = load_policy(cond.policy, **cond.load_kwargs(unit.episode_seed))
        source = make_source(
            unit.world,
            num_pedestrians=settings.num_pedestrians,
            density_scale=settings.density_scale,
            world_seed=settings.world_seed,
            env_kwargs=cond.env_kwargs,
        )
    except condition_unavailable() as err:  # reported missing; any other exception is a bug: it fails the run
        _report(unit.uid, unit.steps)
        return {"unit": unit.uid, "condition": unit.condition, "error": f"{type(err).__name__}: {err}"}
    try:
        t_loop = time.perf_counter()
        report = lambda n: _report(unit.uid, n)  # noqa: E731
        arrays, policy_s = drive(policy, source, unit.steps, unit.episode_seed, report)
        loop_s = time.perf_counter() - t_loop
    finally:
        source.close()
    summary = {
        "unit": unit.uid,
        **dataclasses.asdict(unit),
        "policy": cond.policy,
        "source": settings.source,
        "world_seed": settings.world_seed,
        "episode_seed": unit.episode_seed,
        "sim_s": unit.steps / CONTROL_HZ,
        "wall_s": time.perf_counter() - t_start,
        "loop_wall_s": loop_s,
        "policy_ms_per_step": 1e3 * policy_s / max(unit.steps, 1),
        "sim_min_per_wall_min": (unit.steps / CONTROL_HZ) / max(loop_s, 1e-9),
        "goals": int(arrays["goal_reached"].sum()),
        "timeouts": int(arrays["timed_out"].sum()),
    }
    stats = getattr(policy, "stats", None)
    if stats is not None and dataclasses.is_dataclass(stats):
        summary["policy_stats"] = dataclasses.asdict(stats)
    npz, meta = unit_paths(Path(settings.out_dir), unit)
    save_records(npz, arrays)
    write_json_atomic(meta, summary)
    return summary


def _run_unit_star(args):
    return run_unit(*args)


# ---------------------------------------------------------------------- parent side
