"""The three ablations of Table 1 differ from Active Vision exactly where the paper says: built
from their curriculum files, YOLO+Depth sees no heat, No Social Nav pays no proxemic penalty,
Attention's gaze never leaves the center window (and its pans cost nothing)."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import avsn.envs  # noqa: F401  (registers the environments)
from avsn.agent.curriculum import load_curriculum

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def make(condition: str, stage: str = "ped3"):
    cur = load_curriculum(CONFIGS / f"curriculum_{condition}.yaml")
    st = next(s for s in cur.stages if s.name == stage)
    return gym.make(st.env, **cur.stage_kwargs(st))


def run(env, steps: int, seed: int = 0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs, _, _, _, info = env.step(int(rng.integers(180)))
        out.append((obs, info))
    return out


def test_the_stages_after_the_branch_are_the_active_vision_ones():
    av = load_curriculum(CONFIGS / "curriculum_active_vision.yaml")
    branch = [s.name for s in av.stages if s.branch]
    assert branch == ["obstacles"]
    after = av.stages[[s.name for s in av.stages].index("obstacles") + 1 :]
    for condition in ("yolo_depth", "no_social_nav"):
        ab = load_curriculum(CONFIGS / f"curriculum_{condition}.yaml")
        assert [(s.name, s.env, s.max_steps, s.advance, s.guide) for s in ab.stages] == [
            (s.name, s.env, s.max_steps, s.advance, s.guide) for s in after
        ]
    att = load_curriculum(CONFIGS / "curriculum_attention.yaml")
    assert [s.name for s in att.stages] == [s.name for s in av.stages]  # the gaze differs from stage 1
    assert [(s.max_steps, s.advance, s.guide) for s in att.stages] == [
        (s.max_steps, s.advance, s.guide) for s in av.stages
    ]


@pytest.mark.parametrize("condition", ["yolo_depth", "active_vision"])
def test_yolo_depth_sees_no_heat(condition):
    env = make(condition)
    heat = np.array([o["heat_vector"] for o, _ in run(env, 30)])
    env.close()
    if condition == "yolo_depth":
        assert not heat.any()
    else:  # the reference: the attention model paints heat
        assert heat.any()


def test_no_social_nav_pays_no_proxemic_penalty():
    ns, av = make("no_social_nav"), make("active_vision")
    assert ns.unwrapped.sim.cfg.reward.proxemic_penalties == (0.0, 0.0, 0.0)
    assert av.unwrapped.sim.cfg.reward.proxemic_penalties == (25.0, 8.0, 2.0)  # paper eq. (6)
    other = {
        f: getattr(ns.unwrapped.sim.cfg.reward, f) for f in ("alpha", "delta", "goal_reward", "pan_penalty")
    }
    assert other == {f: getattr(av.unwrapped.sim.cfg.reward, f) for f in other}  # nothing else changes
    assert all(info["reward_terms"]["proxemic"] == 0.0 for _, info in run(ns, 20))
    ns.close()
    av.close()


def test_attention_keeps_the_gaze_at_the_center_and_pans_cost_nothing():
    env = make("attention")
    steps = run(env, 40)
    env.close()
    assert {int(o["vis_window"]) for o, _ in steps} == {2}
    assert all(info["reward_terms"]["pan"] == 0.0 for _, info in steps)
    av = make("active_vision", "goals")
    windows = {int(o["vis_window"]) for o, _ in run(av, 40)}
    av.close()
    assert len(windows) > 1  # with Active Vision random pans move the window
