"""DreamerV3's losses as pure functions of tensors (reference 2024 ``agent.py``: ``loss``,
``imag_loss``, ``repl_loss``). Nothing here holds or changes state: the caller passes the heads'
outputs, the normalizer's scale and the config's constants, and gets per-element losses back.

Shapes: B batch, T replayed steps, N = imagination starts, H+1 imagined states per start.
"""

from __future__ import annotations

import torch

from .distributions import Categorical, TwoHot
from .returns import kl_free_bits, lambda_return


def kl_losses(
    post: Categorical, prior: Categorical, post_sg: Categorical, prior_sg: Categorical, free_nats: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Paper eq. (5): dynamics loss KL[sg(q) || p] and representation loss KL[q || sg(p)], each [B, T]
    and clipped below at ``free_nats``; distributions over [B, T, S, K]."""
    dyn = kl_free_bits(post_sg.kl(prior).sum(-1), free_nats)
    rep = kl_free_bits(post.kl(prior_sg).sum(-1), free_nats)
    return dyn, rep


def imag_returns(
    rew: torch.Tensor, con: torch.Tensor, tarval: torch.Tensor, contdisc: bool, horizon: int, lam: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Lambda-returns [N, H] of imagined trajectories and their weights [N, H+1].

    ``rew``, ``con`` (continue probability) and ``tarval`` (critic prediction) are [N, H+1]. With
    ``contdisc`` the continue prediction already carries the discount (reference default).
    """
    disc = 1.0 if contdisc else 1.0 - 1.0 / horizon
    weight = torch.cumprod(disc * con, 1) / disc
    ret = lambda_return(torch.zeros_like(con), 1.0 - con, rew, tarval, tarval, disc, lam)
    return ret, weight


def imag_loss(
    policy: Categorical,
    value: TwoHot,
    imgact: torch.Tensor,
    ret: torch.Tensor,
    weight: torch.Tensor,
    slowval: torch.Tensor,
    retscale: torch.Tensor,
    actent: float,
    slowreg: float,
) -> dict[str, torch.Tensor]:
    """Actor and critic losses [N, H] on imagined trajectories (reference ``imag_loss``).

    Actor: REINFORCE with advantages (R - V) / S (S from the return normalizer) and an entropy bonus;
    critic: two-hot regression to the lambda-returns plus a pull toward the slow critic's prediction.
    Both weighted by the imagined probability of still being alive.
    """
    tarval = value.pred().detach()
    adv = (ret - tarval[:, :-1]) / retscale
    logpi = policy.log_prob(imgact)[:, :-1]
    ent = policy.entropy()[:, :-1]
    w = weight[:, :-1].detach()
    ret_padded = torch.cat([ret, torch.zeros_like(ret[:, -1:])], 1)
    vloss = value.loss(ret_padded) + slowreg * value.loss(slowval)
    return {
        "policy": w * -(logpi * adv.detach() + actent * ent),
        "value": w * vloss[:, :-1],
        "_adv": adv.detach(),
        "_ent": ent.detach(),
    }


def repl_loss(
    value: TwoHot,
    slowval: torch.Tensor,
    last: torch.Tensor,
    term: torch.Tensor,
    rew: torch.Tensor,
    boot: torch.Tensor,
    horizon: int,
    lam: float,
    slowreg: float,
) -> torch.Tensor:
    """Critic loss [B, K-1] on replayed posterior states (reference ``repl_loss``), bootstrapped with
    the imagined returns ``boot`` [B, K]; its gradients reach the world model."""
    tarval = value.pred().detach()
    ret = lambda_return(last.float(), term.float(), rew.float(), tarval, boot, 1.0 - 1.0 / horizon, lam)
    ret_padded = torch.cat([ret, torch.zeros_like(ret[:, -1:])], 1)
    loss = value.loss(ret_padded) + slowreg * value.loss(slowval)
    return (1.0 - last.float()[:, :-1]) * loss[:, :-1]


def bc_loss(policy: Categorical, action: torch.Tensor) -> torch.Tensor:
    """Behaviour cloning: the mean negative log-likelihood of the demonstrated ``action`` [N] under
    ``policy`` (over [N] states)."""
    return -policy.log_prob(action).mean()


def weighted_total(losses: dict[str, torch.Tensor], scales: dict[str, float]) -> torch.Tensor:
    """sum_k scale_k * mean(loss_k); reconstruction keys ``rec/<key>`` share the scale ``rec``."""
    total = torch.zeros(())
    for k, v in losses.items():
        total = total + scales["rec" if k.startswith("rec/") else k] * v.mean()
    return total
