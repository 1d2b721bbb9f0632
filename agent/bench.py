"""Speed of the DreamerV3 implementation on this machine (``python -m avsn.agent.bench``).

Measures, for a preset (default size1m) at batch ``B x T`` (default 16 x 64):

- gradient steps per second of the world model alone (``train_step(imagine=False)``: encoder, RSSM
  observe, decoder, reward, continue and KL losses, backward, LaProp step) and of the full update;
  the actor-critic share is the difference (imagination of 15 steps from every posterior state, actor,
  critic and replay value losses);
- policy inference time per step at batch 1 (encoder + one posterior step + actor sample), for a
  CartPole-like vector observation and for the AVSN observation (96x96x3 image, 192-D heat vector,
  view token, IMU, target, velocities; 180 actions).

``--designs``, ``--schedules`` and ``--precisions`` time the AVSN update of two or three variants
side by side in one process (the reference CNN, the reference schedule, float32 against bf16).
With ``--compile`` it also times ``torch.compile`` of the inference step (reported with its compile
time). Timings are medians over repeats; the machine is shared, so compare rows of one run only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import gymnasium as gym
import numpy as np
import torch

from avsn.timing import timed_runs

from .dreamer import Dreamer
from .dreamer_config import make_config
from .spaces import obs_spec


def cartpole_space() -> gym.Space:
    return gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)


def avsn_space() -> gym.Space:
    f32 = np.float32
    return gym.spaces.Dict(
        {
            "fused_image": gym.spaces.Box(0, 255, (96, 96, 3), np.uint8),
            "heat_vector": gym.spaces.Box(0, np.inf, (192,), f32),
            "vis_window": gym.spaces.Discrete(5),
            "imu": gym.spaces.Box(-np.pi, np.pi, (3,), f32),
            "target": gym.spaces.Box(-np.inf, np.inf, (2,), f32),
            "velocities": gym.spaces.Box(-np.inf, np.inf, (2,), f32),
        }
    )


def random_obs(spec, lead: tuple[int, ...], gen: torch.Generator) -> dict[str, torch.Tensor]:
    out = {}
    for k, key in spec.items():
        if key.kind == "image":
            out[k] = torch.randint(0, 256, (*lead, *key.shape), dtype=torch.uint8, generator=gen)
        elif key.kind == "discrete":
            out[k] = torch.randint(0, key.classes, lead, generator=gen)
        else:
            out[k] = torch.randn(*lead, *key.shape, generator=gen)
    return out


def random_batch(spec, num_actions: int, b: int, t: int, seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    batch = random_obs(spec, (b, t), gen)
    batch["action"] = torch.randint(0, num_actions, (b, t), generator=gen)
    batch["reward"] = torch.randn(b, t, generator=gen)
    batch["is_first"] = torch.zeros(b, t, dtype=torch.bool)
    batch["is_first"][:, 0] = True
    batch["is_last"] = torch.zeros(b, t, dtype=torch.bool)
    batch["is_terminal"] = torch.rand(b, t, generator=gen) < 0.01
    return batch


def _median_time(fn, repeats: int, warmup: int) -> float:
    return statistics.median(timed_runs(fn, repeats, warmup))


def bench_train(space, num_actions, preset, b, t, repeats, warmup, overrides=()) -> dict:
    torch.manual_seed(0)
    cfg = make_config(preset, [f"batch_size={b}", f"batch_length={t}", *overrides])
    agent = Dreamer(obs_spec(space), num_actions, cfg)
    batch = random_batch(agent.spec, num_actions, b, t)
    wm = _median_time(lambda: agent.train_step(batch, imagine=False), repeats, warmup)
    full = _median_time(lambda: agent.train_step(batch), repeats, warmup)
    return {
        "wm_s": wm,
        "full_s": full,
        "ac_s": full - wm,
        "wm_steps_per_s": 1 / wm,
        "full_steps_per_s": 1 / full,
        "params": sum(p.numel() for n, p in agent.named_parameters() if not n.startswith("slow_critic.")),
    }


DESIGNS = {
    # the reference 2024 CNN (stride-1 5x5 convolutions + max-pool, NCHW) at the size1m widths
    "reference_2024": ("size1m", []),
    # presets.yaml `avsn`: the 2023 paper's strided CNN, channels_last, compiled world model
    "avsn_preset": ("avsn", []),
    "avsn_preset_eager": ("avsn", ["compile=false"]),
}


# the avsn preset's schedule (batch 16 x 32, imagination from the last 8 states) against the
# reference's (16 x 64, from every state) on the same network
SCHEDULES = {
    "reference_schedule": ("avsn", ["batch_length=64", "imag_last=0"]),
    "avsn_preset": ("avsn", []),
}


# the avsn preset's update in float32 and under bf16 autocast (the reference's compute dtype)
PRECISIONS = {
    "float32": ("avsn", []),
    "bfloat16": ("avsn", ["precision=bfloat16"]),
}

# which variant each comparison divides by which
RATIOS = {
    "designs": ("reference_2024", "avsn_preset"),
    "schedules": ("reference_schedule", "avsn_preset"),
    "precisions": ("float32", "bfloat16"),
}


def bench_designs(b: int | None, t: int | None, repeats: int, warmup: int, variants=DESIGNS) -> dict:
    """Full update on the AVSN observation per variant (preset, overrides), in one process (same
    machine state), at batch ``b x t`` (None: the variant's own)."""
    shape = [f"batch_size={b}", f"batch_length={t}"] if b and t else []
    out = {}
    for name, (preset, overrides) in variants.items():
        t0 = time.perf_counter()
        torch.manual_seed(0)
        cfg = make_config(preset, [*shape, *overrides])
        agent = Dreamer(obs_spec(avsn_space()), 180, cfg)
        batch = random_batch(agent.spec, 180, cfg.batch_size, cfg.batch_length)
        agent.train_step(batch)  # compiles when the preset asks for it
        first_s = time.perf_counter() - t0
        wm = _median_time(
            lambda agent=agent, batch=batch: agent.train_step(batch, imagine=False), repeats, warmup
        )
        full = _median_time(lambda agent=agent, batch=batch: agent.train_step(batch), repeats, warmup)
        out[name] = {
            "batch": [cfg.batch_size, cfg.batch_length],
            "imag_last": cfg.imag_last,
            "wm_s": wm,
            "full_s": full,
            **({"compile_s": first_s} if cfg.compile else {}),
        }
    return out


def bench_policy(space, num_actions, preset, repeats, warmup, compile_: bool = False) -> dict:
    torch.manual_seed(0)
    agent = Dreamer(obs_spec(space), num_actions, make_config(preset)).eval()
    gen = torch.Generator().manual_seed(1)
    obs = random_obs(agent.spec, (1,), gen)
    state = [agent.initial_state(1)]
    first = torch.tensor([False])

    def step(fn):
        def run():
            _action, state[0] = fn(obs, first, state[0])

        return run

    out = {"eager_ms": 1e3 * _median_time(step(agent.act), repeats, warmup)}
    if compile_:
        t0 = time.perf_counter()
        compiled = torch.compile(agent.act)
        try:
            step(compiled)()
            out["compile_s"] = time.perf_counter() - t0
            out["compiled_ms"] = 1e3 * _median_time(step(compiled), repeats, warmup)
        except Exception as e:  # no C++ toolchain etc.: report instead of failing the benchmark
            out["compile_error"] = f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avsn.agent.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="size1m")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--length", type=int, default=64)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--compile", action="store_true", help="also time torch.compile of the policy step")
    p.add_argument("--avsn-train", action="store_true", help="also time training on the AVSN observation")
    p.add_argument(
        "--designs",
        action="store_true",
        help="time the AVSN observation's update with the reference 2024 CNN and with the AVSN preset "
        "(strided CNN, channels_last, compiled world model) side by side",
    )
    p.add_argument(
        "--schedules",
        action="store_true",
        help="time the AVSN preset's update with its schedule (16 x 32, imagination from the last 8 "
        "states) and with the reference's (16 x 64, from every state) side by side",
    )
    p.add_argument(
        "--precisions",
        action="store_true",
        help="time the AVSN preset's update in float32 and in bfloat16 autocast side by side",
    )
    p.add_argument("--json", default=None, help="write the results to this file")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    res: dict = {"preset": args.preset, "batch": [args.batch, args.length], "threads": args.threads}
    res["train_cartpole"] = bench_train(
        cartpole_space(), 2, args.preset, args.batch, args.length, args.repeats, args.warmup
    )
    if args.avsn_train:
        res["train_avsn"] = bench_train(
            avsn_space(), 180, args.preset, args.batch, args.length, args.repeats, args.warmup
        )
    if args.designs:
        res["designs"] = bench_designs(args.batch, args.length, args.repeats, args.warmup)
    if args.schedules:
        res["schedules"] = bench_designs(None, None, args.repeats, args.warmup, SCHEDULES)
    if args.precisions:
        res["precisions"] = bench_designs(args.batch, args.length, args.repeats, args.warmup, PRECISIONS)
    n = max(50, 20 * args.repeats)
    res["policy_cartpole"] = bench_policy(cartpole_space(), 2, args.preset, n, 10, args.compile)
    res["policy_avsn"] = bench_policy(avsn_space(), 180, args.preset, n, 10, args.compile)
    print(f"DreamerV3 {args.preset}, batch {args.batch} x {args.length}, {args.threads} thread(s)")
    for name in ("train_cartpole", "train_avsn"):
        if name in res:
            r = res[name]
            print(
                f"  {name}: world model {r['wm_steps_per_s']:.2f} steps/s ({r['wm_s'] * 1e3:.0f} ms), "
                f"full update {r['full_steps_per_s']:.2f} steps/s ({r['full_s'] * 1e3:.0f} ms), "
                f"actor-critic share {r['ac_s'] * 1e3:.0f} ms, {r['params']:,} parameters"
            )
    for kind, (base, new) in RATIOS.items():
        for name, r in res.get(kind, {}).items():
            extra = f" (compile {r['compile_s']:.0f} s)" if "compile_s" in r else ""
            wm_ms, full_ms = r["wm_s"] * 1e3, r["full_s"] * 1e3
            shape = f"{r['batch'][0]} x {r['batch'][1]}, imag_last {r['imag_last']}"
            times = f"world model {wm_ms:.0f} ms, full update {full_ms:.0f} ms{extra}"
            print(f"  AVSN update, {name} ({shape}): {times}")
        if kind in res:
            d = res[kind]
            ratio = d[base]["full_s"] / d[new]["full_s"]
            print(f"  ratio {base} / {new}: full update {ratio:.2f}x")
    for name in ("policy_cartpole", "policy_avsn"):
        r = res[name]
        extra = ""
        if "compiled_ms" in r:
            extra = f", compiled {r['compiled_ms']:.2f} ms (compile {r['compile_s']:.0f} s)"
        elif "compile_error" in r:
            extra = f", torch.compile failed: {r['compile_error']}"
        print(f"  {name}: {r['eager_ms']:.2f} ms per step at batch 1{extra}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
