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


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray (2 CPUs, no dashboard, workers' output not copied) for every Ray test of the
    session: starting Ray takes seconds. Skips where the ``ray`` extra is not installed."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="warning")
    yield ray
    ray.shutdown()
