"""What a stage of the curriculum pays a policy that can drive, and one that cannot: the lines a
learning curve of that stage is read against (README.md here).

    python docs/results/curriculum_av/yardstick.py goal_seek_scan --steps 3000 --seed 1
    python docs/results/curriculum_av/yardstick.py random --steps 3000 --seed 1
    python docs/results/curriculum_av/yardstick.py dreamer --checkpoint ../data/runs/av3/policy.pt
    python docs/results/curriculum_av/yardstick.py goal_seek_scan --goal-max-distance-m 5  # near_goals
    python docs/results/curriculum_av/yardstick.py dreamer --checkpoint ... --greedy  # its likeliest actions

Runs the policy in the environment of the stage ``goals`` (Inspection, 30 % of its obstacles, no
pedestrians, heat off, 207 s goal timeouts; with ``--goal-max-distance-m 5`` the stage
``near_goals``) and prints one JSON line: the reward per step, each reward term per step, goals
reached and timeouts, and ``turns_toward``: of the steps that turn while the goal is more than
15 deg off the nose, the share that turn toward it (0.5 for a policy blind to the goal).
``goal_seek_scan`` (agent/scripted.py) steers on the LiDAR, which the agent does not see; it is a
yardstick, not a bound.
"""

import argparse
import json
import math

from avsn.agent.policy import load_policy
from avsn.envs.sources import EnvSource

STAGE_1 = dict(num_pedestrians=0, density_scale=0.3, world_seed=0)
ENV = {"heat": "none", "camera": "fast", "detector": "sim", "depth": "sim"}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policy", help="a name in avsn.registry.POLICIES (goal_seek_scan, random, nav2, ...)")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--checkpoint", help="the dreamer policy's weights (a run's policy.pt)")
    p.add_argument("--goal-max-distance-m", type=float, help="goals at most this far (near_goals: 5)")
    p.add_argument("--greedy", action="store_true", help="the dreamer policy takes its most likely action")
    args = p.parse_args()
    env = {**ENV, "goal_max_distance_m": args.goal_max_distance_m}
    source = EnvSource("inspection", **STAGE_1, env_kwargs=env)
    kwargs = {"seed": args.seed} if args.policy == "random" else {}
    if args.checkpoint:
        kwargs["checkpoint"] = args.checkpoint
    if args.greedy:
        kwargs["greedy"] = True
    policy = load_policy(args.policy, **kwargs)
    inputs, _ = source.reset(args.seed)
    policy.reset()
    terms: dict[str, float] = {}
    goals = timeouts = 0
    toward = turns = 0
    for _ in range(args.steps):
        azimuth_rad = float(inputs["target"][1])
        cmd = policy.act(inputs)
        if abs(azimuth_rad) > math.radians(15) and cmd.angular_radps != 0.0:
            turns += 1
            toward += (cmd.angular_radps > 0) == (azimuth_rad > 0)  # both counter-clockwise: toward
        inputs, info = source.step(cmd)
        for name, value in info["reward_terms"].items():
            terms[name] = terms.get(name, 0.0) + value
        goals += bool(info["events"].get("goal_reached"))
        if info["events"].get("timed_out"):
            timeouts += 1
            policy.reset()
    source.close()
    per_step = {name: round(v / args.steps, 4) for name, v in terms.items()}
    head = {"policy": args.policy, "steps": args.steps, "seed": args.seed}
    if args.goal_max_distance_m:
        head["goal_max_distance_m"] = args.goal_max_distance_m
    if args.checkpoint:
        head["checkpoint"] = args.checkpoint
    if args.greedy:
        head["greedy"] = True
    head.update(goals=goals, timeouts=timeouts, turns_toward=round(toward / turns, 3) if turns else None)
    print(json.dumps({**head, "reward_per_step": per_step["total"], "terms_per_step": per_step}))


if __name__ == "__main__":
    main()
