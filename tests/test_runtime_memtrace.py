"""Memory figures a role's RSS is judged by (glibc's heap, /proc's RSS parts) and the opt-in
AVSN_MEMTRACE diagnostic of the role loop: it names the allocation site that grows."""

from __future__ import annotations

import json
import logging
import subprocess
import sys

import numpy as np
import pytest
from runtime_helpers import unique_run_id

from avsn.runtime import Block, load_layout, memory, memtrace
from avsn.runtime.layout import layout_from_dict
from avsn.runtime.role import Role, RoleContext, RoleLoop
from avsn.runtime.run_config import RoleConfig
from avsn.runtime.wiring import Wiring

_KEEP: list[bytes] = []  # what the "leaky" code below holds on to


def _leak(n: int) -> None:
    _KEEP.extend(bytes(4000) for _ in range(n))  # 4000 B: from malloc, not pymalloc's pools


@pytest.mark.skipif(memory.heap_stats() is None, reason="glibc without mallinfo2")
def test_heap_stats_see_live_allocations_come_and_go():
    before = memory.heap_stats()
    _leak(10_000)  # ~40 MB in 4 kB chunks: below the mmap threshold, so in the heap
    during = memory.heap_stats()
    _KEEP.clear()
    after = memory.heap_stats()
    assert 35 < during.in_use_mb - before.in_use_mb < 60
    assert after.in_use_mb - before.in_use_mb < 5


def test_rss_parts_add_up_and_see_anonymous_memory():
    before = memory.rss_parts_mb()
    a = np.ones(100 * 2**20 // 8)  # 100 MB touched: anonymous
    during = memory.rss_parts_mb()
    del a
    assert 90 < during["RssAnon"] - before["RssAnon"] < 110
    parts = during["RssAnon"] + during["RssFile"] + during["RssShmem"]
    assert abs(during["VmRSS"] - parts) < 1.0


@pytest.mark.skipif(memory.pymalloc_stats() is None, reason="no pymalloc")
def test_pymalloc_stats_count_the_arenas_small_objects_take_and_give_back():
    # in a fresh interpreter: in this one, earlier tests leave free pools that new objects fill
    code = """
import dataclasses, json
from avsn.runtime import memory
before = memory.pymalloc_stats()
objs = [object() for _ in range(400_000)]  # 16 B each: ~6.1 MB of pymalloc blocks
during = memory.pymalloc_stats()
del objs
after = memory.pymalloc_stats()
print(json.dumps([dataclasses.asdict(x) for x in (before, during, after)]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    before, during, after = (memory.PymallocStats(**d) for d in json.loads(out.splitlines()[-1]))
    assert 5.5 < during.allocated_mb - before.allocated_mb < 7.0
    assert during.arenas - before.arenas >= 5  # 1 MiB arenas
    assert after.arenas_reclaimed - during.arenas_reclaimed >= 4 and after.arenas < during.arenas


def test_pymalloc_stats_text_is_parsed():
    text = """
# arenas allocated total           =                  120
# arenas reclaimed                 =                   45
# arenas highwater mark            =                   80
# arenas allocated current         =                   75
75 arenas * 1048576 bytes/arena    =           78,643,200

# bytes in allocated blocks        =           52,428,800
# bytes in available blocks        =            1,048,576
"""
    got = memory.parse_pymalloc_stats(text)
    assert got == memory.PymallocStats(75, 80, 45, 50.0, 1.0)
    assert memory.parse_pymalloc_stats("nothing here") is None


@pytest.mark.parametrize(
    "raw, settings",
    [(None, None), ("", None), ("30", (30.0, True)), (" 0.5 ", (0.5, True)), ("60, figures", (60.0, False))],
)
def test_the_settings_come_from_the_environment(raw, settings):
    env = {} if raw is None else {memtrace.ENV: raw}
    assert memtrace.settings_from_env(env) == settings


@pytest.mark.parametrize("raw", ["0", "-3", "soon", "30,trace"])
def test_bad_settings_are_refused_naming_the_variable(raw):
    with pytest.raises(memtrace.MemTraceError, match=f"AVSN_MEMTRACE must be .*got '{raw}'"):
        memtrace.settings_from_env({memtrace.ENV: raw})


def test_a_report_names_the_growing_allocation_site(caplog):
    now = [0.0]
    trace = memtrace.MemoryTrace(10.0, logging.getLogger("t.memtrace"), clock=lambda: now[0])
    try:
        now[0] = 9.0
        assert not trace.tick()  # not yet due
        now[0] = 10.0
        with caplog.at_level(logging.INFO, logger="t.memtrace"):
            assert trace.tick()  # the baseline
            _leak(500)  # ~2 MB kept by _leak
            now[0] = 20.0
            assert trace.tick()
        msgs = caplog.messages
        second = msgs[next(i for i, m in enumerate(msgs) if m.startswith("memtrace 20 s:")) :]
        assert " rss " in second[0] and "(+1.9" in second[0]  # ~1.95 MB more live Python memory
        top = second[1]
        assert "test_runtime_memtrace.py" in top and "+500 blocks" in top.replace("  ", " ")
        kib = float(top.split()[1])
        assert 1900 < kib < 2200  # 500 x 4000 B, plus each bytes object's header
    finally:
        _KEEP.clear()
        import tracemalloc

        tracemalloc.stop()


_DEFAULT = load_layout().to_dict()
LAYOUT = {
    "version": 1,
    "roles": ["src", "supervisor"],
    "status_fields": _DEFAULT["status_fields"],
    "blocks": {
        "control": _DEFAULT["blocks"]["control"],
        "frame": {"writer": "src", "max_age_ms": 100, "fields": {"x": {"dtype": "int64", "shape": []}}},
    },
}


class _Source(Role):
    """Writes a frame per step and asks its run to stop after ``steps`` steps."""

    def __init__(self, ctx, control: Block, steps: int):
        super().__init__(ctx, None)
        self.wiring = Wiring(outputs=["frame"])
        self.control, self.steps = control, steps

    def step(self, inputs):
        self.write("frame", {"x": self.frame_id})
        if self.frame_id + 1 >= self.steps:
            spec = self.control.spec
            fields = {f: np.zeros(s.shape, s.dtype) for f, s in spec.fields.items()}
            fields["stop_request"] = np.ones((), spec.fields["stop_request"].dtype)
            self.control.write(fields)


def _run_source(monkeypatch, env_value):
    if env_value is None:
        monkeypatch.delenv(memtrace.ENV, raising=False)
    else:
        monkeypatch.setenv(memtrace.ENV, env_value)
    layout = layout_from_dict(LAYOUT)
    run_id = unique_run_id("mtrace")
    blocks = {n: Block.create(spec, run_id) for n, spec in layout.blocks.items()}
    cfg = RoleConfig(name="src", kind="x", rate_hz=200.0)
    ctx = RoleContext(run_id, cfg, 0, layout, "realtime", logging.getLogger("t.src"))
    loop = RoleLoop(_Source(ctx, blocks["control"], steps=60))
    try:
        return loop, loop.run()
    finally:
        for b in blocks.values():
            b.close()
            b.unlink()


def test_the_role_loop_reports_memory_when_asked(monkeypatch, caplog):
    import tracemalloc

    with caplog.at_level(logging.INFO, logger="t.src"):
        loop, code = _run_source(monkeypatch, "0.1")  # 60 steps at 200 Hz: about 0.3 s
    traced = tracemalloc.is_tracing()
    tracemalloc.stop()
    assert code == 0 and loop._memtrace is not None and loop._memtrace.reports >= 1 and traced
    assert any(m.startswith("memtrace ") and " rss " in m and "python live" in m for m in caplog.messages)


def test_figures_only_does_not_trace_and_counts_pymalloc_arenas(monkeypatch, caplog):
    import tracemalloc

    with caplog.at_level(logging.INFO, logger="t.src"):
        loop, code = _run_source(monkeypatch, "0.05,figures")
    assert code == 0 and loop._memtrace.reports >= 2 and not tracemalloc.is_tracing()
    figures = [m for m in caplog.messages if m.startswith("memtrace ")]
    assert figures and all(" rss " in m and "python live" not in m for m in figures)
    if memory.pymalloc_stats() is not None:
        assert all(" arenas (highwater " in m for m in figures)


def test_the_role_loop_does_not_trace_by_default(monkeypatch, caplog):
    with caplog.at_level(logging.INFO, logger="t.src"):
        loop, code = _run_source(monkeypatch, None)
    assert code == 0 and loop._memtrace is None
    assert not any("memtrace" in m for m in caplog.messages)


def test_a_bad_period_fails_the_role_with_a_clear_error(monkeypatch, caplog):
    with caplog.at_level(logging.ERROR, logger="t.src"):
        _, code = _run_source(monkeypatch, "soon")
    assert code == 1 and "AVSN_MEMTRACE must be a number of seconds > 0" in caplog.text
