"""Behaviour cloning of a guide's replayed actions (``loss_scales.bc``): the actor imitates the
guided steps of a batch, state by state, and the term leaves the world model and unguided batches alone."""

import pytest
import torch

from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import make_config
from avsn.agent.spaces import ObsKey

SPEC = {"obs": ObsKey("vector", (2,))}


def cycle_batch(b=8, t=8, guided_rows=4):
    """Observations on a 4-phase cycle; the guide (rows < guided_rows) takes action = phase, the
    other rows act at random."""
    g = torch.Generator().manual_seed(0)
    phase = torch.randint(0, 4, (b, 1), generator=g)
    k = (torch.arange(t)[None] + phase) % 4  # [B, T]
    obs = torch.stack([torch.cos(k * torch.pi / 2), torch.sin(k * torch.pi / 2)], -1).float() * 3.0
    guided = (torch.arange(b) < guided_rows)[:, None].expand(b, t)
    action = torch.where(guided, k, torch.randint(0, 4, (b, t), generator=g))
    flags = torch.zeros(b, t, dtype=torch.bool)
    return {
        "obs": obs,
        "action": action,
        "reward": torch.zeros(b, t),
        "is_first": flags.clone().index_fill_(1, torch.tensor([0]), True),
        "is_last": flags,
        "is_terminal": flags,
        "is_guided": guided.clone(),
    }


def agent(*overrides: str) -> Dreamer:
    torch.manual_seed(0)
    return Dreamer(SPEC, 4, make_config("tiny", ["opt.lr=3.0e-3", "opt.warmup=0", *overrides]))


def test_the_actor_learns_the_guides_state_dependent_choice():
    a, batch = agent("loss_scales.bc=1.0"), cycle_batch()
    first = a.train_step(batch, imagine=False)
    for _ in range(150):
        last = a.train_step(batch, imagine=False)
    assert first["bc_acc"] < 0.5 and last["bc_acc"] == 1.0, (first, last)
    assert last["loss/bc"] < 0.2 * first["loss/bc"]
    # the policy is not one favourite action: on the guided rows its mode is the phase, step by step
    with torch.no_grad():
        tokens = a.encoder({"obs": batch["obs"].reshape(-1, 2)}).reshape(8, 8, -1)
        prev = torch.cat([torch.zeros_like(batch["action"][:, :1]), batch["action"][:, :-1]], 1)
        deter, stoch, _ = a.rssm.observe(tokens, a.onehot(prev), batch["is_first"])
        mode = a.policy_dist(a.feat(deter, stoch)).mode()
    assert torch.equal(mode[:4], batch["action"][:4])


def test_without_guided_steps_the_term_is_zero_and_the_loss_is_the_references():
    batch = cycle_batch(guided_rows=0)
    total_bc, metrics = agent("loss_scales.bc=1.0").loss(batch)
    total_ref, _ = agent().loss(batch)
    assert metrics["loss/bc"] == 0.0
    assert torch.allclose(total_bc, total_ref)


@pytest.mark.parametrize("to_world_model", [False, True])
def test_the_term_trains_the_actor_and_the_representation_only_when_asked(to_world_model):
    zero_wm = [f"loss_scales.{k}=0.0" for k in ("rec", "rew", "con", "dyn", "rep")]
    a = agent("loss_scales.bc=1.0", f"bc_to_world_model={str(to_world_model).lower()}", *zero_wm)
    total, _ = a.loss(cycle_batch(), imagine=False)
    total.backward()

    def trained(module):
        return any(p.grad is not None and p.grad.abs().sum() > 0 for p in module.parameters())

    assert trained(a.actor)
    assert trained(a.encoder) == to_world_model and trained(a.rssm) == to_world_model
    assert not any(trained(m) for m in (a.decoder, a.reward, a.cont, a.critic))
