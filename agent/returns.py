"""Returns and their normalization (paper section 2, "Critic learning" / "Actor learning";
reference 2024 revision: ``agent.py::lambda_return`` and ``embodied/jax/utils.py::Normalize``).

- :func:`lambda_return`: the bootstrapped lambda-return
  R_t = r_{t+1} + g c_{t+1} ((1 - l) V_{t+1} + l R_{t+1}).
- :class:`PercentileNormalizer`: the return scale S = max(1, EMA(P95) - EMA(P5)) used to normalize
  advantages, EMA rate 0.01, no debiasing (reference ``retnorm: {impl: perc, rate: 0.01, limit: 1.0,
  perclo: 5, perchi: 95, debias: False}``).
- :func:`kl_free_bits`: KL clipped from below at the free-bits level (1 nat), paper eq. (5).
"""

from __future__ import annotations

import torch
from torch import nn


def lambda_return(
    last: torch.Tensor,
    term: torch.Tensor,
    rew: torch.Tensor,
    val: torch.Tensor,
    boot: torch.Tensor,
    disc: float,
    lam: float,
) -> torch.Tensor:
    """Lambda-returns [B, T-1] from sequences [B, T] (index t: the state at step t).

    ``rew[:, t]`` is the reward that arrived with state t, ``term[:, t]`` whether state t is terminal
    (no value after it), ``last[:, t]`` whether the sequence is cut at t (no lambda-mixing across it),
    ``val`` the value estimates mixed in with weight (1 - lam), ``boot`` the bootstrap values (the
    last column seeds the recursion). The reference's exact recursion:

        R_{T-1} = boot_{T-1}
        R_t = r_{t+1} + disc (1 - term_{t+1}) [ (1 - lam c_{t+1}) boot_{t+1} + lam c_{t+1} R_{t+1} ]

    with c = 1 - last. (The reference passes ``val`` for shape checking only; the mixed-in value is
    ``boot``, which equals ``val`` in imagination.)
    """
    if not (last.shape == term.shape == rew.shape == val.shape == boot.shape):
        raise ValueError(
            "lambda_return: all inputs must have one shape [B, T], got "
            f"last={tuple(last.shape)} term={tuple(term.shape)} rew={tuple(rew.shape)} "
            f"val={tuple(val.shape)} boot={tuple(boot.shape)}"
        )
    live = (1.0 - term.float())[:, 1:] * disc
    cont = (1.0 - last.float())[:, 1:] * lam
    interm = rew[:, 1:] + (1.0 - cont) * live * boot[:, 1:]
    rets = [boot[:, -1]]
    for t in reversed(range(live.shape[1])):
        rets.append(interm[:, t] + live[:, t] * cont[:, t] * rets[-1])
    return torch.stack(list(reversed(rets))[:-1], 1)


class PercentileNormalizer(nn.Module):
    """EMA of the 5th and 95th percentile of returns; ``stats()`` gives (offset, scale).

    scale = max(limit, hi - lo): returns are only scaled *down* when their spread exceeds ``limit``
    (1.0), so small returns from sparse rewards are not amplified (paper: "Return normalization").
    State lives in buffers so it is saved with the model's state_dict.
    """

    def __init__(self, rate: float = 0.01, limit: float = 1.0, perclo: float = 5.0, perchi: float = 95.0):
        super().__init__()
        self.rate, self.limit, self.perclo, self.perchi = rate, limit, perclo, perchi
        self.register_buffer("lo", torch.zeros(()))
        self.register_buffer("hi", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.detach().float().flatten()
        q = torch.quantile(x, torch.tensor([self.perclo / 100.0, self.perchi / 100.0], dtype=x.dtype))
        self.lo.mul_(1.0 - self.rate).add_(self.rate * q[0])
        self.hi.mul_(1.0 - self.rate).add_(self.rate * q[1])

    def stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.lo.clone(), torch.clamp(self.hi - self.lo, min=self.limit)

    def forward(self, x: torch.Tensor, update: bool) -> tuple[torch.Tensor, torch.Tensor]:
        if update:
            self.update(x)
        return self.stats()


def kl_free_bits(kl: torch.Tensor, free_nats: float) -> torch.Tensor:
    """max(free_nats, kl): below the free-bits level the term gives no gradient (paper eq. 5)."""
    return torch.clamp(kl, min=free_nats) if free_nats else kl
