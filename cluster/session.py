"""The one place that imports Ray and connects to (or starts) a cluster.

``--ray-address ADDR`` connects to an existing cluster (``ray://host:10001`` through Ray Client,
``host:6379`` or ``auto`` from a node of the cluster); without it a local Ray is started with
``num_cpus`` CPUs, no dashboard, no usage statistics, workers at the command's own priority,
Ray's own logging at WARNING and the workers' output not copied to the driver (our progress
goes through the driver's tqdm bar and logs). A session already open in this process (a test's
fixture, a notebook) is used as it is and left open.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from types import ModuleType

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install -e '.[ray]'"


class RayMissing(ImportError):
    """Ray is not installed: the Ray backend and ``avsn-sweep`` need the ``ray`` extra."""


def import_ray() -> ModuleType:
    try:
        import ray
    except ImportError as err:
        raise RayMissing(f"this command needs Ray, an optional extra: {INSTALL_HINT} ({err})") from err
    return ray


@contextlib.contextmanager
def ray_session(address: str | None, num_cpus: int | None) -> Iterator[ModuleType]:
    """Ray, connected: to ``address``, or a local Ray with ``num_cpus`` CPUs when it is None.

    Shuts down (or disconnects) on exit only what this call opened.
    """
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    if address is None:
        if num_cpus is not None and num_cpus < 1:
            raise ValueError(f"num_cpus for a local Ray must be >= 1, got {num_cpus}")
        log.info("starting a local Ray with %s CPUs", num_cpus if num_cpus is not None else "all")
        # a Ray we start for one command reports no usage statistics (set it to 1 to allow them)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        # its workers run at the command's own priority, as local worker processes do (Ray's
        # default renices them by +15, which on a shared machine slows a run behind everything else)
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(
            num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING
        )
    else:
        log.info("connecting to the Ray cluster at %s", address)
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    try:
        yield ray
    finally:
        ray.shutdown()
