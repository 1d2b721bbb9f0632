"""One sweep job = one (condition, seed): its command, its log folder, what it asks the cluster for.

:func:`run_job` is what a Ray task runs: the job's command as a subprocess in the job's own log
folder ``ROOT/<condition>/seed<k>``, its output appended to ``job.log`` there, its state in
``job.json`` (``running`` with host, pid and attempt; then ``finished`` or ``failed`` with the exit
code). The command resumes from that folder, so a retry after a dead node or a rerun of the sweep
continues the run instead of starting over. The child is tied to the task's worker process
(Linux ``PR_SET_PDEATHSIG``): a killed worker takes its command with it, so a retry never runs
beside a stale copy writing to the same folder.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from .sweep_config import OVERRIDES, SweepConfig

JOB_FILE = "job.json"
LOG_FILE = "job.log"
PLAN_FILE = "sweep.json"
_PR_SET_PDEATHSIG = 1
PYTHON = "{python}"


class JobFailed(RuntimeError):
    """A job's command exited with a non-zero status (retried up to the sweep's ``max_retries``)."""

    def __init__(self, job: str, returncode: int, log_path: str):
        self.job, self.returncode, self.log_path = job, returncode, log_path
        super().__init__(f"job {job} exited with status {returncode}; its output is in {log_path}")

    def __reduce__(self):  # Ray ships the exception back to the driver by pickling it
        return (JobFailed, (self.job, self.returncode, self.log_path))


@dataclasses.dataclass(frozen=True)
class SweepJob:
    condition: str
    seed: int
    logdir: str
    argv: tuple[str, ...]
    num_cpus: float
    num_gpus: int  # 1 where the condition asks for a GPU

    @property
    def name(self) -> str:
        return f"{self.condition}/seed{self.seed}"


def job_logdir(root: str | Path, condition: str, seed: int) -> Path:
    return Path(root) / condition / f"seed{seed}"


def plan_jobs(cfg: SweepConfig, root: str | Path) -> list[SweepJob]:
    """Every (condition, seed) of the sweep, condition by condition, with its command filled in.

    An item that is exactly ``{python}`` stays so until the job starts, and becomes the Python of
    the node that runs it (a cluster's nodes need not have the driver's interpreter path).
    """
    root = Path(root).resolve()
    jobs = []
    for cond in cfg.conditions:
        for seed in cfg.seeds:
            logdir = job_logdir(root, cond.name, seed)
            fields = {
                "python": sys.executable,
                "config": cond.config,
                "logdir": str(logdir),
                "seed": str(seed),
                "device": "cuda" if cond.device == "gpu" else "cpu",
                "condition": cond.name,
            }
            argv: list[str] = []
            for item in cfg.command:
                if item == OVERRIDES:
                    for assignment in cond.set:
                        argv += ["--set", assignment]
                elif item == PYTHON:
                    argv.append(PYTHON)  # the interpreter of the node that runs the job: filled in there
                else:
                    argv.append(item.format(**fields))
            jobs.append(
                SweepJob(cond.name, seed, str(logdir), tuple(argv), cond.cpus, int(cond.device == "gpu"))
            )
    return jobs


def write_plan(root: str | Path, cfg_path: str | Path, jobs: list[SweepJob]) -> Path:
    """``ROOT/sweep.json``: the jobs of the sweep (``avsn-sweep status ROOT`` reads it)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    path = root / PLAN_FILE
    data = {"sweep_file": str(Path(cfg_path).resolve()), "jobs": [dataclasses.asdict(j) for j in jobs]}
    _write_json(path, data)
    return path


def read_plan(root: str | Path) -> list[SweepJob]:
    path = Path(root) / PLAN_FILE
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no sweep here (avsn-sweep run writes it)") from None
    return [SweepJob(**{**j, "argv": tuple(j["argv"])}) for j in data["jobs"]]


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def _die_with_parent() -> None:  # runs in the child between fork and exec
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def run_job(job: SweepJob) -> int:
    """Run ``job``'s command to the end in its log folder; its exit status (0), or :class:`JobFailed`."""
    logdir = Path(job.logdir)
    logdir.mkdir(parents=True, exist_ok=True)
    state_path = logdir / JOB_FILE
    try:
        attempt = int(json.loads(state_path.read_text()).get("attempt", 0)) + 1
    except (FileNotFoundError, json.JSONDecodeError):
        attempt = 1
    state = {"job": job.name, "attempt": attempt, "host": socket.gethostname(), "started_unix": time.time()}
    log_path = logdir / LOG_FILE
    argv = [sys.executable if item == PYTHON else item for item in job.argv]
    with open(log_path, "ab") as log:
        log.write(f"--- attempt {attempt} on {state['host']}: {' '.join(argv)}\n".encode())
        log.flush()
        proc = subprocess.Popen(
            argv, cwd=logdir, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            preexec_fn=_die_with_parent,
        )  # fmt: skip
        _write_json(state_path, {**state, "state": "running", "pid": proc.pid})
        returncode = proc.wait()
    ended = {**state, "returncode": returncode, "ended_unix": time.time()}
    _write_json(state_path, {**ended, "state": "finished" if returncode == 0 else "failed"})
    if returncode != 0:
        raise JobFailed(job.name, returncode, str(log_path))
    return returncode
