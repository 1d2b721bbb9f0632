"""Lifecycle states, one enum per state machine: a role's own, the supervisor's view of a child, a run.

Every number that goes into a status or control block comes from here; the status table names
them with :func:`describe`, and the layout's field docs (``shm_layout.yaml``: ``status_fields.state``,
``control.role_state``, ``control.run_state``) say the same (a test compares them).
"""

from __future__ import annotations

import enum


class RoleState(enum.IntEnum):
    """What a role process says about itself (its status block's ``state``)."""

    INIT = 0
    SETUP = 1
    RUNNING = 2
    WAITING = 3  # lockstep: waiting for an input of the current frame
    STOPPING = 4
    STOPPED = 5
    FAILED = 6

    @property
    def beating(self) -> bool:
        """Past setup: heartbeats are expected at the role's heartbeat period."""
        return self >= RoleState.RUNNING

    @property
    def finished(self) -> bool:
        return self in (RoleState.STOPPED, RoleState.FAILED)


class ChildState(enum.IntEnum):
    """The supervisor's view of one role (the control block's ``role_state``)."""

    PENDING = 0
    RUNNING = 1
    BACKOFF = 2  # failed, waiting to be restarted
    EXTERNAL = 3  # started by hand with avsn-proc
    STOPPED = 4
    FAILED = 5  # out of restarts: the run stops


class RunState(enum.IntEnum):
    """The run as a whole (the control block's ``run_state``)."""

    STARTING = 0
    RUNNING = 1
    STOPPING = 2
    STOPPED = 3


def describe(states: type[enum.IntEnum]) -> str:
    """``"0 init, 1 setup, ..."``: the form the layout's field docs use."""
    return ", ".join(f"{int(s)} {s.name.lower()}" for s in states)


def name_of(states: type[enum.IntEnum], value: int) -> str:
    """The lower-case name of ``value``, or ``"?"`` for a number outside the enum (a newer writer)."""
    try:
        return states(int(value)).name.lower()
    except ValueError:
        return "?"
