"""Fixtures shared by every test module."""

from __future__ import annotations

import pytest

TORCH_TEST_PREFIXES = ("test_agent", "test_attention", "test_persondet")


@pytest.fixture(autouse=True)
def one_torch_thread(request):
    """Tests of the torch parts (agent, attention model, person detector) run torch on one
    intra-op thread: on a shared 2-core machine two threads ran ~40x slower under load. Other
    tests do not import torch (runtime and sim do not need it)."""
    if not request.module.__name__.startswith(TORCH_TEST_PREFIXES):
        yield
        return
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(autouse=True, scope="session")
def dev_shm_left_as_found():
    """The suite leaves /dev/shm as it found it: no segment and no named semaphore (sem.mp-*) of
    ours outlives its test. An entry counts as left behind when it is new and no live process
    maps it (another job's live segments on a shared machine are mapped by their owner)."""
    from pathlib import Path

    from avsn.runtime.cleanup import segments_in_use

    shm = Path("/dev/shm")
    before = {p.name for p in shm.iterdir()} if shm.is_dir() else set()
    yield
    if not shm.is_dir():
        return
    new = sorted({p.name for p in shm.iterdir()} - before)
    left = sorted(set(new) - segments_in_use(new))
    assert not left, f"the test suite left {len(left)} entries in /dev/shm: {left[:10]}"
