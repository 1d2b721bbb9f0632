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

Addition, stated: with ``loss_scales.bc`` > 0 the actor also imitates the replayed steps a scripted
guide drove (``is_guided``; behaviour cloning on the posterior states, no gradient into the world
model unless ``bc_to_world_model``). The reference has no such term; the AVSN curriculum's first
stage uses it (docs/agent.md).

Deviation, stated: the reference replays stored latents (``replay_context: 1``) to start each training
sequence from the state the policy had; here every training sequence starts from the zero state (as
DreamerV3 2023 and the PyTorch ports do), so ``train_ratio`` counts ``batch_size * batch_length`` replayed
steps per update.
"""

from __future__ import annotations

import copy
import dataclasses

import torch
import torch.nn.functional as F
from torch import nn

from . import losses as L
from .distributions import Categorical, TwoHot, binary_logp, sample_unimix, symexp_bins
from .dreamer_config import DreamerConfig, OptConfig
from .nets import MLP, Linear
from .optim import LaProp, regroup_state
from .returns import PercentileNormalizer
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


def held(module: nn.Module, *args: torch.Tensor):
    """``module(*args)`` with its parameters detached: the gradient reaches the inputs only."""
    params = {name: p.detach() for name, p in module.named_parameters()}
    return torch.func.functional_call(module, params, args)


class Dreamer(nn.Module):
    """DreamerV3 for dict observations (``spec``) and ``num_actions`` discrete actions."""

    def __init__(self, spec: dict[str, ObsKey], num_actions: int, cfg: DreamerConfig):
        super().__init__()
        self.spec, self.num_actions, self.cfg = spec, num_actions, cfg
        h = cfg.heads
        self.encoder = Encoder(spec, cfg.enc)
        self.rssm = RSSM(cfg.rssm, self.encoder.out_features, num_actions)
        feat = self.rssm.feat_dim
        self.decoder = Decoder(spec, self.rssm.deter_dim, self.rssm.stoch_flat, cfg.dec, cfg.rssm.context)
        self.reward = Head(feat, h.rew_layers, h.units, h.bins, outscale=0.0)
        self.cont = Head(feat, h.con_layers, h.units, 1, outscale=1.0)
        self.actor = Head(feat, h.policy_layers, h.units, num_actions, outscale=h.policy_outscale)
        self.critic = Head(feat, h.value_layers, h.units, h.bins, outscale=0.0)
        self.slow_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.retnorm = PercentileNormalizer(cfg.retnorm_rate, cfg.retnorm_limit)
        self.register_buffer("bins", symexp_bins(h.bins), persistent=False)
        # The world model's training-time functions; compiled with fixed shapes when asked for (the
        # batch is always B*T), while acting (batch 1 or E) keeps calling the eager modules.
        self.train_fns = {
            "encode": self.encoder,
            "decode": self.decoder.loss,
            "obs_step": self.rssm.obs_step,
            "imagine": self._imagine,
        }
        if cfg.compile:
            self.train_fns = {k: torch.compile(f, dynamic=False) for k, f in self.train_fns.items()}
        o = cfg.opt
        named = dict(self.named_parameters())
        groups = [{"params": [named[n] for n in names]} for names in self.opt_groups(o).values()]
        self.opt = LaProp(groups, o.lr, o.agc, o.eps, o.beta1, o.beta2, o.warmup)
        self.apply_opt_schedule()

    def opt_groups(self, o: OptConfig) -> dict[str, list[str]]:
        """Parameter names per optimizer group under ``o``: the world model at ``lr``; actor and
        critic at ``ac_lr`` and the reward head at ``reward_lr`` in groups of their own when set."""
        own = {"ac": (o.ac_lr, ("actor.", "critic.")), "reward": (o.reward_lr, ("reward.",))}
        groups: dict[str, list[str]] = {"wm": []}
        for name, _ in self.named_parameters():
            if name.startswith("slow_critic."):
                continue
            role = next((r for r, (lr, pre) in own.items() if lr is not None and name.startswith(pre)), "wm")
            groups.setdefault(role, []).append(name)
        return groups

    def apply_opt_schedule(self) -> None:
        """Set each group's learning rate and warmup from the config (after loading a state saved
        under another schedule)."""
        o = self.cfg.opt
        rates = {"wm": o.lr, "ac": o.ac_lr, "reward": o.reward_lr}
        for role, group in zip(self.opt_groups(o), self.opt.param_groups, strict=True):
            group["lr"], group["warmup"] = rates[role], o.warmup

    def load_opt_state(self, state: dict, saved: OptConfig) -> None:
        """Load an optimizer state saved with the groups of ``saved`` (the checkpoint's settings),
        moving each parameter's moments to its group under the current settings."""
        self.opt.load_state_dict(regroup_state(state, self.opt_groups(saved), self.opt_groups(self.cfg.opt)))
        self.apply_opt_schedule()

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
    def act(
        self,
        obs: dict[str, torch.Tensor],
        is_first: torch.Tensor,
        state,
        greedy: bool = False,
        generator=None,
    ):
        """One policy step for a batch [N]: returns (actions [N] int64, new state). Samples are drawn
        from ``generator`` (a ``torch.Generator``; the global RNG when None)."""
        deter, stoch, prev = state
        token = self.encoder(obs)
        deter, stoch, _ = self.rssm.obs_step(deter, stoch, prev, token, is_first, generator=generator)
        dist = self.policy_dist(self.feat(deter, stoch))
        action = dist.mode() if greedy else dist.sample(generator)
        return action, (deter, stoch, self.onehot(action))

    # ---- training ------------------------------------------------------------------------------
    def train_step(self, batch: dict[str, torch.Tensor], imagine: bool = True) -> dict[str, float]:
        """One gradient step on ``batch`` (arrays [B, T, ...]); returns scalar metrics."""
        self.train()
        loss, metrics = self.loss(batch, imagine=imagine)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        grads = [p.grad for g in self.opt.param_groups for p in g["params"] if p.grad is not None]
        metrics["grad_norm"] = float(torch.linalg.vector_norm(torch.stack([g.norm() for g in grads])))
        self.opt.step()
        with torch.no_grad():
            rate = self.cfg.slow_rate
            for slow, fast in zip(self.slow_critic.parameters(), self.critic.parameters(), strict=True):
                slow.mul_(1.0 - rate).add_(fast, alpha=rate)
        metrics["loss/total"] = float(loss.detach())
        return metrics

    def loss(self, batch: dict[str, torch.Tensor], imagine: bool = True):
        """The total loss and scalar metrics of one batch (arrays [B, T, ...]), in the configured
        precision (bf16 autocast: matmuls and convolutions; the distributions cast to float32)."""
        bf16 = self.cfg.precision == "bfloat16"
        device = next(self.parameters()).device.type
        with torch.autocast(device, dtype=torch.bfloat16, enabled=bf16):
            return self._loss(batch, imagine)

    def _loss(self, batch: dict[str, torch.Tensor], imagine: bool):
        cfg = self.cfg
        fns = self.train_fns
        is_first = batch["is_first"].bool()
        b, t = is_first.shape
        flat = {k: batch[k].reshape(b * t, *batch[k].shape[2:]) for k in self.spec}
        actions = batch["action"].long()
        prevact = self.onehot(torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], 1))
        losses: dict[str, torch.Tensor] = {}
        metrics: dict[str, float] = {}

        # World model (paper eq. 4, 5)
        tokens = fns["encode"](flat).reshape(b, t, -1)
        deter, stoch, post_logits = self.rssm.observe(tokens, prevact, is_first, step=fns["obs_step"])
        prior_logits = self.rssm.prior_logits(deter)
        post, post_sg = self.rssm.dist(post_logits), self.rssm.dist(post_logits.detach())
        prior, prior_sg = self.rssm.dist(prior_logits), self.rssm.dist(prior_logits.detach())
        losses["dyn"], losses["rep"] = L.kl_losses(post, prior, post_sg, prior_sg, cfg.rssm.free_nats)
        metrics["dyn_ent"] = float(prior_sg.entropy().sum(-1).mean())
        metrics["rep_ent"] = float(post_sg.entropy().sum(-1).mean())
        if cfg.loss_scales.post_ent:
            losses["post_ent"] = post.entropy().sum(-1)  # [B, T]
        feat = self.feat(deter, stoch)  # [B, T, F]
        for k, v in fns["decode"](deter.reshape(b * t, -1), stoch.reshape(b * t, -1), flat).items():
            losses[f"rec/{k}"] = v.reshape(b, t)
        losses["rew"] = self.value(self.reward, feat).loss(batch["reward"].float())
        if cfg.loss_scales.prior_rec:
            losses["prior_rec"] = self._prior_rec_loss(
                deter, prior_logits, prevact, is_first, flat, batch["reward"]
            )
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
                f = feat[:, -k:]
                with torch.no_grad():
                    slowval = self.value(self.slow_critic, f).pred()
                losses["repval"] = L.repl_loss(
                    self.value(self.critic, f),
                    slowval,
                    *(batch[name][:, -k:] for name in ("is_last", "is_terminal", "reward")),
                    img_ret[:, 0].reshape(b, k),
                    cfg.horizon,
                    cfg.lam,
                    cfg.slowreg,
                )

        guided = batch.get("is_guided")  # every replayed batch has it; a synthetic one may not
        if cfg.loss_scales.bc and guided is not None:
            bc_feat = feat if cfg.bc_to_world_model else feat.detach()
            losses["bc"], metrics["bc_acc"] = self._bc_loss(bc_feat, actions, guided.bool())

        total = L.weighted_total(losses, dataclasses.asdict(cfg.loss_scales))
        metrics.update({f"loss/{k}": float(v.detach().mean()) for k, v in losses.items()})
        return total, metrics

    def _prior_rec_loss(self, deter, prior_logits, prevact, is_first, flat, reward) -> torch.Tensor:
        """Reconstruction plus reward loss [B, T] of prior states, the states imagination reads:
        at step t the prior of a random depth h_t in 1..prior_rec_depth (depth 1: deter_t with
        z_t ~ prior_t; depth h: h - 1 imagined steps with the replayed actions from the posterior
        at t - h + 1, never across an episode start). Gradients reach the prior, the GRU, the
        posterior it starts from and the heads, less what ``prior_rec_trains`` leaves out."""
        b, t = deter.shape[:2]
        trains = self.cfg.prior_rec_trains
        if trains in ("prior+heads", "prior"):  # the posterior states the rollouts start from are detached
            deter = deter.detach()
            prior_logits = self.rssm.prior_logits(deter)
        d, z = deter, self.rssm.sample(prior_logits)  # depth 1: [B, T, D], [B, T, S, K]
        want = torch.randint(1, self.cfg.prior_rec_depth + 1, (b, t), device=deter.device)
        ok = torch.ones(b, t, dtype=torch.bool, device=deter.device)  # depth h reachable at t
        pick_d, pick_z = d, z
        act = prevact[:, 1:].reshape(b * (t - 1), -1)  # one-hot action t-1, which leads to step t
        for h in range(2, self.cfg.prior_rec_depth + 1):
            nd, nz, _ = self.rssm.img_step(
                d[:, :-1].reshape(b * (t - 1), -1), z[:, :-1].reshape(b * (t - 1), *z.shape[2:]), act
            )
            # column 0 has no depth-h state: it keeps depth h-1's (and is marked unreachable)
            d = torch.cat([d[:, :1], nd.reshape(b, t - 1, -1)], 1)
            z = torch.cat([z[:, :1], nz.reshape(b, t - 1, *z.shape[2:])], 1)
            ok = torch.cat([torch.zeros_like(ok[:, :1]), ok[:, :-1] & ~is_first[:, 1:]], 1)
            use = (want >= h) & ok  # [B, T]
            pick_d = torch.where(use[..., None], d, pick_d)
            pick_z = torch.where(use[..., None, None], z, pick_z)
        feat = self.feat(pick_d, pick_z)  # [B, T, F]
        pick_d, pick_z = pick_d.reshape(b * t, -1), pick_z.reshape(b * t, -1)
        heads_held = trains in ("prior+posterior", "prior")  # the heads read the prior states, held
        rew = TwoHot(held(self.reward, feat), self.bins) if heads_held else self.value(self.reward, feat)
        loss = rew.loss(reward.float())  # [B, T]
        if self.cfg.prior_rec_scores == "reward":
            return loss
        if heads_held:
            rec = self.decoder.losses(held(self.decoder, pick_d, pick_z), flat)
        else:
            rec = self.train_fns["decode"](pick_d, pick_z, flat)
        return sum(v.reshape(b, t) for v in rec.values()) + loss

    def _bc_loss(self, feat: torch.Tensor, actions: torch.Tensor, guided: torch.Tensor):
        """The actor's mean negative log-likelihood of the guide's actions on the guided steps of
        ``feat`` [B, T, F] (zero without any), and how often its mode is the guide's action. The
        gradient reaches whatever ``feat`` was not detached from."""
        if not bool(guided.any()):
            return torch.zeros((), device=feat.device), 0.0
        policy = self.policy_dist(feat[guided])
        with torch.no_grad():
            acc = float((policy.mode() == actions[guided]).float().mean())
        return L.bc_loss(policy, actions[guided]), acc

    def _imagine(self, deter: torch.Tensor, stoch: torch.Tensor):
        """Roll the prior ``imag_length`` steps from each start [N] without gradients: features
        [N, H+1, F], actions [N, H+1], and the world model's reward, continue and slow-critic
        predictions [N, H+1]."""
        unimix = self.cfg.heads.policy_unimix
        feats, acts = [self.feat(deter, stoch)], []
        for _ in range(self.cfg.imag_length):
            action = sample_unimix(self.actor(feats[-1]), unimix)
            acts.append(action)
            deter, stoch, _ = self.rssm.img_step(deter, stoch, self.onehot(action))
            feats.append(self.feat(deter, stoch))
        acts.append(sample_unimix(self.actor(feats[-1]), unimix))
        feat, act = torch.stack(feats, 1), torch.stack(acts, 1)
        rew = self.value(self.reward, feat).pred()
        con = torch.sigmoid(self.cont(feat).squeeze(-1))
        slowval = self.value(self.slow_critic, feat).pred()
        return feat, act, rew, con, slowval

    def _imagination_loss(self, deter: torch.Tensor, stoch: torch.Tensor):
        """Reference ``imag_loss`` (slowtar False, contdisc True, valnorm/advnorm none)."""
        cfg = self.cfg
        with torch.no_grad():  # imagined trajectories are constants for the actor-critic losses
            start_deter = deter.reshape(-1, deter.shape[-1]).detach()
            start_stoch = stoch.reshape(-1, *stoch.shape[2:]).detach()
            imgfeat, imgact, rew, con, slowval = self.train_fns["imagine"](start_deter, start_stoch)
        policy = self.policy_dist(imgfeat)
        value = self.value(self.critic, imgfeat)
        ret, weight = L.imag_returns(rew, con, value.pred().detach(), cfg.contdisc, cfg.horizon, cfg.lam)
        _, retscale = self.retnorm(ret, update=True)
        out = L.imag_loss(policy, value, imgact, ret, weight, slowval, retscale, cfg.actent, cfg.slowreg)
        adv, ent = out.pop("_adv"), out.pop("_ent")
        metrics = {
            "ent": float(ent.mean()),
            "rand": float(ent.mean() / policy.max_entropy()),
            "ret": float(ret.mean()),
            "val": float(value.pred().detach().mean()),
            "adv": float(adv.mean()),
            "adv_mag": float(adv.abs().mean()),
            "img_rew": float(rew.mean()),
            "img_con": float(con.mean()),
            "retnorm_lo": float(self.retnorm.lo),
            "retnorm_hi": float(self.retnorm.hi),
        }
        return out, metrics, ret.detach()
