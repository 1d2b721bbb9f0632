"""The progress of a sweep's jobs, read from their log folders, as one table.

Each job's command keeps ``<logdir>/progress.json`` (the training command's contract):

    {"stage": "walk", "stage_index": 1, "stages": 4, "env_steps": 120000, "episodes": 37,
     "last_return": 12.5, "done": false, "updated_unix": 1765800000.0}

and :func:`~avsn.cluster.sweep_jobs.run_job` keeps ``<logdir>/job.json`` (running, finished,
failed). A job with neither file has not started.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import time
from pathlib import Path

from avsn.config import ConfigError, load_yaml

from .sweep_jobs import JOB_FILE, SweepJob

PROGRESS_FILE = "progress.json"


@dataclasses.dataclass(frozen=True)
class Progress:
    stage: str
    stage_index: int
    stages: int
    env_steps: int
    episodes: int
    last_return: float | None
    done: bool
    updated_unix: float


class JobState(enum.Enum):
    PENDING = "pending"  # no job.json: not started (or queued for resources)
    RUNNING = "running"
    FINISHED = "finished"
    FAILED = "failed"


@dataclasses.dataclass(frozen=True)
class JobStatus:
    job: SweepJob
    state: JobState
    attempt: int
    progress: Progress | None  # None: no progress.json yet
    problem: str = ""  # a progress.json or job.json that could not be read


def read_progress(logdir: str | Path) -> Progress | None:
    """The job's progress; None before its first progress.json; ConfigError for a malformed one."""
    path = Path(logdir) / PROGRESS_FILE
    if not path.exists():
        return None
    return load_yaml(Progress, path)  # JSON is YAML: the typed loader checks every field


def job_status(job: SweepJob) -> JobStatus:
    problem = ""
    try:
        progress = read_progress(job.logdir)
    except ConfigError as err:
        progress, problem = None, str(err)
    state, attempt = JobState.PENDING, 0
    try:
        data = json.loads((Path(job.logdir) / JOB_FILE).read_text())
        state, attempt = JobState(data["state"]), int(data["attempt"])
    except FileNotFoundError:
        pass
    except (json.JSONDecodeError, KeyError, ValueError) as err:
        problem = problem or f"{JOB_FILE}: {err}"
    return JobStatus(job, state, attempt, progress, problem)


def is_done(job: SweepJob) -> bool:
    """The job's command said it has finished (``done: true``): a rerun of the sweep skips it."""
    try:
        p = read_progress(job.logdir)
    except ConfigError:
        return False
    return p is not None and p.done


def _age(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s ago"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min ago"
    return f"{seconds / 3600:.1f} h ago"


def status_table(statuses: list[JobStatus], now_unix: float | None = None) -> str:
    """A Markdown table, one row per job: state, stage, env steps, episodes, last return, last update."""
    now = time.time() if now_unix is None else now_unix
    head = "| condition | seed | state | attempt | stage | env steps | episodes | last return | updated |"
    rows = [head, "|---|---|---|---|---|---|---|---|---|"]
    for s in statuses:
        state = "done" if s.progress is not None and s.progress.done else s.state.value
        p = s.progress
        if p is None:
            cells = ["-", "-", "-", "-", "-"]
        else:
            ret = "-" if p.last_return is None else f"{p.last_return:.2f}"
            # stage_index counts from 0; a finished curriculum may report one past its last stage
            stage = f"{min(p.stage_index + 1, p.stages)}/{p.stages} {p.stage}"
            cells = [stage, f"{p.env_steps:,}", str(p.episodes), ret, _age(now - p.updated_unix)]
        if s.problem:
            cells[-1] = f"unreadable: {s.problem}"
        rows.append(
            f"| {s.job.condition} | {s.job.seed} | {state} | {s.attempt or '-'} | " + " | ".join(cells) + " |"
        )
    done = sum(1 for s in statuses if s.progress is not None and s.progress.done)
    rows.append("")
    rows.append(f"{done}/{len(statuses)} jobs done")
    return "\n".join(rows)
