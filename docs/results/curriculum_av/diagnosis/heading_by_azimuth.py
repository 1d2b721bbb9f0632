"""Does a policy steer by the goal? Its heading choice against the goal's bearing, and what the
guide's choice depends on (attempt 5, README.md here).

    python docs/results/curriculum_av/diagnosis/heading_by_azimuth.py POLICY.pt
    python docs/results/curriculum_av/diagnosis/heading_by_azimuth.py POLICY.pt --replay RUN/replay.npz

Part 1 (the policy): the stage ``near_goals`` world of the yardstick (Inspection, 30 % of its
obstacles, seed 1); after ``--warm`` real steps the same observation is fed ``--hold`` more steps
with the goal set at each bearing of a grid (2.5 m away). For each bearing it prints the target the
world model decodes from the posterior and the actor's probabilities over the 12 heading offsets
(summed over speeds and pans). A policy that steers moves its heading mass with the bearing.

Part 2 (``--replay``): on the guided steps of a saved replay (``is_guided``; a replay saved before
that flag: ``--column``), a small MLP fitted to the guide's heading from the raw goal vector and
velocities (80 % of the steps, in time order; scored on the rest). It says how well the goal alone
determines the guide's heading: the ceiling of an imitation that reads the goal.
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

from avsn import action_codec as codec
from avsn.agent.action_probe import stored_replay
from avsn.agent.distributions import symexp
from avsn.agent.policy import load_policy
from avsn.envs.sources import EnvSource

BEARINGS_DEG = (-150, -90, -45, 0, 45, 90, 150)
ENV = {"heat": "none", "camera": "fast", "detector": "sim", "depth": "sim", "goal_max_distance_m": 5.0}


def policy_part(checkpoint: str, warm: int, hold: int) -> list[dict]:
    source = EnvSource("inspection", num_pedestrians=0, density_scale=0.3, world_seed=0, env_kwargs=ENV)
    policy = load_policy("dreamer", checkpoint=checkpoint, greedy=True)
    inputs, _ = source.reset(1)
    policy.reset()
    for _ in range(warm):
        inputs, _ = source.step(policy.act(inputs))
    source.close()
    model, rows = policy.model, []
    for deg in BEARINGS_DEG:
        obs = policy._batch({**inputs, "target": np.array([2.5, math.radians(deg)], np.float32)})
        with torch.no_grad():
            deter, stoch, prev = policy.state
            token = model.encoder(obs)
            for _ in range(hold):
                deter, stoch, _ = model.rssm.obs_step(deter, stoch, prev, token, torch.tensor([False]))
            decoded = symexp(model.decoder(deter, stoch.flatten(-2))["target"][0])
            probs = model.policy_dist(model.feat(deter, stoch)).probs[0]
        heading = probs.reshape(len(codec.SPEEDS_MPS), codec.NUM_HEADINGS, codec.NUM_PANS).sum((0, 2))
        rows.append(
            {
                "bearing_deg": deg,
                "decoded_target": [round(float(v), 2) for v in decoded],
                "heading_probs": [round(float(p), 3) for p in heading],
                "likeliest_offset_deg": round(math.degrees(codec.HEADING_OFFSETS_RAD[int(heading.argmax())])),
            }
        )
    return rows


def guide_part(replay: str, column: int | None, steps: int) -> dict:
    keys = ("target", "velocities", "action")
    data, *_ = stored_replay(Path(replay), (*keys, "is_guided"))
    guided = data.get("is_guided")
    if guided is None or not guided.any():
        if column is None:
            raise SystemExit(f"{replay}: no step is marked is_guided; name the guide's stream with --column")
        guided = np.zeros_like(data["action"], bool)
        guided[column] = True
    target, vel, action = (data[k][guided] for k in keys)  # [N, ...] in stream-then-time order
    heading = torch.tensor((action // codec.NUM_PANS) % codec.NUM_HEADINGS)
    x = np.concatenate([target[:, :1], np.sin(target[:, 1:2]), np.cos(target[:, 1:2]), vel], 1)
    x = torch.tensor(x, dtype=torch.float32)
    cut = int(0.8 * len(x))
    torch.manual_seed(0)
    mlp = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], 128),
        torch.nn.SiLU(),
        torch.nn.Linear(128, 128),
        torch.nn.SiLU(),
        torch.nn.Linear(128, codec.NUM_HEADINGS),
    )
    opt = torch.optim.Adam(mlp.parameters(), 1e-3)
    for _ in range(steps):
        idx = torch.randint(0, cut, (512,))
        loss = torch.nn.functional.cross_entropy(mlp(x[idx]), heading[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred, truth = mlp(x[cut:]).argmax(1), heading[cut:]
    straight = truth == codec.NUM_HEADINGS // 2  # offset 0: straight ahead
    turning = (pred[~straight] == truth[~straight]).float().mean()
    return {
        "guided_steps": len(x),
        "heading_accuracy": round(float((pred == truth).float().mean()), 3),
        "heading_accuracy_when_turning": round(float(turning), 3),
        "straight_share": round(float(straight.float().mean()), 3),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policy", help="a policy file (a run's policy.pt or a milestone)")
    p.add_argument("--warm", type=int, default=10, help="real steps before the probe")
    p.add_argument("--hold", type=int, default=5, help="steps the probed observation is held")
    p.add_argument("--replay", help="a saved replay.npz with a guide's steps (part 2)")
    p.add_argument("--column", type=int, help="the guide's stream in a replay without is_guided")
    p.add_argument("--fit-steps", type=int, default=1500)
    args = p.parse_args()
    out = {"policy": args.policy, "by_bearing": policy_part(args.policy, args.warm, args.hold)}
    if args.replay:
        out["guide"] = {"replay": args.replay, **guide_part(args.replay, args.column, args.fit_steps)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
