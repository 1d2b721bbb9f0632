"""A scripted guide drives some training environments; what it does stays out of the agent's record."""

import numpy as np
import pytest
import yaml

from avsn import action_codec as codec
from avsn.agent.curriculum import CurriculumError, load_curriculum
from avsn.agent.guide import GuideConfig, GuideError, check_guide
from avsn.agent.train_config import TrainConfig
from avsn.agent.trainer import Trainer


def near_goal_trainer(tmp_path, steps: int, policy: str = "random") -> Trainer:
    tcfg = TrainConfig(
        env="avsn/Inspection-v0",
        env_kwargs={"density_scale": 0.3, "num_pedestrians": 0, "goal_max_distance_m": 3.0},
        env_modules=["avsn.envs"],
        envs=2,
        preset="tiny",
        policy=policy,  # random: collect only; env 1 acts at random, env 0 by the guide
        prefill=32,
        train_ratio=8,
        steps=steps,
        log_every=100,
        logdir=str(tmp_path / "run"),
        replay_size=2 * steps + 16,
        progress=False,
    )
    tr = Trainer(tcfg)
    tr.set_guide(GuideConfig("goal_seek_scan", envs=1))
    return tr


def test_the_guide_drives_its_environment_and_stays_out_of_the_agents_record(tmp_path):
    tr = near_goal_trainer(tmp_path, steps=600)
    tr.run()
    goals, attempts = tr.guide_outcomes
    assert goals >= 3 and attempts >= goals  # goal_seek_scan reaches goals 2-3 m away in tens of steps
    assert sum(tr.outcomes) == 0  # the random policy's environment: none reached in 300 steps
    assert tr.env_steps == 600 and tr.agent_steps == 300
    n = tr.replay.filled
    first, reward = tr.replay.data["is_first"][:, :n], tr.replay.data["reward"][:, :n]
    own = reward[1][~first[1]].sum() + (0.0 if tr.is_first[1] else tr.reward[1])
    assert tr.reward_total == pytest.approx(float(own), rel=1e-5)  # env 1's rewards alone
    guided = tr.replay.data["is_guided"][:, :n]
    assert guided[0].all() and not guided[1].any()  # the replay marks the guide's steps
    moves = [codec.decode(int(a)) for a in tr.replay.data["action"][0, :n]]
    # env 0's actions are the guide's: it pans on its scan schedule and turns far less than random
    assert {m.pan_i for m in moves} >= {codec.PAN_LEFT, codec.PAN_RIGHT, codec.PAN_HOLD}
    spins = np.mean([abs(m.angular_radps) for m in moves])
    random_spin = np.mean([abs(codec.decode(a).angular_radps) for a in range(codec.NUM_ACTIONS)])
    assert spins < 0.6 * random_spin  # it turns toward the goal and then drives straight
    line = [ln for ln in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines() if "guide_goals" in ln]
    assert line and '"guide_goals": ' in line[-1]
    tr.close()


@pytest.mark.parametrize(
    "guide, message",
    [
        (GuideConfig("no_such"), "unknown policy 'no_such'"),
        (GuideConfig("nav2"), "is not a scripted Policy class"),
        (GuideConfig("dreamer"), "is not a scripted Policy class"),
        (GuideConfig("goal_seek_scan", envs=4), r"expected 1 \.\. 3 \(the agent keeps at least one of 4\)"),
        (GuideConfig("goal_seek_scan", envs=0), "expected 1"),
    ],
)
def test_a_guide_that_cannot_work_is_refused_by_name(guide, message):
    with pytest.raises(GuideError, match=message):
        check_guide(guide, 4)


def test_a_curriculum_stage_with_a_bad_guide_is_refused(tmp_path):
    stage = {
        "name": "a",
        "env": "avsn/Inspection-v0",
        "max_steps": 10,
        "advance": {"success": {"attempts": 5}},
    }
    data = {
        "train_preset": "avsn",
        "env_modules": ["avsn.envs"],
        "stages": [{**stage, "guide": {"policy": "nav2"}}],
    }
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(CurriculumError, match=r"stages\[0\] \(a\): guide\.policy: 'nav2' is not"):
        load_curriculum(tmp_path / "c.yaml")
    data["stages"][0]["guide"] = {"policy": "goal_seek_scan", "envs": 2, "speed": 3}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises((CurriculumError, ValueError), match="speed"):
        load_curriculum(tmp_path / "c.yaml")


def test_the_agent_trains_beside_a_guide_and_its_filter_follows_the_action_taken(tmp_path):
    tr = near_goal_trainer(tmp_path, steps=120, policy="dreamer")
    tr.run()
    assert tr.grad_steps > 0 and tr.agent_steps == 60
    last = tr.replay.data["action"][:, tr.replay.pos - 1]  # the actions of the last step taken
    taken = tr.pstate[2].argmax(-1).cpu().numpy()  # the previous action the agent's filter holds
    assert (taken == last).all()
    tr.close()
