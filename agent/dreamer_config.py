"""DreamerV3 hyperparameters as typed dataclasses (reference 2024 revision: ``dreamerv3/configs.yaml``).

The defaults are the reference's ``agent`` defaults (the size200m model); the size presets in
``presets.yaml`` (size1m, size12m, ... and a ``tiny`` one for tests) override them, as the reference's
``size1m:`` blocks do. :func:`make_config` = defaults <- preset <- ``key=value`` overrides, all
checked by :mod:`avsn.config`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from importlib import resources

import yaml

from avsn.config import ConfigError, from_dict, override, to_dict

LATENTS = ("onehot", "probs", "gaussian")


@dataclass
class RSSMConfig:
    deter: int = 8192
    hidden: int = 1024
    stoch: int = 32
    classes: int = 64
    blocks: int = 8
    unimix: float = 0.01
    free_nats: float = 1.0
    imglayers: int = 2
    obslayers: int = 1
    dynlayers: int = 1
    # What the stochastic state z is: "onehot", a straight-through one-hot sample (the reference),
    # "probs", the (unimix) class probabilities themselves, with no sampling and the exact
    # gradient, or "gaussian", a reparameterized sample of ``stoch x classes`` diagonal Gaussians
    # (PlaNet's and DreamerV1's latent; deviations ``softplus + min_std``). Beside a learned agent,
    # the pixel grid's goal is kept by "probs" only: both sampled latents lose it (docs/agent/README.md,
    # "Why the level stays near 0.6", "A Gaussian latent drops the goal too").
    latent: str = "onehot"
    min_std: float = 0.1  # "gaussian" only
    # Width of a static episode context (0: none, the reference): a noiseless code of the
    # episode's first frame, set by the posterior at each episode's (or replayed sequence's) first
    # step, held unchanged after it and through imagination, and appended to ``deter`` wherever
    # the state is read (prior, posterior, decoder, heads, actor). What does not change within an
    # episode (the grid's goal) then needs neither the GRU to carry it nor the prior to predict it
    # (docs/agent/README.md, "A static episode context").
    context: int = 0

    def __post_init__(self):
        if self.latent not in LATENTS:
            raise ValueError(f"rssm.latent={self.latent!r}: expected one of {', '.join(LATENTS)}")
        if not self.min_std > 0.0:  # a zero deviation makes the Gaussians' KL infinite
            raise ValueError(f"rssm.min_std={self.min_std}: expected a positive number")
        if self.deter % self.blocks:
            raise ValueError(f"rssm.deter={self.deter} must be divisible by rssm.blocks={self.blocks}")
        if self.context < 0:
            raise ValueError(f"rssm.context={self.context}: expected 0 (none) or a positive width")


@dataclass
class EncoderConfig:
    depth: int = 64
    mults: tuple[int, ...] = (2, 3, 4, 4)
    layers: int = 3
    units: int = 1024
    kernel: int = 5  # the "pool" design's kernel; "stride" always uses 4x4 stride 2
    symlog: bool = True
    cnn: str = "pool"  # "pool" (reference 2024) or "stride" (DreamerV3 2023 paper); agent/cnn.py
    channels_last: bool = False  # NHWC feature maps (faster CPU convolutions)


@dataclass
class DecoderConfig:
    depth: int = 64
    mults: tuple[int, ...] = (2, 3, 4, 4)
    layers: int = 3
    units: int = 1024
    kernel: int = 5
    bspace: int = 8
    cnn: str = "pool"
    channels_last: bool = False
    # "shared": one MLP for all vector and discrete keys, then a linear head per key (the
    # reference); "per_key": an MLP per key, so that no key's loss shapes the features of another
    # (an all-zero 192-D heat vector flattened the shared MLP's output: docs/agent.md)
    vector_trunk: str = "shared"

    def __post_init__(self):
        if self.vector_trunk not in ("shared", "per_key"):
            raise ValueError(f"dec.vector_trunk: expected 'shared' or 'per_key', got {self.vector_trunk!r}")


@dataclass
class HeadConfig:
    units: int = 1024
    bins: int = 255
    rew_layers: int = 1
    con_layers: int = 1
    policy_layers: int = 3
    value_layers: int = 3
    policy_outscale: float = 0.01
    # The paper (2023) mixes 1% uniform into the actor too; the 2024 code's categorical head does not.
    policy_unimix: float = 0.01


@dataclass
class OptConfig:
    """LaProp with adaptive gradient clipping and linear warmup (reference ``opt``)."""

    lr: float = 4e-5
    # the actor's and critic's learning rate; None: ``lr`` for every parameter (the 2024 reference).
    # The 2023 paper trains the world model at 1e-4 and actor and critic at 3e-5.
    ac_lr: float | None = None
    # the reward head's learning rate; None: ``lr``. The two-hot reward head starts at zero and
    # LaProp moves each weight at most about lr per update: at 1e-4 it stayed at the reward's
    # marginal for 1000s of updates while the features already carried the reward (docs/agent.md)
    reward_lr: float | None = None
    agc: float = 0.3
    eps: float = 1e-20
    beta1: float = 0.9
    beta2: float = 0.999
    warmup: int = 1000


@dataclass
class LossScales:
    rec: float = 1.0
    rew: float = 1.0
    con: float = 1.0
    dyn: float = 1.0
    rep: float = 0.1
    policy: float = 1.0
    value: float = 1.0
    repval: float = 0.3
    # Behaviour cloning of a guide's replayed actions (not in the reference; 0 = off): the actor's
    # negative log-likelihood of the guide's action on the posterior state, averaged over the
    # batch's guided steps. Only a curriculum stage with a guide stores such steps (agent/guide.py).
    bc: float = 0.0
    # Entropy of the posterior, summed over its S categoricals (not in the reference; 0 = off).
    # With ``rssm.latent: probs`` nothing else makes the posterior commit to a class: the pixel
    # grid's posterior stayed within 4.4 nats of uniform and coded the state in small deviations
    # the prior did not learn to predict, so imagination lost the agent (docs/agent/README.md)
    post_ent: float = 0.0
    # Reconstruction and reward scored on prior states as well as on the posterior (not in the
    # reference; 0 = off): the one-step prior, or imagined steps up to ``prior_rec_depth`` deep
    # (PlaNet's overshooting). Imagination reads only prior states, so this trains the prior to
    # carry what the decoder and reward head read, which the KL alone did not enforce with
    # ``rssm.latent: probs`` (docs/agent/README.md, "Scoring the prior's states")
    prior_rec: float = 0.0


PRECISIONS = ("float32", "bfloat16")
PRIOR_REC_TRAINS = ("all", "prior+posterior", "prior+heads", "prior")
PRIOR_REC_SCORES = ("decoder+reward", "reward")


@dataclass
class DreamerConfig:
    rssm: RSSMConfig = field(default_factory=RSSMConfig)
    enc: EncoderConfig = field(default_factory=EncoderConfig)
    dec: DecoderConfig = field(default_factory=DecoderConfig)
    heads: HeadConfig = field(default_factory=HeadConfig)
    opt: OptConfig = field(default_factory=OptConfig)
    loss_scales: LossScales = field(default_factory=LossScales)
    batch_size: int = 16
    batch_length: int = 64
    imag_length: int = 15
    # Imagine from the last ``imag_last`` posterior states of each sequence only (0 = from all B*T,
    # the reference default ``imag_last: 0``); a cheaper setting for CPU runs.
    imag_last: int = 0
    # horizon 333 = discount 1 - 1/333 ~ 0.997; with contdisc the continue target carries the discount.
    horizon: int = 333
    contdisc: bool = True
    lam: float = 0.95
    actent: float = 3e-4
    slowreg: float = 1.0
    slow_rate: float = 0.02
    retnorm_rate: float = 0.01
    retnorm_limit: float = 1.0
    repval_loss: bool = True
    # Let the behaviour-cloning term (loss_scales.bc) train the encoder and the RSSM too, so that
    # the posterior comes to carry what the guide's choice depends on (the goal's bearing); off,
    # it trains the actor alone
    bc_to_world_model: bool = False
    # loss_scales.prior_rec scores, at each step t, the prior state of a random depth h in
    # 1..prior_rec_depth: h - 1 imagined steps (the replayed actions) from the posterior at t - h + 1,
    # then the prior at t (PlaNet's observation overshooting, one depth drawn per step)
    prior_rec_depth: int = 1
    # What loss_scales.prior_rec trains besides the prior and the GRU's imagined steps: "all" (also
    # the posterior the rollouts start from, and the decoder and reward head), "prior+posterior"
    # (the heads held), "prior+heads" (the start states detached) or "prior" (both). On the pixel
    # grid the posterior keeps the goal only where the heads are held, and imagination keeps the
    # agent only where the posterior is trained (docs/agent/README.md, "What the prior score trains")
    prior_rec_trains: str = "all"
    # What loss_scales.prior_rec scores on the prior states: "decoder+reward" (every decoder key's
    # loss and the reward's) or "reward" alone (MuZero's value-equivalent model: the decoder is only
    # ever trained on the posterior, so it need not learn to draw what the prior does not carry)
    prior_rec_scores: str = "decoder+reward"
    # torch.compile the world model's training functions (encoder, decoder + losses, posterior step)
    compile: bool = False
    # the update's compute dtype: "bfloat16" runs matmuls and convolutions in bf16 under autocast
    # (the reference's compute_dtype); parameters, optimizer, distributions and losses stay float32
    precision: str = "float32"

    def __post_init__(self):
        for name, choices in (
            ("precision", PRECISIONS),
            ("prior_rec_trains", PRIOR_REC_TRAINS),
            ("prior_rec_scores", PRIOR_REC_SCORES),
        ):
            value = getattr(self, name)
            if value not in choices:
                raise ValueError(f"{name}: expected one of {', '.join(choices)}, got {value!r}")
        if self.prior_rec_depth < 1 or self.prior_rec_depth > self.batch_length:
            raise ValueError(
                f"prior_rec_depth: expected 1..batch_length ({self.batch_length}), got {self.prior_rec_depth}"
            )


def presets() -> dict[str, dict]:
    """The size presets shipped in ``presets.yaml`` (name -> override mapping)."""
    text = resources.files("avsn.agent").joinpath("presets.yaml").read_text()
    return yaml.safe_load(text)


def _merge(base: dict, upd: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in upd.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def make_config(preset: str | None = "size1m", overrides: list[str] | None = None) -> DreamerConfig:
    """Reference defaults, then ``preset`` (a name in presets.yaml, or None), then ``overrides``."""
    data = to_dict(DreamerConfig())
    if preset:
        table = presets()
        if preset not in table:
            raise ConfigError(
                "preset", f"unknown preset {preset!r}; known: {', '.join(table)}", "presets.yaml"
            )
        data = _merge(data, table[preset])
    cfg = from_dict(DreamerConfig, data, source=f"preset {preset}")
    return override(cfg, overrides) if overrides else cfg


# Settings a resumed run may take up from a newer preset: they change how much is replayed and
# imagined per update and the learning rates, not the networks (the optimizer's moments are
# regrouped by parameter name when a group's rate appears or goes: Dreamer.load_opt_state).
SCHEDULE_FIELDS = (
    "batch_size",
    "batch_length",
    "imag_last",
    "opt.lr",
    "opt.ac_lr",
    "opt.reward_lr",
    "opt.warmup",
    "compile",
    "precision",
    "loss_scales.bc",
    "loss_scales.prior_rec",
    "prior_rec_depth",
    "prior_rec_trains",
    "prior_rec_scores",
    "bc_to_world_model",
)


def _flat(data: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in data.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def resumable_changes(saved: DreamerConfig, current: DreamerConfig, where) -> dict[str, tuple]:
    """``{dotted field: (saved, current)}`` for the settings that differ, all in
    :data:`SCHEDULE_FIELDS`; any other difference is a ``ValueError`` naming ``where`` and the fields."""
    a, b = _flat(to_dict(saved)), _flat(to_dict(current))
    changes = {k: (a.get(k), b.get(k)) for k in sorted(a.keys() | b.keys()) if a.get(k) != b.get(k)}
    if other := [k for k in changes if k not in SCHEDULE_FIELDS]:
        raise ValueError(
            f"{where}: checkpoint was trained with another DreamerConfig ("
            + ", ".join(f"{k}: {changes[k][0]!r} there, {changes[k][1]!r} here" for k in other)
            + "); resume with its settings"
        )
    return changes
