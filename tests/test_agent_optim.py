"""LaProp + adaptive gradient clipping + warmup against hand-computed updates."""

import pytest
import torch

from avsn.agent.optim import LaProp


def test_first_laprop_step_is_lr_times_sign_of_gradient():
    p = torch.nn.Parameter(torch.tensor([10.0, -10.0, 10.0]))
    opt = LaProp([p], lr=0.1, agc=0.0, warmup=0)
    p.grad = torch.tensor([3.0, 0.5, -2.0])
    opt.step()
    # nu_hat = g^2 -> u = g/|g| = sign(g); m_hat = u
    torch.testing.assert_close(p.detach(), torch.tensor([9.9, -10.1, 10.1]))


def test_second_step_normalizes_before_momentum():
    p = torch.nn.Parameter(torch.tensor([5.0]))
    b1, b2, lr = 0.9, 0.999, 0.01
    opt = LaProp([p], lr=lr, agc=0.0, warmup=0, beta1=b1, beta2=b2)
    g1, g2 = 1.0, 4.0
    p.grad = torch.tensor([g1])
    opt.step()
    p.grad = torch.tensor([g2])
    opt.step()
    nu = (1 - b2) * b2 * g1**2 + (1 - b2) * g2**2
    u2 = g2 / (nu / (1 - b2**2)) ** 0.5
    m = b1 * (1 - b1) * 1.0 + (1 - b1) * u2
    expected = 5.0 - lr * 1.0 - lr * m / (1 - b1**2)
    assert p.item() == pytest.approx(expected, rel=1e-6)


def test_warmup_starts_at_zero_and_agc_limits_the_gradient():
    p = torch.nn.Parameter(torch.tensor([1.0]))
    opt = LaProp([p], lr=1.0, agc=0.3, warmup=4)
    p.grad = torch.tensor([100.0])
    opt.step()
    assert p.item() == 1.0  # lr 0 at the first update (count 0), as optax's linear warmup
    assert opt.current_lr(opt.param_groups[0]) == 0.25
    # AGC: |g| = 100 > 0.3 * |p| = 0.3 -> g clipped to 0.3 before entering the second moment
    state = opt.state[p]
    assert state["nu"].item() == pytest.approx((1 - 0.999) * 0.3**2, rel=1e-5)


def test_ac_lr_gives_actor_and_critic_their_own_learning_rate():
    from avsn.agent.bench import cartpole_space
    from avsn.agent.dreamer import Dreamer
    from avsn.agent.dreamer_config import make_config
    from avsn.agent.spaces import obs_spec

    agent = Dreamer(obs_spec(cartpole_space()), 2, make_config("tiny", ["opt.lr=1e-4", "opt.ac_lr=3e-5"]))
    lr_of = {id(p): g["lr"] for g in agent.opt.param_groups for p in g["params"]}
    named = dict(agent.named_parameters())
    for name, p in named.items():
        if name.startswith("slow_critic."):
            assert id(p) not in lr_of  # the slow critic follows the critic by EMA, no gradient
        elif name.startswith(("actor.", "critic.")):
            assert lr_of[id(p)] == 3e-5, name
        else:
            assert lr_of[id(p)] == 1e-4, name
    assert len(lr_of) == sum(1 for n in named if not n.startswith("slow_critic."))
    one = Dreamer(obs_spec(cartpole_space()), 2, make_config("tiny", ["opt.lr=1e-4"]))
    assert [g["lr"] for g in one.opt.param_groups] == [1e-4]  # the 2024 reference: one lr


def test_regroup_state_moves_each_parameters_moments_by_name():
    from avsn.agent.optim import regroup_state

    state = {
        "state": {0: {"nu": "a"}, 1: {"nu": "b"}, 2: {"nu": "c"}},
        "param_groups": [{"lr": 1.0, "count": 7, "params": [0, 1]}, {"lr": 2.0, "count": 5, "params": [2]}],
    }
    old = {"wm": ["enc", "reward"], "ac": ["actor"]}
    new = {"wm": ["enc"], "reward": ["reward"], "ac": ["actor"]}
    out = regroup_state(state, old, new)
    assert out["state"] == {0: {"nu": "a"}, 1: {"nu": "b"}, 2: {"nu": "c"}}
    assert [g["params"] for g in out["param_groups"]] == [[0], [1], [2]]
    assert [(g["lr"], g["count"]) for g in out["param_groups"]] == [(1.0, 7), (1.0, 7), (2.0, 5)]
    back = regroup_state(out, new, {"wm": ["enc", "reward", "actor"]})
    assert back["param_groups"][0]["params"] == [0, 1, 2] and back["param_groups"][0]["count"] == 7
    with pytest.raises(ValueError, match="not the saved ones"):
        regroup_state(state, old, {"wm": ["enc", "reward"], "ac": ["critic"]})
