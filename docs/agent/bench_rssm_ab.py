"""The RSSM's hot path (posterior over 16 x 64 steps, 15 prior steps, backward) of an older
``agent/rssm.py`` against the installed one, size1m, one thread, alternating rounds; checks first
that both give bit-identical states (docs/benchmarks.md, "The RSSM after rssm.context").

    git worktree add /tmp/old ffa42bf && python docs/agent/bench_rssm_ab.py /tmp/old/agent/rssm.py
"""

from __future__ import annotations

import importlib.util
import statistics
import sys
import time

import torch

import avsn.agent.rssm as new
from avsn.agent.dreamer_config import make_config

B, T, TOKEN, ACTIONS, ROUNDS = 16, 64, 256, 4, 12


def load_old(path: str):
    spec = importlib.util.spec_from_file_location("avsn.agent.rssm_old", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # its relative imports resolve in avsn.agent
    return module


def main() -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cfg = make_config("size1m").rssm
    old = load_old(sys.argv[1]).RSSM(cfg, TOKEN, ACTIONS)
    cur = new.RSSM(cfg, TOKEN, ACTIONS)
    cur.load_state_dict(old.state_dict())
    tokens = torch.randn(B, T, TOKEN)
    actions = torch.nn.functional.one_hot(torch.randint(0, ACTIONS, (B, T)), ACTIONS).float()
    first = torch.zeros(B, T, dtype=torch.bool)
    first[:, 0] = True

    def run(model) -> torch.Tensor:
        torch.manual_seed(1)
        deter, stoch, logits = model.observe(tokens, actions, first)
        d, s = deter[:, -1], stoch[:, -1]
        for _ in range(15):
            d, s, _ = model.img_step(d, s, actions[:, 0])
        (deter.square().mean() + logits.square().mean() + d.square().mean()).backward()
        return deter

    assert torch.equal(run(old), run(cur)), "the two RSSMs give different states"
    times: dict[str, list[float]] = {"old": [], "new": []}
    for r in range(ROUNDS):
        order = [("old", old), ("new", cur)] if r % 2 == 0 else [("new", cur), ("old", old)]
        for name, model in order:
            t0 = time.perf_counter()
            run(model)
            times[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v[2:]) for k, v in times.items()}
    print(
        f"old {med['old'] * 1e3:.1f} ms, new {med['new'] * 1e3:.1f} ms, new/old {med['new'] / med['old']:.3f}"
        f" (medians of {ROUNDS - 2} alternating rounds after 2)"
    )


if __name__ == "__main__":
    main()
