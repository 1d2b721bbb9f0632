"""``probe_wm_only.py`` with a temporary change to the world model that is not in the package
(used in README.md here: the rows marked *patch*). The latents that are in the package are
overrides of ``probe_wm_only.py`` instead: ``... rssm.latent=probs`` or ``rssm.latent=gaussian``.

    PATCH=broadcast python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=whiten    python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=gumbel    python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=average   python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=decprobs  python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=sharpinit python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=argmax    python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=reldyn    python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 rssm.latent=probs
    PATCH=gruprobs  python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 rssm.latent=probs
    PATCH=retgo     python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 [probe args]
    PATCH=deterdec  python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 rssm.latent=probs
    PATCH=ctxsg     python docs/agent/probe_wm_patched.py runs/griddense_v3_s0 1500 rssm.context=128

- ``broadcast``: a spatial broadcast decoder for the image. The latent (deter ++ stoch) is projected
  to 32 features, tiled over a 16 x 16 map with two coordinate channels (x, y in [-1, 1]), then a
  1x1 convolution to 32 channels, three 3x3 convolutions (RMSNorm + SiLU after each) and one 4x4
  stride-2 transposed convolution to the 32 x 32 image. Every location is drawn by the same weights
  from the latent and its coordinates, so a second object needs no location-specific feature.
- ``whiten``: the image loss ``sum over pixels of e^T M e`` (e: the RGB error), with ``M`` the
  inverse of the replay's pixel-colour covariance (eigenvalues floored at 0.1 of the largest, so
  that a colour direction that never varies is not weighted without bound), scaled to trace 3. The
  goal's green is a rare colour direction, the agent's white the common one (luminance), so this
  weighs the goal's error about as much as the agent's.
- ``gumbel``: a relaxed (Gumbel-softmax, temperature ``TAU``, default 1) sample instead of the
  straight-through one-hot: still random, but continuous, with the reparameterized gradient.
- ``average``: the mean of ``SAMPLES`` (default 4) straight-through one-hot samples of each
  categorical: between the one-hot (1) and the probabilities (many). The sampling noise falls as
  1/sqrt(SAMPLES) (per class about sqrt(p (1 - p) / SAMPLES): 0.43 for one sample at p = 0.25,
  0.11 for 16, 0.05 for 64), and what the decoder can read stays bounded by the samples drawn.
- ``decprobs``: the decoder reads the posterior's class probabilities, everything else (the GRU,
  the reward and continue heads, the read-out of the probe) the straight-through one-hot sample.
  The image loss then trains the posterior without sampling noise, as ``rssm.latent=probs`` does,
  while the prior still has to predict a sampled code. The probe's ``rec_err`` figures are drawn
  from the sample and so do not show what this decoder was trained on.
- ``sharpinit``: the posterior's logit layer starts ``SCALE`` (default 10) times larger, so that
  the untrained posterior already commits to a class per categorical: its one-hot sample is then
  close to a fixed function of the input (a random code of the whole frame) instead of noise, as
  the probabilities are from the start. Training is unchanged.
- ``argmax``: the stochastic state is the one-hot of each categorical's most likely class, with the
  straight-through gradient of its probabilities: discrete like the reference's sample, noiseless
  like the probabilities. With ``DYN=ce`` the dynamics loss is the prior's cross-entropy on the
  posterior's class (free bits as before) instead of the KL, so that the prior is made to predict
  exactly the code the decoder reads.
- ``reldyn``: the dynamics loss is the prior's squared error on the posterior's class
  probabilities, per categorical divided by the posterior's own variance over the batch (held
  fixed), summed over the categoricals: the share of the code's variation the prior misses, which
  no rescaling of the code can make small. Meant for ``rssm.latent=probs``, whose posterior codes
  the frame in small deviations that the KL weighs by their square. The representation loss stays
  the KL.
- ``gruprobs`` (with ``rssm.latent=probs``): the state carried from step to step is the class
  probabilities, so the GRU reads them without noise (in the posterior and in imagination), while
  everything that reads the state (the decoder, the reward and continue heads, the actor, the
  probe's read-outs) reads a straight-through one-hot sample drawn from them, as in the
  reference. The opposite of ``decprobs``: the decoder's noise makes the posterior commit, and a
  detail too faint for the sample can still reach deter through the GRU and be drawn from there.
- ``ctxsg`` (with ``rssm.context``): the prior and the posterior read the static context
  detached, so that only the decoder and the reward and continue heads shape it; the KL terms
  then cannot trade the goal in the context for the agent's starting cell.
- ``retgo``: a value target for the world model, as MuZero's value loss trains its representation.
  The critic head (idle in a world-model-only probe) reads the posterior feature, not detached,
  and is trained on the replay's discounted return-to-go of each step (computed once from the
  loaded replay, gamma ``1 - 1/horizon``, cut at episode ends), with the critic's two-hot loss
  times ``RETGO`` (default 1). The return depends on the distance to the goal, which the reward
  of one step barely does, so the posterior is asked for the goal by a second road beside the
  decoder's.
- ``deterdec``: a second image decoder (the stock design, weights of its own) draws the frame
  from deter alone (the stochastic input zero), with the image loss times ``DETERDEC`` (default
  1) and its gradient reaching the GRU. Nothing else asks deter to carry what the posterior codes
  afresh from each frame (the static goal, above all); this does. Its weights have an optimizer
  of their own, the world model's settings.

The policy file of the run is loaded with the stock decoder (it only gives the observation spec).
"""

from __future__ import annotations

import os
import runpy
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from avsn.agent import cnn, dreamer, rssm, weights
from avsn.agent.dreamer_config import make_config
from avsn.agent.nets import Linear
from avsn.agent.optim import LaProp
from avsn.agent.replay import Replay
from avsn.agent.returns import kl_free_bits

PROJ, CHANNELS, LAYERS = 32, 32, 3  # the broadcast decoder's widths


class BroadcastDecoder(nn.Module):
    """latent -> image [N, H, W, C] in [0, 1], drawn at H/2 x W/2 then upsampled once."""

    def __init__(self, deter: int, stoch_flat: int, height: int, width: int, channels: int, cfg):
        super().__init__()
        self.res = (height // 2, width // 2)
        self.proj = Linear(deter + stoch_flat, PROJ)
        ys, xs = torch.meshgrid(
            torch.linspace(-1, 1, self.res[0]), torch.linspace(-1, 1, self.res[1]), indexing="ij"
        )
        self.register_buffer("coords", torch.stack([xs, ys])[None])  # [1, 2, h, w]
        layers: list[nn.Module] = [cnn._init(nn.Conv2d(PROJ + 2, CHANNELS, 1), PROJ + 2)]
        layers.append(cnn.ChannelNormAct(CHANNELS))
        for _ in range(LAYERS):
            layers += [cnn.conv(CHANNELS, CHANNELS, 3), cnn.ChannelNormAct(CHANNELS)]
        layers.append(cnn.conv_up(CHANNELS, channels))
        self.net = nn.Sequential(*layers)

    def forward(self, deter: torch.Tensor, stoch_flat: torch.Tensor) -> torch.Tensor:
        n, (h, w) = deter.shape[0], self.res
        z = self.proj(torch.cat([stoch_flat, deter], -1))[:, :, None, None].expand(n, PROJ, h, w)
        x = torch.cat([z, self.coords.expand(n, 2, h, w)], 1)
        return torch.sigmoid(self.net(x)).permute(0, 2, 3, 1)


def whitened_image_loss(run: str, floor: float = 0.1):
    """An ``rssm.image_loss`` replacement: squared error under the inverse colour covariance."""
    images = np.load(f"{run}/replay.npz")["data/image"]  # [E, slots, H, W, 3]
    px = images.reshape(-1, 3)[::97].astype(np.float64) / 255.0
    lam, vec = np.linalg.eigh(np.cov(px.T))
    metric = vec @ np.diag(1.0 / np.maximum(lam, floor * lam.max())) @ vec.T
    metric = torch.tensor(3.0 * metric / np.trace(metric), dtype=torch.float32)
    print("colour metric", metric.tolist(), flush=True)

    def loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        err = pred - target.float() / 255.0  # [N, H, W, 3]
        return ((err @ metric) * err).flatten(1).sum(-1)

    return loss


def load_with_stock_decoder(load):
    def loaded(*args, **kwargs):
        patched, rssm.ConvDecoder = rssm.ConvDecoder, cnn.ConvDecoder
        try:
            return load(*args, **kwargs)
        finally:
            rssm.ConvDecoder = patched

    return loaded


def replace_dynamics_loss(dynamics) -> None:
    """The world model's dynamics loss becomes ``dynamics(post_sg, prior, free_nats)`` [B, T]; the
    representation loss stays the package's KL."""
    kl_losses = dreamer.L.kl_losses

    def losses(post, prior, post_sg, prior_sg, free_nats):
        _, rep = kl_losses(post, prior, post_sg, prior_sg, free_nats)
        return dynamics(post_sg, prior, free_nats), rep

    dreamer.L.kl_losses = losses


def returns_to_go(data: dict[str, np.ndarray], gamma: float) -> np.ndarray:
    """Discounted return from each replayed step [E, slots]: G_t = r_{t+1} + gamma (1 - term_{t+1})
    G_{t+1}, and 0 where step t is the last of its stream or the next step starts an episode."""
    reward, first, term = data["reward"], data["is_first"].astype(bool), data["is_terminal"].astype(bool)
    out = np.zeros(reward.shape, np.float32)
    for t in range(reward.shape[1] - 2, -1, -1):
        cont = ~first[:, t + 1]
        out[:, t] = cont * (reward[:, t + 1] + gamma * ~term[:, t + 1] * out[:, t + 1])
    return out


def add_world_model_loss(name: str, scale: float, loss_fn) -> None:
    """The world model's total loss gains ``scale * mean(loss_fn(model, batch, deter, stoch))``,
    of the posterior's deter [B, T, D] and stoch [B, T, ...] (gradients reach the world model);
    its mean is reported as the metric ``loss/NAME``."""
    loss = dreamer.Dreamer._loss

    def with_loss(self, batch, imagine):
        seen = []  # the posterior's (deter, stoch): the first feature _loss builds
        self.feat = lambda deter, stoch: seen.append((deter, stoch)) or dreamer.Dreamer.feat(deter, stoch)
        try:
            total, metrics = loss(self, batch, imagine)
        finally:
            del self.feat
        extra = loss_fn(self, batch, *seen[0])
        metrics[f"loss/{name}"] = float(extra.detach().mean())
        return total + scale * extra.mean(), metrics

    dreamer.Dreamer._loss = with_loss


def main() -> None:
    patch = os.environ.get("PATCH")
    if len(sys.argv) < 3:
        sys.exit(__doc__.split("\n\n")[1])
    if patch == "broadcast":
        rssm.ConvDecoder = BroadcastDecoder
        weights.load_policy_file = load_with_stock_decoder(weights.load_policy_file)
    elif patch == "gumbel":
        tau = float(os.environ.get("TAU", "1.0"))

        def relaxed(self, logits, generator=None):
            logp = self.dist(logits).logits  # unimix log-probabilities [N, S, K]
            u = torch.rand(logp.shape, generator=generator, device=logp.device).clamp_(1e-6, 1 - 1e-6)
            return torch.softmax((logp - torch.log(-torch.log(u))) / tau, -1)

        rssm.RSSM.sample = relaxed
    elif patch == "average":
        count = int(os.environ.get("SAMPLES", "4"))

        def averaged(self, logits, generator=None):
            dist = self.dist(logits)
            index = torch.stack([dist.sample(generator) for _ in range(count)])  # [SAMPLES, N, S]
            return dist.onehot_straight_through(index).mean(0)

        rssm.RSSM.sample = averaged
    elif patch == "decprobs":
        observe, init = rssm.RSSM.observe, dreamer.Dreamer.__init__

        def observing(self, *args, **kwargs):
            deter, stoch, logits = observe(self, *args, **kwargs)
            self.last_probs = self.dist(logits).probs  # [B, T, S, K], the pass the decoder follows
            return deter, stoch, logits

        def reading_probs(self, *args, **kwargs):
            init(self, *args, **kwargs)
            decode = self.train_fns["decode"]
            self.train_fns["decode"] = lambda deter, stoch, obs: decode(
                deter, self.rssm.last_probs.reshape(stoch.shape), obs
            )

        rssm.RSSM.observe, dreamer.Dreamer.__init__ = observing, reading_probs
    elif patch == "sharpinit":
        scale, init = float(os.environ.get("SCALE", "10")), dreamer.Dreamer.__init__

        def sharpened(self, *args, **kwargs):
            init(self, *args, **kwargs)
            with torch.no_grad():
                self.rssm.obslogit.weight.mul_(scale)

        dreamer.Dreamer.__init__ = sharpened
    elif patch == "argmax":
        dyn_ce = os.environ.get("DYN", "kl") == "ce"

        def most_likely(self, logits, generator=None):
            dist = self.dist(logits)
            index = dist.mode()
            if not torch.is_grad_enabled():
                return torch.nn.functional.one_hot(index, logits.shape[-1]).to(logits.dtype)
            return dist.onehot_straight_through(index)

        rssm.RSSM.sample = most_likely
        if dyn_ce:

            def ce_dynamics(post_sg, prior, free_nats):
                ce = -prior.log_prob(post_sg.mode()).sum(-1)  # [B, T]
                return kl_free_bits(ce, free_nats)

            replace_dynamics_loss(ce_dynamics)
    elif patch == "reldyn":

        def relative_dynamics(post_sg, prior, free_nats):
            target = post_sg.probs  # [B, T, S, K]
            spread = (target - target.mean((0, 1))).square().sum(-1).mean((0, 1))  # [S]
            miss = (prior.probs - target).square().sum(-1)  # [B, T, S]
            return (miss / (spread + 1e-8)).sum(-1)

        replace_dynamics_loss(relative_dynamics)
    elif patch == "gruprobs":
        decode = rssm.Decoder.forward

        def sampled(stoch: torch.Tensor) -> torch.Tensor:
            """A straight-through one-hot sample [..., S, K] of the probabilities ``stoch``."""
            dist = dreamer.Categorical(torch.log(stoch.clamp_min(1e-8)))
            return dist.onehot_straight_through(dist.sample())

        def decoding_a_sample(self, deter, stoch_flat):
            stoch = stoch_flat.reshape(*stoch_flat.shape[:-1], -1, self.classes_per_group)
            return decode(self, deter, sampled(stoch).flatten(-2))

        def knowing_classes(self, *args, **kwargs):
            init(self, *args, **kwargs)
            self.decoder.classes_per_group = self.cfg.rssm.classes

        def sampled_feat(deter: torch.Tensor, stoch: torch.Tensor) -> torch.Tensor:
            return torch.cat([deter, sampled(stoch).flatten(-2)], -1)

        init = dreamer.Dreamer.__init__
        dreamer.Dreamer.__init__, rssm.Decoder.forward = knowing_classes, decoding_a_sample
        dreamer.Dreamer.feat = staticmethod(sampled_feat)
    elif patch == "retgo":
        scale, load = float(os.environ.get("RETGO", "1.0")), Replay.load

        def loading_returns(self, path):
            load(self, path)
            horizon = make_config("size1m", []).horizon
            self.data["retgo"] = returns_to_go(self.data, 1.0 - 1.0 / horizon)

        def return_loss(self, batch, deter, stoch):
            feat = dreamer.Dreamer.feat(deter, stoch)
            return self.value(self.critic, feat).loss(batch["retgo"].float())  # [B, T]

        Replay.load = loading_returns
        add_world_model_loss("retgo", scale, return_loss)
    elif patch == "deterdec":
        scale = float(os.environ.get("DETERDEC", "1.0"))
        init, step = dreamer.Dreamer.__init__, dreamer.Dreamer.train_step

        def with_deter_decoder(self, spec, num_actions, cfg):
            init(self, spec, num_actions, cfg)
            h, w, c = spec["image"].shape
            decoder = cnn.ConvDecoder(cfg.rssm.deter, self.rssm.stoch_flat, h, w, c, cfg.dec)
            o = cfg.opt
            opt = LaProp(
                [{"params": list(decoder.parameters())}], o.lr, o.agc, o.eps, o.beta1, o.beta2, o.warmup
            )
            # not registered as submodules: the run's policy.pt loads without them
            object.__setattr__(self, "deter_decoder", decoder)
            object.__setattr__(self, "deter_opt", opt)

        def deter_loss(self, batch, deter, stoch):
            b, t = deter.shape[:2]
            image = batch["image"].reshape(b * t, *batch["image"].shape[2:])
            flat_deter, zeros = deter.reshape(b * t, -1), torch.zeros_like(stoch.reshape(b * t, -1))
            return rssm.image_loss(self.deter_decoder(flat_deter, zeros), image)  # [B*T]

        def stepping_both(self, batch, imagine=True):
            self.deter_opt.zero_grad(set_to_none=True)
            metrics = step(self, batch, imagine)  # its backward fills the deter decoder's gradients too
            self.deter_opt.step()
            return metrics

        dreamer.Dreamer.__init__, dreamer.Dreamer.train_step = with_deter_decoder, stepping_both
        add_world_model_loss("deterdec", scale, deter_loss)
    elif patch == "ctxsg":
        prior_logits, init = rssm.RSSM.prior_logits, rssm.RSSM.__init__

        def held_context(self, deter):  # [..., D + C] -> the same, the context detached
            h, ctx = self.split_deter(deter)
            return torch.cat([h, ctx.detach()], -1)

        def prior_reading_held(self, deter):
            return prior_logits(self, held_context(self, deter))

        def posterior_reading_held(self, cfg, token_dim, num_actions):
            init(self, cfg, token_dim, num_actions)
            mlp, width = self.obs_mlp, self.deter_dim
            # obs_mlp reads [deter ++ token]: hold the context's columns only
            self.obs_mlp.forward = lambda x: type(mlp).forward(
                mlp, torch.cat([held_context(self, x[..., :width]), x[..., width:]], -1)
            )

        rssm.RSSM.prior_logits, rssm.RSSM.__init__ = prior_reading_held, posterior_reading_held
    elif patch == "whiten":
        rssm.image_loss = whitened_image_loss(sys.argv[1])
    else:
        names = "broadcast, gumbel, average, decprobs, sharpinit, argmax, reldyn, gruprobs, retgo, deterdec,"
        names += " ctxsg or whiten"
        sys.exit(f"PATCH={patch!r}: expected PATCH={names}")
    probe = Path(__file__).with_name("probe_wm_only.py")
    sys.argv = [str(probe), *sys.argv[1:]]
    runpy.run_path(str(probe), run_name="__main__")


if __name__ == "__main__":
    main()
