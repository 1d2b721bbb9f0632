"""The DreamerV3 agent: world model + actor-critic trained in imagination, one optimizer step per batch.

Follows the reference 2024 revision ``dreamerv3/agent.py`` (``Agent.loss``, ``imag_loss``,
``repl_loss``) and the paper (Hafner et al. 2023), section 2:

- World model loss (eq. 4-5): reconstruction of every observation key, two-hot reward, continue
  (Bernoulli, target = (1 - terminal) * (1 - 1/horizon) with ``contdisc``), KL balancing
  ``1.0 * max(1, KL[sg(q) || p]) + 0.1 * max(1, KL[q || sg(p)])`` (free bits of 1 nat).
- Imagination: from *every* posterior state of the batch (B * T starts), 15 steps of the prior with
  actions sampled from the actor.
- Critic (two-hot, zero-init output): lambda-returns (lam 0.95) bootstrapped with its own
  predictions, plus the regularizer towards an EMA copy of itself (rate 0.02, ``slowreg`` 1), plus the
  replay value loss (``repval``, scale 0.3) on the posterior states of the batch.
- Actor (categorical, 1% unimix): REINFORCE with advantages (R - V) / max(1, P95 - P5) and entropy
  bonus 3e-4, weighted by the imagined continuation probabilities.

Deviation, stated: the reference replays stored latents (``replay_context: 1``) to start each training
sequence from the state the policy had; here every training sequence starts from the zero state (as
DreamerV3 2023 and the PyTorch ports do), so ``train_ratio`` counts ``batch_size * batch_length`` replayed
steps per update.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import nn

from .distributions import Categorical, TwoHot, binary_logp, sample_unimix, symexp_bins
from .dreamer_config import DreamerConfig
from .nets import MLP, Linear
from .optim import LaProp
from .returns import PercentileNormalizer, kl_free_bits, lambda_return
from .rssm import RSSM, Decoder, Encoder
from .spaces import ObsKey


class Head(nn.Module):
    """MLP then one output layer (reference ``MLPHead``); ``outscale=0`` zero-initializes the output."""

    def __init__(self, in_features: int, layers: int, units: int, out_features: int, outscale: float):
        super().__init__()
        self.mlp = MLP(in_features, layers, units)
        self.out = Linear(self.mlp.out_features, out_features, outscale=outscale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.mlp(x))


class Dreamer(nn.Module):
    """DreamerV3 for dict observations (``spec``) and ``num_actions`` discrete actions."""

    def __init__(self, spec: dict[str, ObsKey], num_actions: int, cfg: DreamerConfig):
        super().__init__()
        self.spec, self.num_actions, self.cfg = spec, num_actions, cfg
        h = cfg.heads
        self.encoder = Encoder(spec, cfg.enc)
        self.rssm = RSSM(cfg.rssm, self.encoder.out_features, num_actions)
        feat = self.rssm.feat_dim
        self.decoder = Decoder(spec, cfg.rssm.deter, self.rssm.stoch_flat, cfg.dec)
        self.reward = Head(feat, h.rew_layers, h.units, h.bins, outscale=0.0)
        self.cont = Head(feat, h.con_layers, h.units, 1, outscale=1.0)
        self.actor = Head(feat, h.policy_layers, h.units, num_actions, outscale=h.policy_outscale)
        self.critic = Head(feat, h.value_layers, h.units, h.bins, outscale=0.0)
        self.slow_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.retnorm = PercentileNormalizer(cfg.retnorm_rate, cfg.retnorm_limit)
        self.register_buffer("bins", symexp_bins(h.bins), persistent=False)
        params = [p for n, p in self.named_parameters() if not n.startswith("slow_critic.")]
        o = cfg.opt
        self.opt = LaProp(params, o.lr, o.agc, o.eps, o.beta1, o.beta2, o.warmup)

    # ---- small helpers -------------------------------------------------------------------------
    @staticmethod
    def feat(deter: torch.Tensor, stoch: torch.Tensor) -> torch.Tensor:
        return torch.cat([deter, stoch.flatten(-2)], -1)

    def policy_dist(self, feat: torch.Tensor) -> Categorical:
        return Categorical(self.actor(feat), self.cfg.heads.policy_unimix)

    def value(self, head: nn.Module, feat: torch.Tensor) -> TwoHot:
        return TwoHot(head(feat), self.bins)

    def onehot(self, action: torch.Tensor) -> torch.Tensor:
        return F.one_hot(action.long(), self.num_actions).float()

    # ---- acting --------------------------------------------------------------------------------
    def initial_state(self, batch: int):
        deter, stoch = self.rssm.initial(batch)
        return deter, stoch, torch.zeros(batch, self.num_actions, device=deter.device)

    @torch.no_grad()
    def act(self, obs: dict[str, torch.Tensor], is_first: torch.Tensor, state, greedy: bool = False):
        """One policy step for a batch [N]: returns (actions [N] int64, new state)."""
        deter, stoch, prev = state
        token = self.encoder(obs)
        deter, stoch, _ = self.rssm.obs_step(deter, stoch, prev, token, is_first)
        dist = self.policy_dist(self.feat(deter, stoch))
        action = dist.mode() if greedy else dist.sample()
        return action, (deter, stoch, self.onehot(action))

    # ---- training ------------------------------------------------------------------------------
    def train_step(self, batch: dict[str, torch.Tensor], imagine: bool = True) -> dict[str, float]:
        """One gradient step on ``batch`` (arrays [B, T, ...]); returns scalar metrics."""
        self.train()
        loss, metrics = self.loss(batch, imagine=imagine)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        grads = [p.grad for p in self.opt.param_groups[0]["params"] if p.grad is not None]
        metrics["grad_norm"] = float(torch.linalg.vector_norm(torch.stack([g.norm() for g in grads])))
        self.opt.step()
        with torch.no_grad():
            rate = self.cfg.slow_rate
            for slow, fast in zip(self.slow_critic.parameters(), self.critic.parameters(), strict=True):
                slow.mul_(1.0 - rate).add_(fast, alpha=rate)
        metrics["loss/total"] = float(loss.detach())
        return metrics

    def loss(self, batch: dict[str, torch.Tensor], imagine: bool = True):
        cfg = self.cfg
        is_first = batch["is_first"].bool()
        b, t = is_first.shape
        obs = {k: batch[k] for k in self.spec}
        flat = {k: v.reshape(b * t, *v.shape[2:]) for k, v in obs.items()}
        actions = batch["action"].long()
        prevact = torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], 1)
        prevact = self.onehot(prevact)
        losses: dict[str, torch.Tensor] = {}
        metrics: dict[str, float] = {}

        # World model (paper eq. 4, 5)
        tokens = self.encoder(flat).reshape(b, t, -1)
        deter, stoch, post_logits = self.rssm.observe(tokens, prevact, is_first)
        prior_logits = self.rssm.prior_logits(deter)
        post, post_sg = self.rssm.dist(post_logits), self.rssm.dist(post_logits.detach())
        prior, prior_sg = self.rssm.dist(prior_logits), self.rssm.dist(prior_logits.detach())
        fn = cfg.rssm.free_nats
        losses["dyn"] = kl_free_bits(post_sg.kl(prior).sum(-1), fn)
        losses["rep"] = kl_free_bits(post.kl(prior_sg).sum(-1), fn)
        metrics["dyn_ent"] = float(prior_sg.entropy().sum(-1).mean())
        metrics["rep_ent"] = float(post_sg.entropy().sum(-1).mean())
        feat = self.feat(deter, stoch)  # [B, T, F]
        recon = self.decoder(deter.reshape(b * t, -1), stoch.reshape(b * t, -1))
        for k, v in self.decoder.losses(recon, flat).items():
            losses[f"rec/{k}"] = v.reshape(b, t)
        losses["rew"] = self.value(self.reward, feat).loss(batch["reward"].float())
        con = 1.0 - batch["is_terminal"].float()
        if cfg.contdisc:
            con = con * (1.0 - 1.0 / cfg.horizon)
        losses["con"] = -binary_logp(self.cont(feat).squeeze(-1), con)

        if imagine:
            k = min(cfg.imag_last or t, t)
            img_losses, img_metrics, img_ret = self._imagination_loss(deter[:, -k:], stoch[:, -k:])
            losses.update({name: v.mean(1).reshape(b, k) for name, v in img_losses.items()})
            metrics.update(img_metrics)
            if cfg.repval_loss:
                tail = {name: batch[name][:, -k:] for name in ("is_last", "is_terminal", "reward")}
                boot = img_ret[:, 0].reshape(b, k)
                losses["repval"] = self._replay_value_loss(tail, feat[:, -k:], boot)

        scales = {"dyn": cfg.loss_scales.dyn, "rep": cfg.loss_scales.rep, "rew": cfg.loss_scales.rew}
        scales.update(con=cfg.loss_scales.con, policy=cfg.loss_scales.policy, value=cfg.loss_scales.value)
        scales["repval"] = cfg.loss_scales.repval
        total = 0.0
        for k, v in losses.items():
            scale = cfg.loss_scales.rec if k.startswith("rec/") else scales[k]
            mean = v.mean()
            total = total + scale * mean
            metrics[f"loss/{k}"] = float(mean.detach())
        return total, metrics

    def _imagine(self, deter: torch.Tensor, stoch: torch.Tensor):
        """Roll the prior ``imag_length`` steps from each start; returns feats and actions [N, H+1]."""
        unimix = self.cfg.heads.policy_unimix
        feats, acts = [self.feat(deter, stoch)], []
        for _ in range(self.cfg.imag_length):
            action = sample_unimix(self.actor(feats[-1]), unimix)
            acts.append(action)
            deter, stoch, _ = self.rssm.img_step(deter, stoch, self.onehot(action))
            feats.append(self.feat(deter, stoch))
        acts.append(sample_unimix(self.actor(feats[-1]), unimix))
        return torch.stack(feats, 1), torch.stack(acts, 1)

    def _imagination_loss(self, deter: torch.Tensor, stoch: torch.Tensor):
        """Reference ``imag_loss`` (slowtar False, contdisc True, valnorm/advnorm none)."""
        cfg = self.cfg
        with torch.no_grad():  # imagined trajectories are constants for the actor-critic losses
            start_deter = deter.reshape(-1, deter.shape[-1]).detach()
            start_stoch = stoch.reshape(-1, *stoch.shape[2:]).detach()
            imgfeat, imgact = self._imagine(start_deter, start_stoch)
            rew = self.value(self.reward, imgfeat).pred()
            con = torch.sigmoid(self.cont(imgfeat).squeeze(-1))
            slowval = self.value(self.slow_critic, imgfeat).pred()
        policy = self.policy_dist(imgfeat)
        value = self.value(self.critic, imgfeat)
        val = value.pred()
        tarval = val.detach()
        disc = 1.0 if cfg.contdisc else 1.0 - 1.0 / cfg.horizon
        weight = torch.cumprod(disc * con, 1) / disc
        last = torch.zeros_like(con)
        ret = lambda_return(last, 1.0 - con, rew, tarval, tarval, disc, cfg.lam)  # [N, H]
        _, rscale = self.retnorm(ret, update=True)
        adv = (ret - tarval[:, :-1]) / rscale
        logpi = policy.log_prob(imgact)[:, :-1]
        ent = policy.entropy()[:, :-1]
        w = weight[:, :-1].detach()
        losses = {"policy": w * -(logpi * adv.detach() + cfg.actent * ent)}
        tar_padded = torch.cat([ret, torch.zeros_like(ret[:, -1:])], 1)
        vloss = value.loss(tar_padded) + cfg.slowreg * value.loss(slowval)
        losses["value"] = w * vloss[:, :-1]
        ent, val = ent.detach(), val.detach()
        metrics = {
            "ent": float(ent.mean()),
            "rand": float(ent.mean() / policy.max_entropy()),
            "ret": float(ret.mean()),
            "val": float(val.mean()),
            "adv": float(adv.mean()),
            "adv_mag": float(adv.abs().mean()),
            "img_rew": float(rew.mean()),
            "img_con": float(con.mean()),
            "retnorm_lo": float(self.retnorm.lo),
            "retnorm_hi": float(self.retnorm.hi),
        }
        return losses, metrics, ret.detach()

    def _replay_value_loss(self, batch, feat: torch.Tensor, boot: torch.Tensor) -> torch.Tensor:
        """Reference ``repl_loss``: critic on replayed posterior states (gradients reach the world model)."""
        cfg = self.cfg
        last, term = batch["is_last"].float(), batch["is_terminal"].float()
        rew = batch["reward"].float()
        value = self.value(self.critic, feat)
        with torch.no_grad():
            slowval = self.value(self.slow_critic, feat).pred()
        tarval = value.pred().detach()
        ret = lambda_return(last, term, rew, tarval, boot, 1.0 - 1.0 / cfg.horizon, cfg.lam)
        ret_padded = torch.cat([ret, torch.zeros_like(ret[:, -1:])], 1)
        loss = value.loss(ret_padded) + cfg.slowreg * value.loss(slowval)
        return (1.0 - last[:, :-1]) * loss[:, :-1]
