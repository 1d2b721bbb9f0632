"""LaProp with adaptive gradient clipping and linear warmup (reference 2024 revision:
``embodied/jax/opt.py`` and ``agent.py::_make_opt``; paper section 2 uses LaProp, Ziyin et al. 2020).

Per step and per parameter tensor p with gradient g (the reference's optax chain, in order):

1. AGC: g <- g / max(1, |g| / (agc * max(1e-3, |p|)))        (norms over the whole tensor)
2. RMS:  v <- b2 v + (1 - b2) g^2;  u = g / (sqrt(v / (1 - b2^k)) + eps)
3. momentum on the *normalized* update (what makes it LaProp rather than Adam):
         m <- b1 m + (1 - b1) u;   u = m / (1 - b1^k)
4. p <- p - lr_c u, with lr_c = lr * min(1, c / warmup) where c is the 0-based update count
   (optax's linear warmup schedule, so the very first update has lr 0 as in the reference).

Implemented with ``torch._foreach_*`` over all tensors at once (one kernel per op instead of one per
tensor and op: about 10x fewer dispatches for the ~100 tensors of size1m).
"""

from __future__ import annotations

import torch


class LaProp(torch.optim.Optimizer):
    def __init__(self, params, lr=4e-5, agc=0.3, eps=1e-20, beta1=0.9, beta2=0.999, warmup=1000, pmin=1e-3):
        defaults = dict(lr=lr, agc=agc, eps=eps, beta1=beta1, beta2=beta2, warmup=warmup, pmin=pmin)
        super().__init__(params, defaults)

    @staticmethod
    def current_lr(group) -> float:
        count = group.get("count", 0)
        if group["warmup"]:
            return group["lr"] * min(1.0, count / group["warmup"])
        return group["lr"]

    @torch.no_grad()
    def step(self, closure=None):
        for group in self.param_groups:
            params = [p for p in group["params"] if p.grad is not None]
            if not params:
                continue
            lr = self.current_lr(group)
            b1, b2 = group["beta1"], group["beta2"]
            grads = [p.grad for p in params]
            if group["agc"]:
                pnorm = torch.stack(torch._foreach_norm(params)).clamp(min=group["pmin"])
                gnorm = torch.stack(torch._foreach_norm(grads))
                factor = 1.0 / torch.clamp(gnorm / (group["agc"] * pnorm), min=1.0)
                grads = torch._foreach_mul(grads, list(factor.unbind()))
            for p in params:
                if not self.state[p]:
                    self.state[p].update(step=0, nu=torch.zeros_like(p), mu=torch.zeros_like(p))
            states = [self.state[p] for p in params]
            k = states[0]["step"] + 1
            for s in states:
                s["step"] = k
            nus = [s["nu"] for s in states]
            mus = [s["mu"] for s in states]
            torch._foreach_mul_(nus, b2)
            torch._foreach_addcmul_(nus, grads, grads, value=1.0 - b2)
            denom = torch._foreach_div(nus, 1.0 - b2**k)
            torch._foreach_sqrt_(denom)
            torch._foreach_add_(denom, group["eps"])
            updates = torch._foreach_div(grads, denom)
            torch._foreach_mul_(mus, b1)
            torch._foreach_add_(mus, updates, alpha=1.0 - b1)
            torch._foreach_add_(params, mus, alpha=-lr / (1.0 - b1**k))
            group["count"] = group.get("count", 0) + 1
        return None


def regroup_state(state: dict, old: dict[str, list[str]], new: dict[str, list[str]]) -> dict:
    """An optimizer ``state_dict`` saved with the parameter groups ``old`` (group name -> parameter
    names, in order), rearranged for the groups ``new`` over the same parameters. Each parameter's
    moments follow it; a new group takes its hyperparameters and update count (the warmup clock)
    from the old group of its first parameter, its count the highest among its parameters' old groups."""
    if old == new:
        return state
    groups = state["param_groups"]
    if [len(g["params"]) for g in groups] != [len(names) for names in old.values()]:
        raise ValueError("optimizer state: its parameter groups do not match the checkpoint's settings")
    if sorted(n for v in old.values() for n in v) != sorted(n for v in new.values() for n in v):
        raise ValueError("optimizer state: the regrouped parameters are not the saved ones")
    where = {}  # parameter name -> (its saved group, its saved index)
    for g, names in zip(groups, old.values(), strict=True):
        where.update({n: (g, i) for n, i in zip(names, g["params"], strict=True)})
    moments, out, k = {}, [], 0
    for names in new.values():
        sources = [where[n][0] for n in names]
        group = {**sources[0], "count": max(g.get("count", 0) for g in sources), "params": []}
        for n in names:
            if where[n][1] in state["state"]:
                moments[k] = state["state"][where[n][1]]
            group["params"].append(k)
            k += 1
        out.append(group)
    return {"state": moments, "param_groups": out}
