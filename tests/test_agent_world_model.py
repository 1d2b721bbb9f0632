"""A tiny world model overfits a tiny replay; a full update runs on dict observations with images."""

import numpy as np
import pytest
import torch

from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import LATENTS, make_config
from avsn.agent.rssm import RSSM
from avsn.agent.spaces import ObsKey

TINY_SPEC = {"flag": ObsKey("discrete", (), 2), "obs": ObsKey("vector", (2,))}  # tiny_batch's keys


def tiny_batch(b=4, t=8):
    g = torch.Generator().manual_seed(0)
    phase = torch.randint(0, 4, (b, 1), generator=g)
    k = (torch.arange(t)[None] + phase) % 4  # a deterministic cycle the model can learn
    obs = torch.stack([torch.cos(k * np.pi / 2), torch.sin(k * np.pi / 2)], -1).float() * 3.0
    return {
        "obs": obs,
        "flag": (k % 2),
        "action": k % 2,
        "reward": (k == 0).float(),
        "is_first": torch.zeros(b, t, dtype=torch.bool).index_fill_(1, torch.tensor([0]), True),
        "is_last": torch.zeros(b, t, dtype=torch.bool),
        "is_terminal": torch.zeros(b, t, dtype=torch.bool),
    }


def observe_batch(agent: Dreamer, batch: dict, grad: bool = False):
    """The flat observations [B*T, ...], one-hot previous actions [B, T, A] and the posterior's
    deter and stoch [B, T, ...] of ``batch``, without gradients unless ``grad``."""
    b, t = batch["is_first"].shape
    flat = {k: batch[k].reshape(b * t, *batch[k].shape[2:]) for k in TINY_SPEC}
    prev = agent.onehot(torch.cat([torch.zeros_like(batch["action"][:, :1]), batch["action"][:, :-1]], 1))
    with torch.set_grad_enabled(grad):
        deter, stoch, _ = agent.rssm.observe(agent.encoder(flat).reshape(b, t, -1), prev, batch["is_first"])
    return flat, prev, deter, stoch


@pytest.mark.parametrize("latent", LATENTS)
def test_tiny_world_model_overfits_tiny_replay(latent):
    torch.manual_seed(0)
    spec = TINY_SPEC
    cfg = make_config("tiny", ["opt.lr=3.0e-3", "opt.warmup=0", f"rssm.latent={latent}"])
    agent = Dreamer(spec, 2, cfg)
    batch = tiny_batch()
    first = agent.train_step(batch, imagine=False)
    for _ in range(250):
        last = agent.train_step(batch, imagine=False)
    assert last["loss/rec/obs"] < 0.1 * first["loss/rec/obs"], (first, last)
    assert last["loss/rec/flag"] < 0.1 * first["loss/rec/flag"]
    assert last["loss/rew"] < 0.2 * first["loss/rew"]
    # reward head predicts the cycle's reward: 1 at phase 0, 0 elsewhere; averaged over 8
    # posterior passes, since a sampled latent makes each single prediction noisy
    preds = []
    for _ in range(8):
        _, _, deter, stoch = observe_batch(agent, batch)
        with torch.no_grad():
            preds.append(agent.value(agent.reward, agent.feat(deter, stoch)).pred())
    assert (torch.stack(preds).mean(0) - batch["reward"]).abs().max() < 0.25


def test_latent_probs_is_the_unimix_distribution_with_its_exact_gradient():
    cfg = make_config("tiny", ["rssm.latent=probs", "rssm.unimix=0.1"]).rssm
    rssm = RSSM(cfg, token_dim=8, num_actions=2)
    base = torch.tensor([[[2.0, 0.0, -1.0, 0.5]]], requires_grad=True)
    logits = base.expand(3, cfg.stoch, 4)
    z = rssm.sample(logits)
    # by hand: 0.9 * softmax + 0.1 / 4, the same for every call (no sampling)
    e = np.exp([2.0, 0.0, -1.0, 0.5])
    want = 0.9 * e / e.sum() + 0.025
    assert torch.allclose(z[0, 0], torch.tensor(want, dtype=torch.float32), atol=1e-6)
    assert torch.equal(z, rssm.sample(logits))
    w = torch.randn(4)
    (z[0, 0] * w).sum().backward()
    p = torch.tensor(e / e.sum(), dtype=torch.float32)  # d(0.9 softmax . w)/dlogits = 0.9 p (w - p.w)
    assert torch.allclose(base.grad[0, 0], 0.9 * p * (w - p @ w), atol=1e-5)


def test_latent_onehot_samples_are_one_hot():
    rssm = RSSM(make_config("tiny").rssm, token_dim=8, num_actions=2)
    z = rssm.sample(torch.randn(5, rssm.cfg.stoch, rssm.cfg.classes, requires_grad=True))
    assert torch.allclose(z, z.round(), atol=1e-6) and torch.allclose(
        z.sum(-1), torch.ones(5, rssm.cfg.stoch)
    )


def test_unknown_latent_is_refused_by_name():
    with pytest.raises(ValueError, match=r"rssm.latent='soft'.*onehot, probs, gaussian"):
        make_config("tiny", ["rssm.latent=soft"])
    with pytest.raises(ValueError, match=r"rssm.min_std=0.0: expected a positive number"):
        make_config("tiny", ["rssm.latent=gaussian", "rssm.min_std=0.0"])


def test_latent_gaussian_samples_around_the_posterior_mean_with_its_deviation():
    cfg = make_config("tiny", ["rssm.latent=gaussian", "rssm.min_std=0.1"]).rssm
    rssm = RSSM(cfg, token_dim=8, num_actions=2)
    assert rssm.obslogit.weight.shape[0] == rssm.priorlogit.weight.shape[0] == 2 * cfg.stoch * cfg.classes
    params = torch.zeros(4000, cfg.stoch, 2 * cfg.classes)
    params[..., : cfg.classes] = 2.0  # means 2, raw deviations 0: std softplus(0) + 0.1
    z = rssm.sample(params)
    assert z.shape == (4000, cfg.stoch, cfg.classes)
    assert abs(float(z.mean()) - 2.0) < 0.02 and abs(float(z.std()) - (np.log(2.0) + 0.1)) < 0.02


@pytest.mark.parametrize("latent", LATENTS)
def test_posterior_entropy_term_sharpens_the_posterior(latent):
    def train(scale: float) -> dict:
        torch.manual_seed(0)
        overrides = ["opt.lr=3.0e-3", "opt.warmup=0", f"rssm.latent={latent}"]
        overrides.append(f"loss_scales.post_ent={scale}")
        agent = Dreamer(TINY_SPEC, 2, make_config("tiny", overrides))
        for _ in range(60):
            metrics = agent.train_step(tiny_batch(), imagine=False)
        return metrics

    off, on = train(0.0), train(1.0)
    cfg = make_config("tiny").rssm
    assert "loss/post_ent" not in off
    # the term is the posterior's entropy, summed over its categoricals: at most S ln K
    assert on["loss/post_ent"] == pytest.approx(on["rep_ent"], rel=1e-4)
    assert on["loss/post_ent"] <= cfg.stoch * np.log(cfg.classes) + 1e-4
    assert on["rep_ent"] < off["rep_ent"] - 1.0, (off["rep_ent"], on["rep_ent"])


def prior_state_errors(agent: Dreamer, batch: dict) -> tuple[float, float]:
    """Squared error of the decoded 'obs' and of the reward from the one-step prior state
    (deter_t, prior probabilities at t), past each sequence's first step."""
    _, _, deter, _ = observe_batch(agent, batch)
    with torch.no_grad():
        stoch = agent.rssm.dist(agent.rssm.prior_logits(deter)).probs
        pred = agent.decoder(deter.reshape(32, -1), stoch.reshape(32, -1))["obs"].reshape(4, 8, 2)
        want = torch.sign(batch["obs"]) * torch.log1p(batch["obs"].abs())  # symlog by hand
        rew = agent.value(agent.reward, agent.feat(deter, stoch)).pred()
    obs_err = (pred - want)[:, 1:].square().sum(-1).mean()
    return float(obs_err), float((rew - batch["reward"])[:, 1:].square().mean())


def test_prior_reconstruction_term_makes_the_prior_state_decodable():
    def train(scale: float) -> tuple[Dreamer, dict]:
        torch.manual_seed(0)
        overrides = ["opt.lr=3.0e-3", "opt.warmup=0", "rssm.latent=probs"]
        agent = Dreamer(TINY_SPEC, 2, make_config("tiny", [*overrides, f"loss_scales.prior_rec={scale}"]))
        for _ in range(150):
            metrics = agent.train_step(tiny_batch(), imagine=False)
        return agent, metrics

    (off, off_m), (on, on_m) = train(0.0), train(1.0)
    assert "loss/prior_rec" not in off_m and on_m["loss/prior_rec"] > 0.0
    off_obs, off_rew = prior_state_errors(off, tiny_batch())
    on_obs, on_rew = prior_state_errors(on, tiny_batch())
    # measured: obs 3.07 -> 0.0015, reward 0.19 -> 0.0003 (seed 0)
    assert on_obs < 0.1 * off_obs, (off_obs, on_obs)
    assert on_rew < 0.1 * off_rew, (off_rew, on_rew)


def test_prior_reconstruction_depth_matches_a_step_by_step_rollout():
    """Each step t scores the prior min(h_t, reach) imagined steps deep, by hand with a loop."""
    torch.manual_seed(0)
    cfg = make_config("tiny", ["rssm.latent=probs", "loss_scales.prior_rec=1.0", "prior_rec_depth=3"])
    agent = Dreamer(TINY_SPEC, 2, cfg)
    batch = tiny_batch()
    batch["is_first"][1, 4] = True  # an episode starts inside sequence 1
    b, t = batch["is_first"].shape
    flat, prev, deter, _ = observe_batch(agent, batch)
    with torch.no_grad():
        prior_logits = agent.rssm.prior_logits(deter)
        torch.manual_seed(5)
        got = agent._prior_rec_loss(deter, prior_logits, prev, batch["is_first"], flat, batch["reward"])
        torch.manual_seed(5)
        want = torch.randint(1, 4, (b, t))
    for i in range(b):
        starts = [s for s in range(t) if s == 0 or batch["is_first"][i, s]]
        for j in range(t):
            episode_start = max(s for s in starts if s <= j)
            h = min(int(want[i, j]), j - episode_start + 1)
            with torch.no_grad():
                d = deter[i, j - h + 1][None]
                z = agent.rssm.dist(agent.rssm.prior_logits(d)).probs
                for k in range(j - h + 1, j):
                    d, z, _ = agent.rssm.img_step(d, z, agent.onehot(batch["action"][i, k][None]))
                pred = agent.decoder(d, z.reshape(1, -1))
                obs = {key: batch[key][i, j][None] for key in TINY_SPEC}
                rec = sum(agent.decoder.losses(pred, obs).values())
                rew = agent.value(agent.reward, agent.feat(d, z)).loss(batch["reward"][i, j][None])
            assert float(got[i, j]) == pytest.approx(float(rec + rew), rel=1e-4, abs=1e-5), (i, j, h)


def test_prior_reconstruction_depth_is_checked_by_name():
    with pytest.raises(ValueError, match=r"prior_rec_depth: expected 1..batch_length"):
        make_config("tiny", ["prior_rec_depth=0"])
    with pytest.raises(
        ValueError,
        match=r"prior_rec_trains: expected one of all, prior\+posterior, prior\+heads, prior, got 'dynamics'",
    ):
        make_config("tiny", ["prior_rec_trains=dynamics"])


PARTS = (
    "encoder",
    "rssm.obs_mlp",
    "rssm.obslogit",
    "decoder",
    "reward",
    "rssm.img_mlp",
    "rssm.priorlogit",
    "rssm.dyngru",
)
TRAINED = {  # the parts each prior_rec_trains setting lets the term's gradient reach
    "all": set(PARTS),
    "prior+posterior": {
        "encoder",
        "rssm.obs_mlp",
        "rssm.obslogit",
        "rssm.img_mlp",
        "rssm.priorlogit",
        "rssm.dyngru",
    },
    "prior+heads": {"decoder", "reward", "rssm.img_mlp", "rssm.priorlogit", "rssm.dyngru"},
    "prior": {"rssm.img_mlp", "rssm.priorlogit", "rssm.dyngru"},
}


def prior_rec_grads(
    trains: str, batch: dict, scores: str = "decoder+reward"
) -> tuple[float, dict[str, float]]:
    """The prior reconstruction loss of a fresh tiny model (depth 3) and its gradient norm per part."""
    torch.manual_seed(0)
    settings = ["rssm.latent=probs", "loss_scales.prior_rec=1.0", "prior_rec_depth=3"]
    cfg = make_config("tiny", [*settings, f"prior_rec_trains={trains}", f"prior_rec_scores={scores}"])
    agent = Dreamer(TINY_SPEC, 2, cfg)
    with torch.no_grad():  # the reward head's output layer starts at zero and would pass no gradient back
        for p in agent.reward.parameters():
            p.add_(0.1 * torch.randn_like(p))
    flat, prev, deter, _ = observe_batch(agent, batch, grad=True)
    torch.manual_seed(5)
    loss = agent._prior_rec_loss(
        deter, agent.rssm.prior_logits(deter), prev, batch["is_first"], flat, batch["reward"]
    )
    loss.mean().backward()
    norms = dict.fromkeys(PARTS, 0.0)
    for name, p in agent.named_parameters():
        part = next((q for q in PARTS if name.startswith(q + ".")), None)
        if part is not None and p.grad is not None:
            norms[part] += float(p.grad.norm())
    return float(loss.detach().mean()), norms


@pytest.mark.parametrize("trains", ["prior+posterior", "prior+heads", "prior"])
def test_prior_reconstruction_trains_only_the_parts_it_is_set_to(trains):
    """The same loss value as ``all``; its gradient reaches exactly the parts named for ``trains``."""
    batch = tiny_batch()
    loss_all, g_all = prior_rec_grads("all", batch)
    loss, g = prior_rec_grads(trains, batch)
    assert loss == pytest.approx(loss_all, rel=1e-5)
    assert {part for part, n in g_all.items() if n > 0.0} == TRAINED["all"]
    assert {part for part, n in g.items() if n > 0.0} == TRAINED[trains]


def test_prior_reconstruction_scoring_the_reward_alone_leaves_the_decoder_out():
    """``prior_rec_scores=reward``: the same rollouts, scored by the reward head only, so the term
    is smaller (the decoder's losses are left out) and its gradient never reaches the decoder."""
    batch = tiny_batch()
    loss_both, _ = prior_rec_grads("all", batch)
    loss, g = prior_rec_grads("all", batch, scores="reward")
    assert 0.0 < loss < loss_both
    assert {part for part, n in g.items() if n > 0.0} == TRAINED["all"] - {"decoder"}
    with pytest.raises(
        ValueError, match=r"prior_rec_scores: expected one of decoder\+reward, reward, got 'image'"
    ):
        make_config("tiny", ["prior_rec_scores=image"])


def test_full_update_with_images_changes_every_trained_module():
    torch.manual_seed(0)
    spec = {"image": ObsKey("image", (16, 16, 3)), "vec": ObsKey("vector", (3,))}
    cfg = make_config("tiny", ["opt.warmup=0", "enc.mults=[2,4]", "dec.mults=[2,4]"])
    agent = Dreamer(spec, 5, cfg)
    b, t = cfg.batch_size, cfg.batch_length
    batch = {
        "image": torch.randint(0, 256, (b, t, 16, 16, 3), dtype=torch.uint8),
        "vec": torch.randn(b, t, 3),
        "action": torch.randint(0, 5, (b, t)),
        "reward": torch.randn(b, t),
        "is_first": torch.zeros(b, t, dtype=torch.bool),
        "is_last": torch.zeros(b, t, dtype=torch.bool),
        "is_terminal": torch.rand(b, t) < 0.1,
    }
    before = {n: p.detach().clone() for n, p in agent.named_parameters()}
    for _ in range(2):
        metrics = agent.train_step(batch)
    for name in ("loss/rec/image", "loss/rec/vec", "loss/policy", "loss/value", "loss/repval", "loss/dyn"):
        assert np.isfinite(metrics[name])
    changed = {n.split(".")[0] for n, p in agent.named_parameters() if not torch.equal(p, before[n])}
    assert {"encoder", "rssm", "decoder", "reward", "cont", "actor", "critic", "slow_critic"} <= changed


def test_per_key_vector_trunk_keeps_each_keys_loss_to_its_own_mlp():
    torch.manual_seed(0)
    spec = {
        "flag": ObsKey("discrete", (), 2),
        "obs": ObsKey("vector", (2,)),
        "zeros": ObsKey("vector", (16,)),
    }
    batch = tiny_batch()
    batch["zeros"] = torch.zeros(4, 8, 16)
    shared = Dreamer(spec, 2, make_config("tiny", ["opt.warmup=0"]))
    per_key = Dreamer(spec, 2, make_config("tiny", ["opt.warmup=0", "dec.vector_trunk=per_key"]))
    deter, stoch = torch.randn(32, per_key.cfg.rssm.deter), torch.randn(32, per_key.rssm.stoch_flat)
    out_shared, out_per_key = shared.decoder(deter, stoch), per_key.decoder(deter, stoch)
    assert {k: v.shape for k, v in out_shared.items()} == {k: v.shape for k, v in out_per_key.items()}
    # the all-zero key's loss reaches its own MLP and no other key's
    flat = {k: batch[k].reshape(32, *batch[k].shape[2:]) for k in spec}
    loss = per_key.decoder.losses(per_key.decoder(deter, stoch), flat)["zeros"].sum()
    loss.backward()

    def grad_sum(module):
        return sum(float(p.grad.abs().sum()) for p in module.parameters() if p.grad is not None)

    grads = {k: grad_sum(m) for k, m in per_key.decoder.mlps.items()}
    assert grads["zeros"] > 0 and grads["obs"] == 0 and grads["flag"] == 0
    # and it trains
    for _ in range(3):
        metrics = per_key.train_step(batch)
    assert np.isfinite(metrics["loss/total"])
