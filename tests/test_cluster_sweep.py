"""``avsn-sweep``: the sweep file, the jobs it plans, and an end-to-end sweep on a local Ray with a
quick stand-in for the curriculum command that keeps the same contract (resumes from its
``--logdir``, keeps ``progress.json``): every job finishes, a job that crashed once is retried and
resumes where it stopped, a rerun skips finished jobs, ``status`` prints their table."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from avsn.cluster.sweep_cli import main
from avsn.cluster.sweep_config import DEFAULT_COMMAND, load_sweep
from avsn.cluster.sweep_jobs import SweepJob, plan_jobs
from avsn.cluster.sweep_status import job_status, status_table
from avsn.config import ConfigError

# A training command in miniature: `stages` stages of 100 env steps, progress.json after each, a
# resume from the last finished stage; `crash_once_after` makes its first attempt exit 3 after that
# stage. Every invocation appends its arguments and its first stage to invocations.jsonl.
TRAINER = """
import argparse, json, os, sys, time
from pathlib import Path
ap = argparse.ArgumentParser()
for flag in ("--config", "--logdir", "--device"):
    ap.add_argument(flag, required=True)
ap.add_argument("--seed", type=int, required=True)
ap.add_argument("--set", action="append", default=[])
a = ap.parse_args()
sets = dict(s.split("=", 1) for s in a.set)
stages, crash_after = int(sets["stages"]), int(sets.get("crash_once_after", -1))
logdir = Path(a.logdir)
progress = logdir / "progress.json"
start = json.loads(progress.read_text())["stage_index"] + 1 if progress.exists() else 0
with open(logdir / "invocations.jsonl", "a") as f:
    f.write(json.dumps({"argv": sys.argv[1:], "start": start, "cwd": os.getcwd()}) + "\\n")
for i in range(start, stages):
    time.sleep(0.1)
    p = {"stage": f"stage{i}", "stage_index": i, "stages": stages, "env_steps": 100 * (i + 1),
         "episodes": 2 * (i + 1), "last_return": a.seed + 0.5 * i, "done": i == stages - 1,
         "updated_unix": time.time()}
    tmp = progress.with_suffix(".tmp")
    tmp.write_text(json.dumps(p))
    os.replace(tmp, progress)
    if i == crash_after and not (logdir / "crashed").exists():
        (logdir / "crashed").touch()
        sys.exit(3)
"""


def write_sweep(tmp_path: Path, conditions: str, command: list[str] | None = None) -> Path:
    (tmp_path / "trainer.py").write_text(TRAINER)
    (tmp_path / "configs").mkdir(exist_ok=True)
    (tmp_path / "configs" / "curriculum.yaml").write_text("stages: []\n")
    command = command or ["{python}", str(tmp_path / "trainer.py"), "--config", "{config}", "--logdir",
                          "{logdir}", "--seed", "{seed}", "--device", "{device}", "{overrides}"]  # fmt: skip
    path = tmp_path / "sweep.yaml"
    path.write_text(
        f"seeds: [0, 1]\nmax_retries: 1\ncommand: {json.dumps(command)}\n" + textwrap.dedent(conditions)
    )
    return path


CONDITIONS = """
conditions:
  - name: long
    config: configs/curriculum.yaml
    set: ["stages=3"]
  - name: flaky
    config: configs/curriculum.yaml
    set: ["stages=2", "crash_once_after=0"]
"""


def invocations(logdir: Path) -> list[dict]:
    return [json.loads(line) for line in (logdir / "invocations.jsonl").read_text().splitlines()]


def test_the_default_command_is_the_curriculum_command_with_its_overrides(tmp_path):
    cfg = load_sweep(write_sweep(tmp_path, CONDITIONS.replace("name: long", "name: long\n    device: gpu")))
    cfg = dataclasses.replace(cfg, command=list(DEFAULT_COMMAND))
    jobs = plan_jobs(cfg, tmp_path / "root")
    assert [j.name for j in jobs] == ["long/seed0", "long/seed1", "flaky/seed0", "flaky/seed1"]
    config = str((tmp_path / "configs" / "curriculum.yaml").resolve())
    logdir = str((tmp_path / "root" / "flaky" / "seed1").resolve())
    assert jobs[3].logdir == logdir
    assert jobs[3].argv == ("{python}", "-m", "avsn.train_cli", "curriculum", "--config", config,
                            "--logdir", logdir, "--seed", "1", "--device", "cpu", "--no-progress",
                            "--set", "stages=2", "--set", "crash_once_after=0")  # fmt: skip
    assert (jobs[0].num_gpus, jobs[0].argv[11]) == (1, "cuda") and jobs[3].num_gpus == 0


@pytest.mark.parametrize(
    ("conditions", "command", "message"),
    [
        (CONDITIONS, ["{python}", "{checkpoint}"], "unknown field(s) ['checkpoint']"),
        (CONDITIONS.replace("configs/curriculum.yaml", "configs/none.yaml", 1), None, "no such file"),
        (CONDITIONS.replace("name: flaky", "name: long"), None, "repeated: ['long']"),
        (CONDITIONS.replace("name: flaky", "name: a/b"), None, "letters, digits"),
        (CONDITIONS.replace('["stages=3"]', '["stages"]'), None, "KEY=VALUE"),
        (CONDITIONS.replace('set: ["stages=3"]', "device: tpu"), None, "conditions[0].device"),
    ],
)
def test_a_bad_sweep_file_is_refused_naming_the_problem(tmp_path, conditions, command, message):
    with pytest.raises(ConfigError) as err:
        load_sweep(write_sweep(tmp_path, conditions, command))
    assert message in str(err.value)


def test_a_sweep_runs_every_job_retries_a_crash_resumes_and_skips_finished_jobs(tmp_path, ray_local, capsys):
    sweep = write_sweep(tmp_path, CONDITIONS)
    root = tmp_path / "root"
    assert main(["run", str(sweep), "--root", str(root), "--refresh-s", "1"]) == 0
    for cond, stages in (("long", 3), ("flaky", 2)):
        for seed in (0, 1):
            logdir = root / cond / f"seed{seed}"
            progress = json.loads((logdir / "progress.json").read_text())
            assert progress["done"] and progress["env_steps"] == 100 * stages
            assert progress["last_return"] == seed + 0.5 * (stages - 1)
            runs = invocations(logdir)
            sets = (
                ["--set", "stages=2", "--set", "crash_once_after=0"]
                if cond == "flaky"
                else ["--set", "stages=3"]
            )
            assert runs[0]["argv"][-len(sets) :] == sets
            assert runs[0]["argv"][runs[0]["argv"].index("--seed") + 1] == str(seed)
            job = json.loads((logdir / "job.json").read_text())
            if cond == "flaky":  # crashed after stage 0, retried by Ray, resumed at stage 1
                assert [r["start"] for r in runs] == [0, 1]
                assert (job["state"], job["attempt"]) == ("finished", 2)
                assert "--- attempt 2" in (logdir / "job.log").read_text()
            else:
                assert [r["start"] for r in runs] == [0]
                assert (job["state"], job["attempt"]) == ("finished", 1)
    out = capsys.readouterr().out
    assert "| flaky | 1 | done | 2 | 2/2 stage1 | 200 | 4 | 1.50 |" in out
    assert "4/4 jobs done" in out

    assert main(["run", str(sweep), "--root", str(root)]) == 0  # everything done: nothing runs again
    assert all(len(invocations(root / c / f"seed{s}")) == (2 if c == "flaky" else 1)
               for c in ("long", "flaky") for s in (0, 1))  # fmt: skip
    capsys.readouterr()
    assert main(["status", str(root)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].startswith("| condition | seed | state |")
    assert [row.split("|")[1:4] for row in table[2:6]] == [
        [" long ", " 0 ", " done "], [" long ", " 1 ", " done "],
        [" flaky ", " 0 ", " done "], [" flaky ", " 1 ", " done "],
    ]  # fmt: skip


def test_a_job_that_keeps_failing_is_reported_and_the_others_finish(tmp_path, ray_local):
    command = ["{python}", "-c", "import sys; sys.exit(5 if '{condition}' == 'flaky' else 0)"]
    sweep = write_sweep(tmp_path, CONDITIONS, command)
    root = tmp_path / "root"
    assert main(["run", str(sweep), "--root", str(root), "--refresh-s", "1"]) == 1
    for seed in (0, 1):
        job = json.loads((root / "flaky" / f"seed{seed}" / "job.json").read_text())
        assert (job["state"], job["returncode"], job["attempt"]) == ("failed", 5, 2)  # max_retries: 1
        assert json.loads((root / "long" / f"seed{seed}" / "job.json").read_text())["state"] == "finished"


def test_a_gpu_job_on_a_cluster_without_gpus_is_refused(tmp_path, ray_local, capsys):
    sweep = write_sweep(tmp_path, CONDITIONS.replace("name: long", "name: long\n    device: gpu"))
    with pytest.raises(SystemExit):
        main(["run", str(sweep), "--root", str(tmp_path / "root")])
    assert "ask for a GPU" in capsys.readouterr().err
    assert not (tmp_path / "root" / "long").exists()


def test_a_jobs_command_dies_with_the_worker_that_runs_it(tmp_path):
    """A Ray worker killed mid-job must not leave its command running beside the retry."""
    job = SweepJob(
        "c", 0, str(tmp_path / "c" / "seed0"), (sys.executable, "-c", "import time; time.sleep(60)"), 1, 0
    )
    args = dataclasses.astuple(job)
    code = f"from avsn.cluster.sweep_jobs import run_job, SweepJob; run_job(SweepJob(*{args!r}))"
    worker = subprocess.Popen([sys.executable, "-c", code])
    state = Path(job.logdir) / "job.json"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not state.exists():
        time.sleep(0.05)
    child = json.loads(state.read_text())["pid"]
    os.kill(worker.pid, signal.SIGKILL)
    worker.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(child):
        time.sleep(0.05)
    try:
        assert not _alive(child)
    finally:
        if _alive(child):
            os.kill(child, signal.SIGKILL)


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except FileNotFoundError:
        return False
    return status != "Z"  # a zombie has exited (its parent, init, reaps it)


def test_the_status_table_reads_each_jobs_progress_and_names_an_unreadable_file(tmp_path):
    jobs = [SweepJob("a", s, str(tmp_path / "a" / f"seed{s}"), ("true",), 1, 0) for s in (0, 1, 2)]
    for j in jobs:
        Path(j.logdir).mkdir(parents=True)
    done = {"stage": "full", "stage_index": 4, "stages": 4, "env_steps": 1234567, "episodes": 90,
            "last_return": None, "done": True, "updated_unix": 1000.0}  # fmt: skip
    (Path(jobs[0].logdir) / "progress.json").write_text(json.dumps(done))
    (Path(jobs[1].logdir) / "progress.json").write_text(json.dumps({**done, "env_steps": "many"}))
    table = status_table([job_status(j) for j in jobs], now_unix=1000.0 + 600).splitlines()
    assert table[2] == "| a | 0 | done | - | 4/4 full | 1,234,567 | 90 | - | 10 min ago |"
    assert table[3].startswith("| a | 1 | pending | - | - | - | - | - | unreadable: ")
    assert "env_steps: expected an integer" in table[3]
    assert table[4] == "| a | 2 | pending | - | - | - | - | - | - |"
    assert table[-1] == "1/3 jobs done"
