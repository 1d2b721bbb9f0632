"""The RSSM's optional static episode context (``rssm.context``): set from an episode's first frame,
held after it and through imagination, absent by default."""

import pytest
import torch

from avsn.agent.cnn import ConvDecoder
from avsn.agent.dreamer_config import make_config
from avsn.agent.rssm import RSSM

WIDTH = 8


def rssm_with_context(token_dim: int = 6) -> RSSM:
    torch.manual_seed(0)
    return RSSM(make_config("tiny", [f"rssm.context={WIDTH}"]).rssm, token_dim=token_dim, num_actions=2)


def test_context_is_the_first_frames_code_until_the_next_episode():
    rssm = rssm_with_context()
    b, t, d = 3, 6, rssm.cfg.deter
    tokens = torch.randn(b, t, 6)
    actions = torch.nn.functional.one_hot(torch.randint(0, 2, (b, t)), 2).float()
    is_first = torch.zeros(b, t, dtype=torch.bool)
    is_first[1, 3] = True  # sequence 1: a new episode at step 3; the others start mid-episode
    with torch.no_grad():
        deter, _, _ = rssm.observe(tokens, actions, is_first)
        code = rssm.context(tokens.reshape(b * t, -1)).reshape(b, t, -1)
    assert deter.shape == (b, t, d + WIDTH)
    ctx = deter[..., d:]
    for i in (0, 2):  # no first step flagged: the replayed sequence's own first frame
        assert torch.allclose(ctx[i], code[i, :1].expand(t, -1))
    assert torch.allclose(ctx[1, :3], code[1, :1].expand(3, -1))
    assert torch.allclose(ctx[1, 3:], code[1, 3:4].expand(3, -1))
    assert not torch.allclose(code[1, 0], code[1, 3])  # the two episodes' codes differ


def test_context_is_carried_unchanged_through_imagination_while_h_moves():
    rssm = rssm_with_context()
    d = rssm.cfg.deter
    deter = torch.randn(4, d + WIDTH)
    k = rssm.cfg.classes
    stoch = torch.nn.functional.one_hot(torch.randint(0, k, (4, rssm.cfg.stoch)), k)
    with torch.no_grad():
        nd, _, _ = rssm.img_step(deter, stoch.float(), torch.eye(2)[[0, 1, 0, 1]])
    assert torch.equal(nd[:, d:], deter[:, d:])
    assert not torch.allclose(nd[:, :d], deter[:, :d])
    # the prior reads the context: two states differing only there get different priors
    other = deter.clone()
    other[:, d:] += 1.0
    with torch.no_grad():
        assert not torch.allclose(rssm.prior_logits(deter), rssm.prior_logits(other))


def test_no_context_by_default_leaves_the_reference_state_and_parameters():
    cfg = make_config("tiny")
    assert cfg.rssm.context == 0
    rssm = RSSM(cfg.rssm, token_dim=6, num_actions=2)
    assert rssm.deter_dim == cfg.rssm.deter and rssm.feat_dim == cfg.rssm.deter + rssm.stoch_flat
    assert not any(name.startswith("context.") for name in rssm.state_dict())
    deter, _ = rssm.initial(2)
    assert deter.shape == (2, cfg.rssm.deter)


def test_negative_context_is_refused_by_name():
    with pytest.raises(ValueError, match=r"rssm.context=-1: expected 0 \(none\) or a positive width"):
        make_config("tiny", ["rssm.context=-1"])


def test_later_steps_train_the_context_code_of_the_first_frame():
    rssm = rssm_with_context()
    b, t, d = 2, 5, rssm.cfg.deter
    tokens = torch.randn(b, t, 6)
    actions = torch.zeros(b, t, 2)
    deter, _, _ = rssm.observe(tokens, actions, torch.zeros(b, t, dtype=torch.bool))
    deter[:, -1, d:].square().sum().backward()  # a loss on the last step's context only
    grads = [p.grad for p in rssm.context.parameters()]
    assert all(g is not None and g.abs().sum() > 0 for g in grads)
    assert all(p.grad is None or not p.grad.any() for p in rssm.dyngru.parameters())  # h is not in it


def test_image_decoder_reads_the_context_in_every_channel_of_its_first_map():
    torch.manual_seed(0)
    cfg = make_config("tiny", ["dec.mults=[2,4]", "dec.bspace=4"]).dec
    deter, stoch_flat = 16, 12
    dec = ConvDecoder(deter + WIDTH, stoch_flat, 16, 16, 3, cfg, context=WIDTH)
    first_maps = []
    dec.net[0].register_forward_pre_hook(lambda _, args: first_maps.append(args[0].detach()))
    state = torch.randn(2, deter + WIDTH)
    other = state.clone()
    other[:, deter:] += 1.0  # the context alone changes
    with torch.no_grad():
        z = torch.randn(2, stoch_flat)
        dec(state, z)
        dec(other, z)
    changed = (first_maps[0] - first_maps[1]).abs().amax((0, 2, 3))  # per channel [C]
    assert changed.shape[0] == cfg.depth * 4 and bool((changed > 0).all()), changed
