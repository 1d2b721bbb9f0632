"""The evaluation runner: conditions x worlds x sim minutes x seeds, in worker processes, resumable.

A *run* is one condition in one world for one seed, ``minutes`` of sim time long. It is cut into
*units* of ``segment_minutes`` (default 10): each unit resets the environment with its own episode
seed (``seed * 1000 + k``) in the fixed world layout (``world_seed``) and steps it at 10 Hz. A unit
is the resumption grain: its raw per-step records (``units/<id>.npz``) and its summary
(``units/<id>.json``) are written atomically when it finishes, and a unit whose two files exist is
never computed again. A killed runner loses at most the units in progress.

A backend (:mod:`avsn.evaluation.backends`) runs the units: by default separate local worker
processes (one environment and one policy each), or Ray tasks; the parent shows one tqdm bar over
all sim steps of the plan and writes ``manifest.json`` (the plan, the settings and the conditions
that are missing, with the reason).
"""

from __future__ import annotations

import dataclasses
import logging
import platform
import subprocess
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from avsn.atomic import write_json_atomic

from .units import EvalSettings, Unit, is_done, plan_units, run_unit, unit_paths

__all__ = ["EvalSettings", "Unit", "plan_units", "run", "run_unit", "unit_paths", "write_manifest"]

if TYPE_CHECKING:
    from .backends import UnitBackend
from avsn.runtime import semaphores

log = logging.getLogger(__name__)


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
    write_json_atomic(path, data)
    return path


def run(
    settings: EvalSettings, progress: bool = True, backend: UnitBackend | None = None
) -> list[dict[str, Any]]:
    """Run every unit of the plan that is not done yet; returns the summaries of those run now.

    ``backend`` runs the units (:mod:`avsn.evaluation.backends`); default: ``settings.workers``
    local worker processes.
    """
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
    if backend is None:
        from .backends.local import LocalBackend

        backend = LocalBackend(max(1, settings.workers))
    for s in backend.run_units(todo, settings, bar.update):
        if "error" in s:
            if s["condition"] not in missing:
                log.warning("condition %r is missing: %s", s["condition"], s["error"])
                missing[s["condition"]] = f"could not be built: {s['error']}"
                write_manifest(settings, units, missing)
        else:
            results.append(s)
            bar.set_postfix_str(f"{s['unit']} {s['sim_min_per_wall_min']:.1f} sim-min/wall-min")
    bar.close()
    semaphores.forget()
    return results
