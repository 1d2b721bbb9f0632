"""The runtime's types: role wiring checked up front, state enums the layout agrees with, the
status table's legend and slow-role flag, and semaphores a killed process leaves."""

from __future__ import annotations

import logging
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from runtime_helpers import unique_run_id

from avsn.runtime import Block, load_layout
from avsn.runtime.layout import layout_from_dict
from avsn.runtime.role import Role, RoleContext, RoleLoop
from avsn.runtime.run_config import RoleConfig
from avsn.runtime.shm import list_segments, unlink_segment
from avsn.runtime.states import ChildState, RoleState, RunState, describe
from avsn.runtime.status_view import LEGEND, StatusView
from avsn.runtime.wiring import Wiring, WiringError

# ---------------------------------------------------------------------- wiring


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(inputs=["a"], trigger="b"), "trigger 'b' is not among the inputs ['a']"),
        (dict(inputs=["a"], required=["x"]), "required input 'x' is not among the inputs"),
        (dict(inputs=["a"], latest=["y"]), "latest input 'y' is not among the inputs"),
        (dict(inputs=["a", "a"]), "block 'a' is listed twice in inputs"),
        (dict(inputs=["a"], trigger="a", latest=["a"]), "cannot also be a latest-value input"),
        (dict(inputs=["a"], trigger="a", answer="a"), "a clock owner (answer set) must be a source"),
    ],
)
def test_inconsistent_wiring_is_refused_when_made(kwargs, words):
    with pytest.raises(WiringError) as e:
        Wiring(**kwargs)
    assert words in str(e.value)


def test_wiring_is_frozen():
    w = Wiring(inputs=["a"], required=["a"], trigger="a", outputs=["b"])
    with pytest.raises(AttributeError):
        w.trigger = "b"
    assert w.required == frozenset({"a"}) and w.inputs == ("a",) and not w.clock_owner


LAYOUT = {
    "version": 1,
    "roles": ["src", "relay"],
    "status_fields": load_layout().to_dict()["status_fields"],
    "blocks": {
        "control": load_layout().to_dict()["blocks"]["control"],
        "frame": {"writer": "src", "max_age_ms": 100, "fields": {"x": {"dtype": "int64", "shape": []}}},
        "copy": {"writer": "relay", "max_age_ms": 100, "fields": {"x": {"dtype": "int64", "shape": []}}},
    },
}


class _Relay(Role):
    def __init__(self, ctx, params, wiring):
        super().__init__(ctx, params)
        self.wiring = wiring

    def step(self, inputs):
        self.write("copy", {"x": inputs["frame"].data["x"]})


def _ctx(layout, name="relay"):
    return RoleContext("unit", RoleConfig(name=name, kind="x"), 1, layout, "realtime", logging.getLogger("t"))


@pytest.mark.parametrize(
    "wiring, words",
    [
        (Wiring(inputs=["frame", "nope"], trigger="frame", outputs=["copy"]), "input block 'nope' is not in"),
        (Wiring(inputs=["frame"], trigger="frame", outputs=["frame"]), "its writer is 'src'"),
        (None, "role 'relay' sets self.trigger; declare self.wiring = Wiring("),
    ],
)
def test_wiring_that_does_not_fit_the_layout_fails_the_role_at_attach(wiring, words, caplog):
    layout = layout_from_dict(LAYOUT)
    run_id = unique_run_id("wire")
    blocks = [Block.create(spec, run_id) for spec in layout.blocks.values()]
    try:
        ctx = _ctx(layout)
        ctx.run_id = run_id
        role = _Relay(ctx, None, wiring or Wiring())
        if wiring is None:  # a role written for the old API
            role.trigger = "frame"
        with caplog.at_level(logging.ERROR):
            assert RoleLoop(role).run() == 1
        assert (
            "WiringError" in caplog.text and f"role 'relay': {words}" in caplog.text
        ) or words in caplog.text
        assert role.readers == {}  # refused before any block was attached
    finally:
        for b in blocks:
            b.close()
            b.unlink()


# ---------------------------------------------------------------------- states


def _doc_states(doc: str) -> str:
    return re.sub(r" \([^)]*\)", "", doc)  # "3 waiting (lockstep)" -> "3 waiting"


def test_the_layout_documents_the_state_enums():
    layout = load_layout()
    assert _doc_states(layout.status_fields["state"]["doc"]) == describe(RoleState)
    control = layout.blocks["control"].fields
    assert _doc_states(control["role_state"].doc).removeprefix("supervisor's view: ") == describe(ChildState)
    assert _doc_states(control["run_state"].doc) == describe(RunState)


def test_role_states_order_the_supervisors_checks():
    assert [s for s in RoleState if s.beating] == [
        RoleState.RUNNING,
        RoleState.WAITING,
        RoleState.STOPPING,
        RoleState.STOPPED,
        RoleState.FAILED,
    ]
    assert {s for s in RoleState if s.finished} == {RoleState.STOPPED, RoleState.FAILED}


# ---------------------------------------------------------------------- the status table


def test_status_table_has_a_legend_and_flags_a_slow_role():
    layout = layout_from_dict(LAYOUT)
    run_id = unique_run_id("view")
    blocks = {n: Block.create(spec, run_id) for n, spec in layout.blocks.items()}
    roles = [
        {"name": "src", "index": 0, "expected_hz": 1000.0},  # cannot be met: flagged
        {"name": "relay", "index": 1, "expected_hz": None},  # not checked
    ]
    try:
        for n in ("status_src", "status_relay"):
            blocks[n].write({f: np.zeros(s.shape, s.dtype) for f, s in layout.blocks[n].fields.items()})
        view = StatusView(run_id, layout, roles)
        view.render()
        for k in range(3):
            blocks["frame"].write({"x": k}, frame_id=k)
            blocks["copy"].write({"x": k}, frame_id=k, valid=k < 2)
        time.sleep(0.05)
        text = view.render()
        view.close()
        rows = {line.split()[0]: line for line in text.splitlines() if line.split()}
        assert "<" in rows["src"].split()[3] and "<" not in rows["relay"]
        assert rows["copy"].split()[3].endswith("!") and not rows["frame"].split()[3].endswith("!")
        assert text.rstrip().endswith(LEGEND)
        assert "STALE:" in LEGEND and "'!' after AGE_MS" in LEGEND and "'<' after RATE_HZ" in LEGEND
    finally:
        for b in blocks.values():
            b.close()
            b.unlink()


# ---------------------------------------------------------------------- semaphores

KILLED_CHILD = """
import multiprocessing as mp, sys, time
from avsn.runtime import semaphores
if __name__ == "__main__":
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    lock = ctx.Lock()
    semaphores.record(q, lock)
    print(" ".join(semaphores.semaphore_names(q, lock)), flush=True)
    time.sleep(60)
"""


def test_semaphores_of_a_killed_process_are_swept(tmp_path):
    from avsn.runtime import semaphores

    proc = subprocess.Popen([sys.executable, "-c", KILLED_CHILD], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    names = proc.stdout.readline().split()
    assert len(names) == 4  # the Queue's two locks and its semaphore, and the Lock
    assert not set(names) & set(semaphores.sweep())  # alive: kept
    os.killpg(proc.pid, signal.SIGKILL)  # the resource tracker dies with it
    proc.wait()
    files = [f"/dev/shm/sem.{n.lstrip('/')}" for n in names]
    assert all(os.path.exists(f) for f in files)  # leaked ...
    assert sorted(semaphores.sweep()) == sorted(names)  # ... until the next sweep
    assert not any(os.path.exists(f) for f in files)


def test_sweeping_leaves_segments_of_other_users_alone(monkeypatch):
    from avsn.runtime import cleanup

    run_id = unique_run_id("own")
    spec = load_layout().blocks["lidar_scan"]
    b = Block.create(spec, run_id)
    b.close()
    try:
        other_uid = os.getuid() + 1
        monkeypatch.setattr(cleanup.os, "getuid", lambda: other_uid)  # as if another user ran clean
        assert f"avsn.{run_id}.lidar_scan" not in cleanup.sweep_dead_runs()
        assert list_segments(run_id) == [f"avsn.{run_id}.lidar_scan"]
    finally:
        unlink_segment(f"avsn.{run_id}.lidar_scan")
