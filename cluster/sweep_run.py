"""The sweep's driver: one Ray task per job not yet done, and a refreshed progress table.

Each task declares the job's CPUs and, where its condition asks for one, a GPU; a task whose
command exits non-zero (:class:`~avsn.cluster.sweep_jobs.JobFailed`) or whose worker or node dies
is rerun by Ray up to ``max_retries`` times, resuming from the job's log folder. A job that still
fails is reported and the others go on; jobs already ``done`` are not started again.
"""

from __future__ import annotations

import dataclasses
import logging
import sys
from collections.abc import Callable
from typing import TextIO

from .session import ray_session
from .sweep_jobs import JobFailed, SweepJob, run_job
from .sweep_status import is_done, job_status, status_table

log = logging.getLogger(__name__)


class NoGpuInCluster(RuntimeError):
    """A job asks for a GPU and the cluster has none: it would wait forever."""


@dataclasses.dataclass(frozen=True)
class SweepOutcome:
    finished: tuple[str, ...]  # jobs that ran to the end now
    skipped: tuple[str, ...]  # jobs already done before this run
    failed: dict[str, str]  # job -> why, after its retries

    @property
    def ok(self) -> bool:
        return not self.failed


def print_table(jobs: list[SweepJob], out: TextIO) -> None:
    out.write(status_table([job_status(j) for j in jobs]) + "\n\n")
    out.flush()


def run_sweep(
    jobs: list[SweepJob],
    *,
    address: str | None,
    num_cpus: int | None,
    max_retries: int,
    refresh_s: float = 30.0,
    out: TextIO | None = None,
    job_fn: Callable[[SweepJob], int] = run_job,
) -> SweepOutcome:
    """Run every job of ``jobs`` that is not done on Ray; print the table (to ``out``, default stdout)
    every ``refresh_s`` and when a job ends."""
    out = sys.stdout if out is None else out
    skipped = tuple(j.name for j in jobs if is_done(j))
    todo = [j for j in jobs if j.name not in skipped]
    if skipped:
        log.info("%d jobs already done, skipped: %s", len(skipped), ", ".join(skipped))
    finished: list[str] = []
    failed: dict[str, str] = {}
    if not todo:
        print_table(jobs, out)
        return SweepOutcome((), skipped, {})
    with ray_session(address, num_cpus) as ray:
        gpus = ray.cluster_resources().get("GPU", 0)
        wants = [j.name for j in todo if j.num_gpus > gpus]
        if wants:
            raise NoGpuInCluster(f"jobs {wants} ask for a GPU; the Ray cluster has {gpus:g}")
        task = ray.remote(job_fn)
        pending = {
            task.options(
                num_cpus=j.num_cpus, num_gpus=j.num_gpus, name=f"avsn-sweep {j.name}",
                max_retries=max_retries, retry_exceptions=[JobFailed],
            ).remote(j): j
            for j in todo
        }  # fmt: skip
        log.info("%d jobs submitted", len(pending))
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=refresh_s)
                for ref in ready:
                    job = pending.pop(ref)
                    try:
                        ray.get(ref)
                        finished.append(job.name)
                    except (
                        JobFailed,
                        ray.exceptions.WorkerCrashedError,
                        ray.exceptions.NodeDiedError,
                    ) as err:
                        failed[job.name] = str(err).strip().splitlines()[-1]
                        log.error("job %s failed after its retries: %s", job.name, failed[job.name])
                print_table(jobs, out)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    return SweepOutcome(tuple(finished), skipped, failed)
