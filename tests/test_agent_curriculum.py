"""The curriculum: its file is checked before a run, stages advance on their criteria or caps,
and a stopped run resumes in the stage it was in."""

import json
import math
import os
import signal
from pathlib import Path

import pytest
import torch
import yaml

from avsn.agent import trainer as trainer_mod
from avsn.agent.curriculum import (
    Advance,
    CurriculumError,
    PlateauCriterion,
    SuccessCriterion,
    criterion_met,
    load_curriculum,
)
from avsn.agent.curriculum_cli import plot
from avsn.agent.curriculum_run import CurriculumRunner
from avsn.agent.episode_stats import EpisodeStats
from avsn.checkpoint import seed_everything
from avsn.config import ConfigError

REPO_CONFIG = os.path.join(os.path.dirname(__file__), "..", "configs", "curriculum_active_vision.yaml")


def test_the_shipped_curriculum_follows_the_paper_order():
    cur = load_curriculum(REPO_CONFIG)
    assert [s.name for s in cur.stages] == [
        "near_goals",
        "goals",
        "obstacles",
        "ped1",
        "ped2",
        "ped3",
        "island",
        "construction",
    ]
    assert [cur.stage_kwargs(s).get("num_pedestrians") for s in cur.stages[:6]] == [0, 0, 0, 1, 2, 3]
    assert [cur.stage_kwargs(s).get("goal_max_distance_m") for s in cur.stages[:2]] == [5.0, None]
    assert cur.stages[6].env == "avsn/Island-v0" and cur.stages[7].env == "avsn/Construction-v0"
    assert [s.name for s in cur.stages if s.branch] == ["obstacles"]  # branches/2_obstacles
    assert all(s.advance.success or s.advance.plateau for s in cur.stages)


def write(tmp_path, stage: dict, **top) -> str:
    data = {"train_preset": "tiny", "env_modules": ["avsn.envs"], "stages": [stage], **top}
    path = tmp_path / "cur.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


GOOD = {"name": "a", "env": "avsn/Inspection-v0", "max_steps": 10, "advance": {"success": {"attempts": 5}}}


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        (
            {"env": "avsn/Atlantis-v0"},
            CurriculumError,
            r"stages\[0\] \(a\): env: unknown environment 'avsn/Atlantis-v0'",
        ),
        ({"env_kwargs": {"densty_scale": 1.0}}, CurriculumError, r"takes no 'densty_scale'"),
        ({"advance": {}}, CurriculumError, r"advance: give a criterion"),
        ({"learner_threads": 0}, CurriculumError, r"learner_threads: expected a positive"),
        ({"max_step": 3}, ConfigError, r"max_step"),
        (
            {"advance": {"success": {"attempts": "many"}}},
            ConfigError,
            r"stages\.0\.advance\.success\.attempts|attempts",
        ),
    ],
)
def test_a_bad_stage_is_refused_by_name(tmp_path, change, error, message):
    with pytest.raises(error, match=message):
        load_curriculum(write(tmp_path, {**GOOD, **change}))


def test_an_unknown_train_preset_is_refused(tmp_path):
    with pytest.raises(CurriculumError, match="train_preset: unknown preset 'huge'"):
        load_curriculum(write(tmp_path, GOOD, train_preset="huge"))


def test_success_criterion_counts_the_last_attempts():
    adv = Advance(success=SuccessCriterion(attempts=4, at_least=0.75))
    assert criterion_met(adv, [1, 1, 1], [(0, 0.0)], 100) is None  # too few attempts
    assert criterion_met(adv, [1, 1, 0, 0, 1], [(0, 0.0)], 100) is None  # 2 of the last 4
    assert "success 0.75" in criterion_met(adv, [0, 1, 1, 1, 0, 1, 1, 1, 0], [(0, 0.0)], 100)


def test_plateau_criterion_compares_two_windows():
    adv = Advance(plateau=PlateauCriterion(window_steps=100, min_gain=0.01, min_steps=200))
    rising = [(s, 0.001 * s * s / 2) for s in range(0, 301, 10)]  # reward per step grows with s
    assert criterion_met(adv, [], rising, 300) is None
    flat = [(s, 0.5 * s) for s in range(0, 301, 10)]  # 0.5 per step throughout: no gain
    assert criterion_met(adv, [], flat, 300).startswith("plateau")
    assert criterion_met(adv, [], flat[:15], 140) is None  # before min_steps


def test_episode_stats_of_an_avsn_like_episode():
    st = EpisodeStats()
    steps = [  # (reward, time_s, goal, timeout, nearest pedestrian m, window)
        (1.0, 0.1, False, False, 2.0, 2),
        (0.5, 0.2, True, False, 0.4, 2),
        (-1.0, 0.3, False, False, 0.7, 3),
        (0.0, 0.4, False, True, 1.0, 3),
    ]
    for r, t, goal, tout, d, w in steps:
        info = {
            "reward_terms": {"progress": r, "spin": -0.1},
            "truth": {"time_s": t, "ped_dist_m": [d, 5.0]},
            "events": {"goal_reached": goal, "timed_out": tout},
        }
        st.add(r, info, {"vis_window": w})
    s = st.summary()
    assert s["return"] == pytest.approx(0.5) and s["length"] == 4
    assert s["reward/spin"] == pytest.approx(-0.4)
    assert (s["goals"], s["timeouts"], s["success"]) == (1, 1, 0.5)
    assert s["time_to_goal_s"] == pytest.approx(0.1)  # from the first step (0.1 s) to the goal (0.2 s)
    assert (s["near_0.5m_steps"], s["near_0.8m_steps"], s["near_1.2m_steps"]) == (1, 1, 1)
    assert (s["window_2"], s["window_3"], s["window_0"]) == (0.5, 0.5, 0.0)


def tiny_curriculum(tmp_path) -> str:
    data = {
        "train_preset": "tiny",
        "train": {"log_every": 10, "prefill": 16},
        "stages": [
            {
                "name": "short",
                "env": "CartPole-v1",
                "max_steps": 40,
                "advance": {"success": {"attempts": 1}},
                "branch": True,
            },
            {
                "name": "barto",
                "env": "CartPole-v1",
                "env_kwargs": {"sutton_barto_reward": True},
                "max_steps": 60,
                "advance": {"success": {"attempts": 1}},
            },
        ],
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


class StopsInStage1(CurriculumRunner):
    """Sends itself SIGINT once stage 1 has run 20 steps (a user's Ctrl-C)."""

    def _stage_done(self):
        out = super()._stage_done()
        if self.state.stage_index == 1 and self.trainer.env_steps - self.state.stage_start_steps >= 20:
            os.kill(os.getpid(), signal.SIGINT)
        return out


def test_stages_advance_at_their_caps_and_a_stopped_run_resumes_in_its_stage(tmp_path):
    cur = load_curriculum(tiny_curriculum(tmp_path))
    seed_everything(0)
    first = StopsInStage1(cur, tmp_path / "run", progress=False).run()
    assert first["stopped"] == "SIGINT" and first["stage_index"] == 1 and not first["done"]
    seed_everything(1)
    spawned = []
    make = trainer_mod.make_vector_env
    with pytest.MonkeyPatch.context() as mp:  # count the environment spawns of the resume
        mp.setattr(trainer_mod, "make_vector_env", lambda *a, **k: spawned.append(a[0]) or make(*a, **k))
        again = CurriculumRunner(cur, tmp_path / "run", progress=False)
    assert spawned == ["CartPole-v1"]  # once, straight into stage 1's environments
    assert again.state.stage_index == 1 and again.trainer.env_steps == first["env_steps"]
    assert again.trainer.tcfg.env_kwargs == {"sutton_barto_reward": True}  # the stage's environment
    done = again.run()
    assert done["done"] and done["env_steps"] == 100
    stages = json.loads((tmp_path / "run" / "curriculum.json").read_text())["stages"]
    assert [(s["name"], s["start_steps"], s["end_steps"]) for s in stages] == [
        ("short", 0, 40),
        ("barto", 40, 100),
    ]
    assert all("step cap" in s["reason"] for s in stages)  # CartPole has no goal attempts
    assert sorted(p.name for p in (tmp_path / "run" / "policies").iterdir()) == ["0_short.pt", "1_barto.pt"]
    lines = [json.loads(ln) for ln in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert {ln["stage"] for ln in lines if ln["env_steps"] <= 40} == {"short"}
    assert {ln["stage"] for ln in lines if ln["env_steps"] > 40} == {"barto"}
    progress = json.loads((tmp_path / "run" / "progress.json").read_text())
    assert progress["done"] and progress["env_steps"] == 100 and progress["stages"] == 2
    # CartPole pays 1 per live step; its Sutton-Barto reward 0, and -1 when the pole falls
    assert all(0.5 < ln["reward_per_step"] <= 1.0 for ln in lines if ln["stage"] == "short")
    assert all(-1.0 <= ln["reward_per_step"] <= 0.0 for ln in lines if ln["stage"] == "barto")
    fig = plot(tmp_path / "run", tmp_path / "fig4.png")  # Figure 4 of the run
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_stage_summary_counts_every_goal_attempt_not_only_finished_episodes(tmp_path):
    from avsn.agent.curriculum_cli import stage_summary

    def jsonl(name, rows):
        (tmp_path / name).write_text("".join(json.dumps(r) + "\n" for r in rows))

    stages = [
        {"index": 0, "name": "a", "start_steps": 0, "end_steps": 2000, "reason": "success"},
        {"index": 1, "name": "b", "start_steps": 2000, "end_steps": None, "reason": None},
    ]
    (tmp_path / "curriculum.json").write_text(json.dumps({"stages": stages}))
    # the run's counters are cumulative; stage b has not finished an episode yet
    counters = [(1000, 1, 4), (2000, 3, 5), (3000, 3, 7), (4000, 5, 9)]
    jsonl("metrics.jsonl", [{"env_steps": n, "goals_reached": g, "goal_attempts": a} for n, g, a in counters])
    jsonl("episodes.jsonl", [{"stage": "a", "env_steps": 1500, "return": 10.0, "goals": 1, "timeouts": 3}])
    a, b = stage_summary(tmp_path)
    assert (a["env_steps"], a["episodes"], a["goal_attempts"], a["success"]) == (2000, 1, 5, 3 / 5)
    assert (b["env_steps"], b["episodes"], b["goal_attempts"], b["success"]) == (2000, 0, 4, 2 / 4)
    assert math.isnan(b["mean_return"]) and a["mean_return"] == 10.0


def test_figure_4_draws_a_run_that_has_finished_no_episode_and_refuses_a_folder_without_a_run(
    tmp_path, capsys
):
    from avsn.agent.curriculum_cli import main

    stages = [{"index": 2, "name": "obstacles", "start_steps": 0, "end_steps": None, "reason": None}]
    (tmp_path / "curriculum.json").write_text(json.dumps({"stages": stages}))
    (tmp_path / "metrics.jsonl").write_text(json.dumps({"env_steps": 1000, "reward_per_step": -0.1}) + "\n")
    assert main(["--plot", str(tmp_path), "--out", str(tmp_path / "fig4.png")]) == 0
    assert (tmp_path / "fig4.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["--plot", str(tmp_path / "fig4.png.d"), "--out", str(tmp_path / "x.png")]) == 2
    assert "no curriculum.json here (not a curriculum run folder)" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


class RecordsThreads(CurriculumRunner):
    """Notes the learner's torch thread count in each stage."""

    seen: dict[int, set[int]]

    def _stage_done(self):
        self.seen.setdefault(self.state.stage_index, set()).add(torch.get_num_threads())
        return super()._stage_done()


def test_a_stage_sets_the_learners_threads_and_the_next_goes_back_to_the_presets(tmp_path):
    data = yaml.safe_load(Path(tiny_curriculum(tmp_path)).read_text())
    data["stages"][0]["learner_threads"] = 2  # the tiny preset's threads: 1
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(data))
    cur = load_curriculum(tmp_path / "tiny.yaml")
    before = torch.get_num_threads()
    try:
        seed_everything(0)
        runner = RecordsThreads(cur, tmp_path / "run", progress=False)
        runner.seen = {}
        assert runner.run()["done"]
    finally:
        torch.set_num_threads(before)
    assert runner.seen == {0: {2}, 1: {1}}


def test_an_ablation_starts_from_a_branch_of_another_run(tmp_path):
    cur = load_curriculum(tiny_curriculum(tmp_path))
    seed_everything(0)
    CurriculumRunner(cur, tmp_path / "main", progress=False).run()
    branch = tmp_path / "main" / "branches" / "0_short"
    assert sorted(p.name for p in branch.iterdir()) == ["checkpoint.pt", "policy.pt", "replay.npz"]
    ablation = {
        "train_preset": "tiny",
        "train": {"log_every": 10, "prefill": 16},
        "start_from": str(branch),
        "stages": [
            {"name": "own", "env": "CartPole-v1", "max_steps": 30, "advance": {"success": {"attempts": 1}}}
        ],
    }
    path = tmp_path / "ablation.yaml"
    path.write_text(yaml.safe_dump(ablation))
    seed_everything(0)
    out = CurriculumRunner(load_curriculum(path), tmp_path / "ablation", progress=False).run()
    assert out["done"] and out["env_steps"] == 40 + 30  # continued from the branch's 40 steps
    state = json.loads((tmp_path / "ablation" / "curriculum.json").read_text())
    assert state["branched_from"].endswith("at env step 40")
    assert [(s["name"], s["start_steps"], s["end_steps"]) for s in state["stages"]] == [("own", 40, 70)]
    # the branch keeps the state of its moment, whatever both runs wrote afterwards
    import torch

    assert torch.load(branch / "checkpoint.pt", weights_only=False)["counters"]["env_steps"] == 40


def test_start_from_a_folder_without_a_checkpoint_is_refused(tmp_path):
    with pytest.raises(CurriculumError, match=r"start_from: .* holds no checkpoint\.pt"):
        load_curriculum(write(tmp_path, GOOD, start_from=str(tmp_path)))


def test_the_commands_threads_refuses_a_bad_count_before_creating_the_run(tmp_path, capsys):
    from avsn.agent.curriculum_cli import main

    rc = main(["--config", tiny_curriculum(tmp_path), "--logdir", str(tmp_path / "run"), "--threads", "0"])
    assert rc == 2
    assert "learner_threads: expected a positive thread count, got 0" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_new_run_starts_from_a_policy_files_weights_with_the_named_networks_fresh(tmp_path):
    cur = load_curriculum(tiny_curriculum(tmp_path))
    seed_everything(0)
    CurriculumRunner(cur, tmp_path / "main", progress=False).run()
    source = tmp_path / "main" / "policies" / "0_short.pt"
    saved = torch.load(source, weights_only=True)["model"]
    seed_everything(1)
    runner = CurriculumRunner(
        cur, tmp_path / "new", progress=False, init_weights=str(source), init_reset=("actor",)
    )
    mine = runner.trainer.agent.state_dict()
    assert runner.trainer.env_steps == 0 and len(runner.trainer.replay) == 0  # a new run
    assert all(torch.equal(mine[k], v) for k, v in saved.items() if not k.startswith("actor."))
    actor = [k for k in saved if k.startswith("actor.") and k.endswith("weight")]
    assert actor and all(not torch.equal(mine[k], saved[k]) for k in actor)  # fresh, not the file's
    assert runner.run()["done"]
    state = json.loads((tmp_path / "new" / "curriculum.json").read_text())
    assert state["init_from"].startswith(str(source)) and "fresh actor" in state["init_from"]
    assert '"env_steps": 40' in state["init_from"]  # the file's meta: where its weights came from
    again = CurriculumRunner(cur, tmp_path / "new", progress=False, init_weights=str(source))
    assert again.trainer.env_steps == 100  # a resume: the weights are not applied again
    trained = torch.load(tmp_path / "new" / "policy.pt", weights_only=True)["model"]
    assert all(torch.equal(v, trained[k]) for k, v in again.trainer.agent.state_dict().items())


def test_a_new_run_from_a_milestone_can_begin_in_a_later_stage(tmp_path):
    cur = load_curriculum(tiny_curriculum(tmp_path))
    seed_everything(0)
    CurriculumRunner(cur, tmp_path / "main", progress=False).run()
    source = tmp_path / "main" / "policies" / "0_short.pt"
    runner = CurriculumRunner(cur, tmp_path / "new", progress=False, init_weights=str(source), start_stage=1)
    assert runner.trainer.tcfg.env_kwargs == {"sutton_barto_reward": True}  # stage 1's environments
    assert runner.run()["done"] and runner.trainer.env_steps == 60  # stage 1's cap, from step 0
    stages = json.loads((tmp_path / "new" / "curriculum.json").read_text())["stages"]
    rows = [(s["index"], s["name"], s["start_steps"], s["end_steps"]) for s in stages]
    assert rows == [(1, "barto", 0, 60)]
    assert sorted(p.name for p in (tmp_path / "new" / "policies").iterdir()) == ["1_barto.pt"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--init-reset", "actor"], "--init-reset: give --init-weights too"),
        (["--init-weights", "NOFILE"], "no such weights file"),
        (["--init-weights", "POLICY", "--init-reset", "actor,wings"], "holds no network 'wings'"),
        (["--start-stage", "barto"], "--start-stage: give --init-weights too"),
        (["--init-weights", "POLICY", "--start-stage", "nope"], "--start-stage: 'nope' is not a stage"),
    ],
)
def test_the_commands_init_weights_refuses_bad_input_before_creating_the_run(tmp_path, capsys, args, message):
    from avsn.agent.curriculum_cli import main
    from avsn.agent.dreamer import Dreamer
    from avsn.agent.dreamer_config import make_config
    from avsn.agent.spaces import ObsKey
    from avsn.agent.weights import export_policy

    policy = tmp_path / "policy.pt"
    export_policy(Dreamer({"x": ObsKey("vector", (4,))}, 2, make_config("tiny")), policy)
    args = [str(policy) if a == "POLICY" else str(tmp_path / "none.pt") if a == "NOFILE" else a for a in args]
    rc = main(["--config", tiny_curriculum(tmp_path), "--logdir", str(tmp_path / "run"), *args])
    assert rc == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_policy_file_of_other_networks_is_refused_by_name(tmp_path):
    from avsn.agent.dreamer import Dreamer
    from avsn.agent.dreamer_config import make_config
    from avsn.agent.spaces import ObsKey
    from avsn.agent.weights import export_policy, init_from_policy

    spec = {"x": ObsKey("vector", (4,))}
    export_policy(Dreamer(spec, 2, make_config("tiny")), tmp_path / "two.pt")
    with pytest.raises(ValueError, match=r"built for observation .* and 2 actions; this run has .* and 3"):
        init_from_policy(Dreamer(spec, 3, make_config("tiny")), tmp_path / "two.pt")
    wider = make_config("tiny", ["rssm.deter=64"])
    with pytest.raises(ValueError, match="its networks differ from this run's"):
        init_from_policy(Dreamer(spec, 2, wider), tmp_path / "two.pt")


def test_a_policy_file_of_other_networks_is_refused_and_leaves_no_run_behind(tmp_path, capsys):
    from avsn.agent.curriculum_cli import main

    config = tiny_curriculum(tmp_path)
    seed_everything(0)
    CurriculumRunner(load_curriculum(config), tmp_path / "main", progress=False).run()
    policy = str(tmp_path / "main" / "policies" / "0_short.pt")
    args = ["--config", config, "--logdir", str(tmp_path / "new"), "--init-weights", policy]
    assert main([*args, "--set", "rssm.deter=32"]) == 2  # the tiny preset's deter is 16
    assert "its networks differ from this run's" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
