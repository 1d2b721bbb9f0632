"""Where a pixel-grid policy fails: every start of PixelGoalGridDense-v1, once (used in README.md here).

    python docs/agent/probe_grid_starts.py runs/griddense_v3_s0/policy.pt [--greedy] [--json out.json]

Runs the policy from each of the 600 (agent cell, goal cell) starts of the 5x5 grid, with sampled
actions (seeded) or greedy ones, and prints the share of starts that reach the goal within the
40-step limit, split by the start's Manhattan distance, by whether agent and goal share a row or
a column, and by whether the agent (the goal) is on the border. For the starts that time out it prints how
the last 10 steps look: the agent pressing against a wall (its cell unchanged), swinging between
two cells, or wandering.
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections import Counter

import numpy as np
import torch

from avsn.agent.gridworld import PixelGoalGrid
from avsn.agent.policy import load_policy


def run_start(policy, env: PixelGoalGrid, agent: tuple[int, int], goal: tuple[int, int]) -> list:
    """The agent's cells from ``agent`` until the goal or the step limit (first cell included)."""
    env.reset(seed=0)
    env.agent, env.goal = np.array(agent), np.array(goal)
    obs = {"image": env._draw()}
    policy.reset()
    cells = [tuple(env.agent)]
    for _ in range(env.max_steps):
        obs, _, reached, truncated, _ = env.step(policy.act(obs).action_index)
        cells.append(tuple(int(c) for c in env.agent))
        if reached or truncated:
            break
    return cells


def failure_kind(cells: list) -> str:
    last = cells[-10:]
    if len(set(last)) == 1:
        return "pressing against a wall"
    if len(set(last)) == 2:
        return "swinging between two cells"
    return "wandering"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy", help="a policy.pt of a PixelGoalGridDense-v1 run")
    ap.add_argument("--greedy", action="store_true", help="the most likely action instead of a sample")
    ap.add_argument("--json", help="write the figures here too")
    args = ap.parse_args()
    torch.set_num_threads(1)
    policy = load_policy("dreamer", checkpoint=args.policy, greedy=args.greedy, seed=0)
    env = PixelGoalGrid(progress_reward=0.1, success_color=True)
    n = env.size
    cells = list(itertools.product(range(n), range(n)))
    rows = []
    for agent, goal in itertools.permutations(cells, 2):
        path = run_start(policy, env, agent, goal)
        rows.append({
            "agent": agent, "goal": goal, "reached": path[-1] == goal, "steps": len(path) - 1,
            "dist": abs(agent[0] - goal[0]) + abs(agent[1] - goal[1]),
            "aligned": agent[0] == goal[0] or agent[1] == goal[1],
            "border": min(agent) == 0 or max(agent) == n - 1,
            "goal_border": min(goal) == 0 or max(goal) == n - 1,
            "kind": None if path[-1] == goal else failure_kind(path),
        })  # fmt: skip

    def share(sel) -> str:
        sel = list(sel)
        return f"{np.mean([r['reached'] for r in sel]):.2f} of {len(sel)}" if sel else "-"

    out = {
        "policy": args.policy,
        "greedy": args.greedy,
        "reached": share(rows),
        "by_distance": {d: share(r for r in rows if r["dist"] == d) for d in range(1, 2 * n - 1)},
        "aligned": share(r for r in rows if r["aligned"]),
        "not_aligned": share(r for r in rows if not r["aligned"]),
        "agent_on_border": share(r for r in rows if r["border"]),
        "agent_inside": share(r for r in rows if not r["border"]),
        "goal_on_border": share(r for r in rows if r["goal_border"]),
        "goal_inside": share(r for r in rows if not r["goal_border"]),
        "timeouts": dict(Counter(r["kind"] for r in rows if not r["reached"])),
        "extra_steps_when_reached": float(np.mean([r["steps"] - r["dist"] for r in rows if r["reached"]])),
    }
    for k, v in out.items():
        print(f"{k}: {v}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
