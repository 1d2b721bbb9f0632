"""The evaluation runner: conditions x worlds x sim minutes x seeds, in worker processes, resumable.

A *run* is one condition in one world for one seed, ``minutes`` of sim time long. It is cut into
*units* of ``segment_minutes`` (default 10): each unit resets the environment with its own episode
seed (``seed * 1000 + k``) in the fixed world layout (``world_seed``) and steps it at 10 Hz. A unit
is the resumption grain: its raw per-step records (``units/<id>.npz``) and its summary
(``units/<id>.json``) are written atomically when it finishes, and a unit whose two files exist is
never computed again. A killed runner loses at most the units in progress.

Workers are separate processes (one environment and one policy each); the parent shows one tqdm
bar over all sim steps of the plan and writes ``manifest.json`` (the plan, the settings and the
conditions that are missing, with the reason).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing as mp
import os
import platform
import queue
import subprocess
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from avsn.runtime import semaphores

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
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s [eval-worker] %(levelname)s %(message)s")


def _report(uid: str, steps: int) -> None:
    if _progress is not None:
        _progress.put((uid, steps))


def run_unit(unit: Unit, settings: EvalSettings) -> dict[str, Any]:
    """Run one unit to the end and store it; returns its summary (also written as JSON)."""
    from avsn.agent.policy import load_policy

    from .sources import SOURCES

    cond: Condition = get_condition(unit.condition, dict(settings.checkpoints).get(unit.condition))
    t_start = time.perf_counter()
    try:
        policy = load_policy(cond.policy, **cond.policy_kwargs)
        source = SOURCES[settings.source](
            unit.world,
            num_pedestrians=settings.num_pedestrians,
            density_scale=settings.density_scale,
            world_seed=settings.world_seed,
            env_kwargs=cond.env_kwargs,
        )
    except Exception as err:  # a condition that cannot be built is reported missing, not fatal
        _report(unit.uid, unit.steps)
        return {"unit": unit.uid, "condition": unit.condition, "error": f"{type(err).__name__}: {err}"}
    try:
        inputs, _ = source.reset(unit.episode_seed)
        policy.reset()
        rec = StepRecorder()
        t_loop = time.perf_counter()
        policy_s = 0.0
        for k in range(unit.steps):
            t0 = time.perf_counter()
            cmd = policy.act(inputs)
            policy_s += time.perf_counter() - t0
            inputs, info = source.step(cmd)
            rec.add(info)
            if info["events"]["timed_out"]:  # respawned elsewhere: as the rl role does, start afresh
                policy.reset()
            if (k + 1) % PROGRESS_EVERY == 0:
                _report(unit.uid, PROGRESS_EVERY)
        _report(unit.uid, unit.steps % PROGRESS_EVERY)
        loop_s = time.perf_counter() - t_loop
    finally:
        source.close()
    arrays = rec.arrays()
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
    tmp = meta.with_name(meta.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, meta)
    return summary


def _run_unit_star(args):
    return run_unit(*args)


# ---------------------------------------------------------------------- parent side
def _git_commit() -> str:
    try:
        root = Path(__file__).resolve().parents[1]
        return subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return ""


def write_manifest(settings: EvalSettings, units: list[Unit], missing: dict[str, str]) -> Path:
    out = Path(settings.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "manifest.json"
    data = {
        "settings": dataclasses.asdict(settings),
        "units": [u.uid for u in units],
        "missing_conditions": missing,
        "git_commit": _git_commit(),
        "python": platform.python_version(),
        "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    tmp = path.with_name("manifest.json.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)
    return path


def run(settings: EvalSettings, progress: bool = True) -> list[dict[str, Any]]:
    """Run every unit of the plan that is not done yet; returns the summaries of those run now."""
    units, missing = plan_units(settings)
    write_manifest(settings, units, missing)
    for name, why in missing.items():
        log.warning("condition %r is missing: %s", name, why)
    # segment by segment across every run, so a stopped evaluation has the same sim time in each cell
    todo = sorted((u for u in units if not is_done(Path(settings.out_dir), u)), key=lambda u: u.segment)
    done_steps = sum(u.steps for u in units) - sum(u.steps for u in todo)
    log.info("%d units planned, %d already done, %d to run", len(units), len(units) - len(todo), len(todo))
    bar = tqdm(total=sum(u.steps for u in units), initial=done_steps, unit="step", disable=not progress,
               desc="avsn-eval", smoothing=0.05)  # fmt: skip
    results = []
    semaphores.sweep()  # what a killed (killpg) evaluation of ours left in /dev/shm
    if not todo:
        bar.close()
        return results
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    with ctx.Pool(max(1, settings.workers), initializer=_init_worker, initargs=(q,)) as pool:
        semaphores.record(q, pool)  # named semaphores: swept by the next run if we are killed
        pending = pool.imap_unordered(_run_unit_star, [(u, settings) for u in todo])
        remaining = len(todo)
        while remaining:
            try:
                s = pending.next(timeout=0.5)
                remaining -= 1
            except mp.TimeoutError:
                s = None
            if s is not None and "error" in s:
                if s["condition"] not in missing:
                    log.warning("condition %r is missing: %s", s["condition"], s["error"])
                    missing[s["condition"]] = f"could not be built: {s['error']}"
                    write_manifest(settings, units, missing)
            elif s is not None:
                results.append(s)
                bar.set_postfix_str(f"{s['unit']} {s['sim_min_per_wall_min']:.1f} sim-min/wall-min")
            while True:
                try:
                    _, n = q.get_nowait()
                except queue.Empty:
                    break
                bar.update(n)
    while True:
        try:
            bar.update(q.get_nowait()[1])
        except queue.Empty:
            break
    bar.close()
    semaphores.forget()
    return results
