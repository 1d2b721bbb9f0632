"""What the critic expects against what each driver's steps then earned, in a run with a guide.

    python docs/results/curriculum_av/diagnosis/critic_by_driver.py ../data/runs/av4

From the run's own checkpoint and replay (it unpickles: only a run folder this machine wrote):
for each environment column of the replay (column 0 is the guide's when the stage has one), the
critic's value of replayed posterior states against the discounted return that actually followed
them in the replay (discount 1 - 1/horizon, summed over the next 1500 steps, 0.997^1500 = 0.011),
and the reward head's mean prediction against the mean reward. A critic that values the agent's
states as it values the guide's, far above what the agent then earns, gives the actor no reason
to steer.
"""

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from avsn.agent.action_probe import load_run_agent, posterior, stored_replay
from avsn.agent.trainer import REPLAY

FUTURE = 1500  # steps of realized return after each state
WARMUP = 32  # posterior steps before the states that are scored


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir")
    p.add_argument("--windows", type=int, default=24, help="replay windows per column")
    args = p.parse_args()
    torch.manual_seed(0)
    run = Path(args.run_dir)
    agent, ckpt = load_run_agent(run)
    cfg = agent.cfg
    data, filled, slots, _ = stored_replay(run / REPLAY)
    if filled == slots:
        raise SystemExit(f"{run}: the replay ring has wrapped; this script reads an unwrapped one")
    gamma = 1.0 - 1.0 / cfg.horizon
    weights = gamma ** np.arange(FUTURE)
    rng = np.random.default_rng(0)
    length = WARMUP + cfg.batch_length
    rows = []
    for col in range(data["reward"].shape[0]):
        starts = rng.integers(0, filled - length - FUTURE, args.windows)
        idx = starts[:, None] + np.arange(length)[None]
        batch = {k: v[col][idx] for k, v in data.items()}
        _, deter, stoch = posterior(agent, batch)
        with torch.no_grad():
            feat = agent.feat(deter, stoch)
            value = agent.value(agent.critic, feat).pred().numpy().reshape(args.windows, length)
            reward = agent.value(agent.reward, feat).pred().numpy().reshape(args.windows, length)
        value, reward = value[:, WARMUP:], reward[:, WARMUP:]
        scored = idx[:, WARMUP:]
        rew = data["reward"][col]
        realized = np.array([[rew[t + 1 : t + 1 + FUTURE] @ weights for t in row] for row in scored])
        rows.append(
            {
                "column": col,
                "critic_value": round(float(value.mean()), 2),
                "realized_return": round(float(realized.mean()), 2),
                "reward_head": round(float(reward.mean()), 3),
                "reward": round(float(rew[scored].mean()), 3),
                "goal_steps_per_1000": round(1000 * float((rew[:filled] > 50).mean()), 2),
            }
        )
    counters = ckpt["counters"]
    head = {"run": str(run), "env_steps": counters["env_steps"], "updates": counters["grad_steps"]}
    print(json.dumps({**head, "columns": rows}, indent=1))


if __name__ == "__main__":
    main()
