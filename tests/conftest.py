"""Fixtures shared by every test module."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def one_torch_thread(request):
    """Agent tests run torch on one intra-op thread: on a shared 2-core machine two threads ran
    ~40x slower under load. Other tests never import torch (runtime and sim do not need it)."""
    if not request.module.__name__.startswith("test_agent"):
        yield
        return
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
