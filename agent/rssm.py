"""The world model's networks: RSSM with a block GRU, encoder and decoder for dict observations.

Follows the reference 2024 revision ``dreamerv3/rssm.py`` (``RSSM``, ``Encoder``, ``Decoder``) and the
paper's section 2 ("World model learning"):

- deterministic state h (``deter``) updated by a block-diagonal GRU (``blocks`` groups, each seeing
  the whole previous stochastic state and action through shared input projections);
- stochastic state z (``stoch`` categoricals of ``classes`` classes) with 1% unimix and
  straight-through one-hot samples (or, as options, the class probabilities themselves, or
  ``stoch x classes`` diagonal Gaussians, whose parameters are twice as wide);
  posterior q(z | h, tokens), prior p(z | h);
- encoder: symlog'd vectors and one-hot discrete keys into an MLP, images (uint8, /255 - 0.5) into a
  CNN (:mod:`.cnn`: the reference's stride-1 convolutions + 2x2 max pooling, or the 2023 paper's
  strided ones);
- decoder: MLP heads for vectors (symlog MSE) and discrete keys (categorical), and an image decoder
  that builds the lowest-resolution feature map from ``deter`` through a block-linear layer
  (``bspace`` groups) plus a projection of ``stoch``, then upsamples to a sigmoid image with an MSE
  loss summed over pixels.

- optional static context (``rssm.context`` > 0, not in the reference): a noiseless code of an
  episode's first frame, appended to deter, set at each first step and held through imagination.

Tensors: images [N, H, W, C] uint8 at the interface, NCHW inside; latents deter [N, D (+ context)],
stoch [N, S, K].
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .cnn import ConvDecoder, ConvEncoder
from .distributions import Categorical, Gaussian, sample_unimix
from .dreamer_config import DecoderConfig, EncoderConfig, RSSMConfig
from .nets import MLP, BlockLinear, DenseNormAct, Linear, RMSNorm, symlog
from .spaces import ObsKey


def _image_keys(spec: dict[str, ObsKey]) -> list[str]:
    return [k for k, v in spec.items() if v.kind == "image"]


def _flat_keys(spec: dict[str, ObsKey]) -> list[str]:
    return [k for k, v in spec.items() if v.kind != "image"]


class Encoder(nn.Module):
    """Dict observation -> token vector [N, E] (vectors MLP ++ flattened CNN features)."""

    def __init__(self, spec: dict[str, ObsKey], cfg: EncoderConfig):
        super().__init__()
        self.spec, self.cfg = spec, cfg
        self.flat_keys = _flat_keys(spec)
        self.img_keys = _image_keys(spec)
        self.out_features = 0
        if self.flat_keys:
            width = sum(spec[k].size for k in self.flat_keys)
            self.mlp = MLP(width, cfg.layers, cfg.units)
            self.out_features += self.mlp.out_features
        if self.img_keys:
            h, w = spec[self.img_keys[0]].shape[:2]
            cin = sum(spec[k].shape[2] for k in self.img_keys)
            self.cnn = ConvEncoder(h, w, cin, cfg)
            self.out_features += self.cnn.out_features

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        outs = []
        if self.flat_keys:
            parts = []
            for k in self.flat_keys:
                key, x = self.spec[k], obs[k]
                if key.kind == "discrete":
                    parts.append(F.one_hot(x.long(), key.classes).float())
                else:
                    x = x.float().reshape(x.shape[0], -1)
                    parts.append(symlog(x) if self.cfg.symlog else x)
            outs.append(self.mlp(torch.cat(parts, -1)))
        if self.img_keys:
            x = (
                torch.cat([obs[k] for k in self.img_keys], -1)
                if len(self.img_keys) > 1
                else obs[self.img_keys[0]]
            )
            outs.append(self.cnn(x))  # [N, H, W, C] uint8 -> [N, F]
        return torch.cat(outs, -1)


class Decoder(nn.Module):
    """Reconstruction losses per observation key, each [N] (summed over the key's elements)."""

    def __init__(
        self, spec: dict[str, ObsKey], deter: int, stoch_flat: int, cfg: DecoderConfig, context: int = 0
    ):
        """``deter`` includes the RSSM's static context, its last ``context`` values."""
        super().__init__()
        self.spec = spec
        self.flat_keys = _flat_keys(spec)
        self.img_keys = _image_keys(spec)
        self.per_key = cfg.vector_trunk == "per_key"
        if self.flat_keys:
            feat = deter + stoch_flat
            if self.per_key:
                self.mlps = nn.ModuleDict({k: MLP(feat, cfg.layers, cfg.units) for k in self.flat_keys})
                width = next(iter(self.mlps.values())).out_features
            else:  # the reference's one trunk (parameter names mlp.*, as before)
                self.mlp = MLP(feat, cfg.layers, cfg.units)
                width = self.mlp.out_features
            self.heads = nn.ModuleDict({k: Linear(width, spec[k].size) for k in self.flat_keys})
        if self.img_keys:
            h, w = spec[self.img_keys[0]].shape[:2]
            channels = sum(spec[k].shape[2] for k in self.img_keys)
            self.image = ConvDecoder(deter, stoch_flat, h, w, channels, cfg, context)

    def forward(self, deter: torch.Tensor, stoch_flat: torch.Tensor) -> dict[str, torch.Tensor]:
        """Predictions: vectors in symlog space, discrete keys as logits, images in [0, 1]."""
        out = {}
        if self.flat_keys:
            x = torch.cat([stoch_flat, deter], -1)
            if self.per_key:
                out.update({k: head(self.mlps[k](x)) for k, head in self.heads.items()})
            else:
                x = self.mlp(x)
                out.update({k: head(x) for k, head in self.heads.items()})
        if self.img_keys:
            img = self.image(deter, stoch_flat)
            sizes = [self.spec[k].shape[2] for k in self.img_keys]
            out.update(dict(zip(self.img_keys, torch.split(img, sizes, -1), strict=True)))
        return out

    def losses(self, pred: dict[str, torch.Tensor], obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        losses = {}
        for k, p in pred.items():
            key, target = self.spec[k], obs[k]
            if key.kind == "image":
                losses[k] = image_loss(p, target)
            elif key.kind == "discrete":
                losses[k] = F.cross_entropy(p, target.long(), reduction="none")
            else:
                losses[k] = (p - symlog(target.float().reshape(p.shape))).square().sum(-1)
        return losses

    def loss(
        self, deter: torch.Tensor, stoch_flat: torch.Tensor, obs: dict[str, torch.Tensor]
    ) -> dict[str, torch.Tensor]:
        """Reconstruction loss per key [N] straight from the latents (one function to compile)."""
        return self.losses(self(deter, stoch_flat), obs)


def image_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Squared error summed over pixels [N], prediction in [0, 1] against a uint8 target."""
    return (pred - target.float() / 255.0).square().flatten(1).sum(-1)


class RSSM(nn.Module):
    """Recurrent state-space model (reference ``rssm.RSSM``; paper eq. 3)."""

    def __init__(self, cfg: RSSMConfig, token_dim: int, num_actions: int):
        super().__init__()
        self.cfg = cfg
        d, hid, g = cfg.deter, cfg.hidden, cfg.blocks
        self.num_actions = num_actions
        self.stoch_flat = cfg.stoch * cfg.classes
        # per group of the stochastic state: its K logits, or K means and K deviations
        self.params_per_group = 2 * cfg.classes if cfg.latent == "gaussian" else cfg.classes
        self.dynin0 = DenseNormAct(d, hid)
        self.dynin1 = DenseNormAct(self.stoch_flat, hid)
        self.dynin2 = DenseNormAct(num_actions, hid)
        hidden = []
        width = d + g * 3 * hid
        for _ in range(cfg.dynlayers):
            hidden += [BlockLinear(width, d, g), RMSNorm(d), nn.SiLU()]
            width = d
        self.dynhid = nn.Sequential(*hidden)
        self.dyngru = BlockLinear(width, 3 * d, g)
        # The state everything else reads as "deter": the GRU's h, then the static context if any.
        self.deter_dim = d + cfg.context
        if cfg.context:
            self.context = DenseNormAct(token_dim, cfg.context)
        self.obs_mlp = MLP(self.deter_dim + token_dim, cfg.obslayers, hid)
        self.obslogit = Linear(self.obs_mlp.out_features, cfg.stoch * self.params_per_group)
        self.img_mlp = MLP(self.deter_dim, cfg.imglayers, hid)
        self.priorlogit = Linear(self.img_mlp.out_features, cfg.stoch * self.params_per_group)

    @property
    def feat_dim(self) -> int:
        return self.deter_dim + self.stoch_flat

    def split_deter(self, deter: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The GRU's state [..., D] and the static context [..., context] (empty without one)."""
        return deter[..., : self.cfg.deter], deter[..., self.cfg.deter :]

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        dev = self.obslogit.weight.device
        deter = torch.zeros(batch, self.deter_dim, device=dev)
        stoch = torch.zeros(batch, self.cfg.stoch, self.cfg.classes, device=dev)
        return deter, stoch

    def dist(self, logits: torch.Tensor) -> Categorical | Gaussian:
        """The distribution of the stochastic state given its parameters [..., S, P]."""
        if self.cfg.latent == "gaussian":
            return Gaussian(logits, self.cfg.min_std)
        return Categorical(logits, self.cfg.unimix)

    def sample(self, logits: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The stochastic state [N, S, K]: a straight-through one-hot sample of the unimix
        categoricals, their probabilities when ``rssm.latent="probs"``, or the Gaussians'
        reparameterized sample when ``rssm.latent="gaussian"``."""
        if self.cfg.latent == "gaussian":
            return self.dist(logits).rsample(generator).to(logits.dtype)
        if self.cfg.latent == "probs":
            return self.dist(logits).probs
        if not torch.is_grad_enabled():  # imagination and acting: no straight-through needed
            index = sample_unimix(logits, self.cfg.unimix, generator)
            return F.one_hot(index, logits.shape[-1]).to(logits.dtype)
        dist = self.dist(logits)
        return dist.onehot_straight_through(dist.sample())

    def core(self, deter: torch.Tensor, stoch: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Block GRU step h' = f(h, z, a) (reference ``RSSM._core``)."""
        g = self.cfg.blocks
        n = deter.shape[0]
        x0 = self.dynin0(deter)
        x1 = self.dynin1(stoch.reshape(n, -1))
        x2 = self.dynin2(action)
        x = torch.cat([x0, x1, x2], -1)[:, None, :].expand(n, g, x0.shape[-1] * 3)
        x = torch.cat([deter.reshape(n, g, -1), x], -1).reshape(n, -1)  # per group: own h ++ shared inputs
        x = self.dynhid(x)
        x = self.dyngru(x).reshape(n, g, -1)
        reset, cand, update = [part.reshape(n, -1) for part in x.chunk(3, -1)]
        reset = torch.sigmoid(reset)
        cand = torch.tanh(reset * cand)
        update = torch.sigmoid(update - 1.0)
        return update * cand + (1.0 - update) * deter

    def prior_logits(self, deter: torch.Tensor) -> torch.Tensor:
        return self.priorlogit(self.img_mlp(deter)).reshape(
            *deter.shape[:-1], self.cfg.stoch, self.params_per_group
        )

    def obs_step(self, deter, stoch, prev_action, token, is_first, generator=None):
        """One posterior step. ``is_first`` [N] bool resets state and previous action to zero, and
        sets the static context (if any) from this step's ``token``."""
        keep = (~is_first).float()[:, None]
        h, ctx = self.split_deter(deter)
        h, prev_action = h * keep, prev_action * keep
        stoch = stoch * keep[:, :, None]
        h = self.core(h, stoch, prev_action)
        if self.cfg.context:  # a first step sets the context from its own frame
            ctx = torch.where(is_first[:, None], self.context(token), ctx)
            deter = torch.cat([h, ctx], -1)
        else:
            deter = h
        logits = self.obslogit(self.obs_mlp(torch.cat([deter, token], -1)))
        logits = logits.reshape(-1, self.cfg.stoch, self.params_per_group)
        return deter, self.sample(logits, generator), logits

    def img_step(self, deter, stoch, action):
        """One prior step; the static context (if any) is carried unchanged."""
        h, ctx = self.split_deter(deter)
        h = self.core(h, stoch, action)
        deter = torch.cat([h, ctx], -1) if self.cfg.context else h
        logits = self.prior_logits(deter)
        return deter, self.sample(logits), logits

    def observe(self, tokens, actions, is_first, state=None, step=None):
        """Posterior rollout over [B, T]; ``actions`` [B, T, A] are the actions *before* each step.
        From the zero state (``state`` None) the first step counts as an episode's first, so that
        a replayed sequence starting mid-episode sets its context from its own first frame (for the
        rest of the state that changes nothing: it is zero already).

        ``step`` replaces :meth:`obs_step` (a compiled version of it, for training)."""
        b, t = is_first.shape
        if state is None and self.cfg.context:
            is_first = torch.cat([torch.ones_like(is_first[:, :1]), is_first[:, 1:]], 1)
        deter, stoch = self.initial(b) if state is None else state
        step = step or self.obs_step
        deters, stochs, logits = [], [], []
        for i in range(t):
            deter, stoch, logit = step(deter, stoch, actions[:, i], tokens[:, i], is_first[:, i])
            deters.append(deter)
            stochs.append(stoch)
            logits.append(logit)
        return torch.stack(deters, 1), torch.stack(stochs, 1), torch.stack(logits, 1)
