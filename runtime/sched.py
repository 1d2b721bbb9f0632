"""How the kernel schedules a role process: the fair default, a lower nice value, or SCHED_FIFO.

Under the fair scheduler a woken process that finds both cores busy may wait for one until the
next tick (4 ms at HZ=250), whatever woke it: with four busy processes on two cores that puts
every transport's p99 one-way latency near 4 ms (docs/benchmarks.md "Waiting: futex against
polling"). A latency-critical reader (fusion, rl) can ask for more:

- ``nice``: a lower nice value (``nice: -5``) gives it a larger share and an earlier deadline;
- ``fifo``: SCHED_FIFO at ``fifo_priority`` (1-99) preempts every fair process at once when woken;
  the kernel's RT throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) keeps a
  runaway FIFO process from locking a core up entirely.

Both need privileges: CAP_SYS_NICE (root has it), or ``RLIMIT_NICE`` / ``RLIMIT_RTPRIO`` raised for
the user (``/etc/security/limits.conf``: ``@realtime - rtprio 20``, ``- nice -10``).
:func:`permission_problem` says up front, before a run creates anything, whether this process may
ask; :func:`apply` sets the policy of the calling thread, which the threads it starts later (torch's
workers) inherit.
"""

from __future__ import annotations

import dataclasses
import os
import resource
from typing import Literal

CAP_SYS_NICE = 23  # linux/capability.h


class SchedulingError(OSError):
    """The kernel refused a role's scheduling policy (no privilege for it)."""


@dataclasses.dataclass(frozen=True)
class Scheduling:
    policy: Literal["fair", "nice", "fifo"] = "fair"
    nice: int = -5  # for policy "nice": -20 (most favoured) .. 19
    fifo_priority: int = 10  # for policy "fifo": 1 .. 99 (higher preempts lower)

    def __post_init__(self):
        if not -20 <= self.nice <= 19:
            raise ValueError(f"nice must be in -20..19, got {self.nice}")
        if not 1 <= self.fifo_priority <= 99:
            raise ValueError(f"fifo_priority must be in 1..99, got {self.fifo_priority}")

    def describe(self) -> str:
        return {"fair": "fair", "nice": f"nice {self.nice}", "fifo": f"fifo {self.fifo_priority}"}[
            self.policy
        ]


FAIR = Scheduling()


def has_cap_sys_nice() -> bool:
    """Whether this process holds CAP_SYS_NICE in its effective set (Linux /proc)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("CapEff:"):
                    return bool(int(line.split()[1], 16) >> CAP_SYS_NICE & 1)
    except OSError:
        pass
    return os.geteuid() == 0


def permission_problem(s: Scheduling) -> str | None:
    """Why this process may not set ``s`` (a sentence), or None when it may."""
    if s.policy == "fair":
        return None
    if not hasattr(os, "sched_setscheduler"):
        return f"policy {s.policy} needs Linux scheduling calls, which this platform lacks"
    if has_cap_sys_nice():
        return None
    if s.policy == "nice":
        # RLIMIT_NICE's soft limit r allows nice values down to 20 - r (sched(7))
        lowest = 20 - resource.getrlimit(resource.RLIMIT_NICE)[0]
        now = os.getpriority(os.PRIO_PROCESS, 0)
        if s.nice >= now or s.nice >= lowest:
            return None
        return (
            f"nice {s.nice} needs CAP_SYS_NICE or RLIMIT_NICE >= {20 - s.nice} "
            f"(this process may go down to nice {max(lowest, now)})"
        )
    rtprio = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    if rtprio >= s.fifo_priority:
        return None
    return (
        f"fifo priority {s.fifo_priority} needs CAP_SYS_NICE or RLIMIT_RTPRIO >= {s.fifo_priority} "
        f"(it is {rtprio})"
    )


def apply(s: Scheduling) -> None:
    """Set the calling thread's policy to ``s``; :class:`SchedulingError` when the kernel refuses."""
    if s.policy == "fair":
        return
    try:
        if s.policy == "nice":
            os.setpriority(os.PRIO_PROCESS, 0, s.nice)
        else:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(s.fifo_priority))
    except PermissionError as e:
        raise SchedulingError(
            e.errno, f"scheduling {s.describe()}: {permission_problem(s) or e.strerror}"
        ) from e


def current() -> str:
    """The calling thread's policy in :meth:`Scheduling.describe`'s words (for status lines)."""
    if hasattr(os, "sched_getscheduler") and os.sched_getscheduler(0) == os.SCHED_FIFO:
        return Scheduling("fifo", fifo_priority=os.sched_getparam(0).sched_priority).describe()
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    return (Scheduling("nice", nice=nice) if nice else FAIR).describe()
