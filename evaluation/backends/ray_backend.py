"""The Ray backend: every unit is one Ray task, with its CPU need declared, retried on failure.

A task computes its unit into a scratch folder on whichever node runs it (with the same
:func:`~avsn.evaluation.runner.run_unit` the local workers run) and returns the two files' bytes;
the driver writes them into the run folder atomically, the records first. So the run folder needs
no shared file system, and a unit's records are the same bytes as the local backend's: the unit
depends only on its seeds and settings, and :func:`~avsn.evaluation.records.save_records` writes
deterministic files.

Retries: a task whose worker process or node dies is resubmitted by Ray (``max_retries``); of the
exceptions a unit can raise, only those in :data:`RETRIED` (the file system, a lost connection)
are retried, a bug fails the run at once. Units stored before a failure stay stored: a rerun
resumes from them.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from avsn.cluster.session import import_ray, ray_session

from ..units import EvalSettings, Unit, run_unit, unit_paths

# Failures a second attempt can get past; everything else is a bug and fails loudly.
RETRIED: tuple[type[BaseException], ...] = (OSError,)


@dataclasses.dataclass(frozen=True)
class UnitFiles:
    """A finished unit as its task returns it: the summary and the bytes of its stored files."""

    summary: dict[str, Any]
    records: bytes = b""  # units/<id>.npz; empty for a condition that could not be built
    meta: bytes = b""  # units/<id>.json

    @property
    def stored(self) -> bool:
        return bool(self.records)


def compute_unit_files(
    unit: Unit, settings: EvalSettings, unit_fn: Callable[[Unit, EvalSettings], dict[str, Any]] = run_unit
) -> UnitFiles:
    """Run ``unit`` into a scratch run folder and return its files (this runs inside a Ray task)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    scratch = Path(tempfile.mkdtemp(prefix=f"avsn-unit-{unit.uid}-"))
    try:
        summary = unit_fn(unit, dataclasses.replace(settings, out_dir=str(scratch)))
        if "error" in summary:
            return UnitFiles(summary)
        npz, meta = unit_paths(scratch, unit)
        return UnitFiles(summary, npz.read_bytes(), meta.read_bytes())
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def store_unit_files(out_dir: Path, unit: Unit, files: UnitFiles) -> None:
    """Write a unit's files into the run folder, each atomically, the records before the summary."""
    for path, data in zip(unit_paths(Path(out_dir), unit), (files.records, files.meta), strict=True):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + f".tmp{os.getpid()}")
        tmp.write_bytes(data)
        os.replace(tmp, path)


class RayBackend:
    """Units as Ray tasks on the cluster at ``address``, or on a local Ray with ``num_cpus`` CPUs.

    ``cpus_per_unit``: the CPUs each task declares (one environment and one policy: 1).
    ``unit_fn``: what a task runs for a unit (tests wrap :func:`run_unit` to kill a worker).
    """

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        cpus_per_unit: float = 1.0,
        max_retries: int = 3,
        unit_fn: Callable[[Unit, EvalSettings], dict[str, Any]] = run_unit,
    ):
        import_ray()  # a clear error now when the extra is missing, before any run folder is written
        if cpus_per_unit <= 0:
            raise ValueError(f"cpus_per_unit must be > 0, got {cpus_per_unit}")
        if max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {max_retries}")
        if address is None and num_cpus is not None and cpus_per_unit > num_cpus:
            raise ValueError(f"cpus_per_unit ({cpus_per_unit:g}) exceeds the local Ray's {num_cpus} CPUs")
        self.address = address
        self.num_cpus = num_cpus
        self.cpus_per_unit = cpus_per_unit
        self.max_retries = max_retries
        self.unit_fn = unit_fn

    def run_units(
        self, units: Sequence[Unit], settings: EvalSettings, on_steps: Callable[[int], Any]
    ) -> Iterator[dict[str, Any]]:
        if not units:
            return
        with ray_session(self.address, self.num_cpus) as ray:
            cpus = ray.cluster_resources().get("CPU", 0)
            if self.cpus_per_unit > cpus:  # no node could ever run a unit: it would wait forever
                raise ValueError(
                    f"cpus_per_unit ({self.cpus_per_unit:g}) exceeds the cluster's {cpus:g} CPUs"
                )
            task = ray.remote(compute_unit_files).options(
                num_cpus=self.cpus_per_unit,
                max_retries=self.max_retries,
                retry_exceptions=list(RETRIED),
            )
            settings_ref = ray.put(settings)
            # submitted in plan order (segment by segment); Ray starts them in that order as CPUs free up
            pending = {task.remote(u, settings_ref, self.unit_fn): u for u in units}
            try:
                while pending:
                    ready, _ = ray.wait(list(pending), num_returns=1)
                    unit = pending.pop(ready[0])
                    files: UnitFiles = ray.get(ready[0])
                    if files.stored:
                        store_unit_files(Path(settings.out_dir), unit, files)
                    on_steps(unit.steps)
                    yield files.summary
            finally:
                for ref in pending:  # stopped early (an error, Ctrl-C): nothing keeps running for us
                    ray.cancel(ref, force=True)
