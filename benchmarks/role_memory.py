"""Does a perception role's own step grow its memory? Its real loop in-process, faster than real time.

Creates a private copy of the run's blocks, builds ``--role`` (``attention_inference`` or
``fusion``) from the default run config, and drives its :class:`~avsn.runtime.role.RoleLoop`
step by step (block reads, the role's step, its writes, status beats, the periodic
``malloc_trim``) on synthetic sim frames: noise images with one to three "persons" (person-id
boxes that move and change in number), a new episode every ``--episode-every`` frames, and for
fusion a heatmap, a robot state and an ``r1_action`` whose window sweeps all five. Frame times
advance 0.1 s per step, so the attention model runs every second step as in a 5 Hz run; no
frame waits on another process. Every ``--every`` steps it prints RSS and its parts, glibc's
heap and CPython's small-object arenas; at the end, the anonymous memory's slope per step after
``--warmup-steps`` (Theil-Sen, as the soak). Set the role processes' allocator settings in the
environment to measure what a run sees, e.g.
``MALLOC_ARENA_MAX=2 MALLOC_MMAP_THRESHOLD_=131072 python -m avsn.benchmarks.role_memory``.
"""

from __future__ import annotations

import gc
import logging
import os

import numpy as np
from tqdm import tqdm

from avsn.cli_help import HelpParser
from avsn.config import from_dict
from avsn.runtime import memory
from avsn.runtime.block import Block
from avsn.runtime.layout import load_layout
from avsn.runtime.registry import resolve_role_class
from avsn.runtime.role import RoleContext, RoleLoop
from avsn.runtime.run_config import load_run_config

from .soak import theil_sen

ROLES = ("attention_inference", "fusion")
FRAME_PERIOD_NS = 100_000_000  # 10 Hz frames


def _zeros(block: Block) -> dict[str, np.ndarray]:
    return {f: np.zeros(s.shape, s.dtype) for f, s in block.spec.fields.items()}


class SyntheticSim:
    """The sim's blocks as the two roles read them, made up frame by frame (seeded)."""

    def __init__(self, blocks: dict[str, Block], episode_every: int, seed: int = 0):
        self.blocks = blocks
        self.rng = np.random.default_rng(seed)
        self.episode_every = episode_every
        n = blocks["fisheye_frame"].spec.fields["rgb"].shape[0]
        self.rgb = self.rng.integers(0, 255, (n, n, 3), dtype=np.uint8)  # [N,N,3]
        self.depth = np.full((n, n), 3.0, np.float32)  # [N,N]
        self.n = n
        self.fields = {
            b: _zeros(blocks[b]) for b in ("world_truth", "robot_state", "attention_heatmap", "r1_action")
        }

    def publish(self, k: int, base_ns: int) -> None:
        n, cap = self.n, base_ns + k * FRAME_PERIOD_NS
        ids = np.zeros((n, n), np.uint8)  # [N,N]
        for p in range(1 + (k // 37) % 3):  # one to three persons, moving
            x = (n // 4 + 9 * k + 131 * p) % (n // 2) + n // 4
            ids[n // 2 - 60 : n // 2 + 60, x : x + 30 + 10 * p] = p + 1
        self.blocks["fisheye_frame"].write(
            {"rgb": self.rgb, "depth_m": self.depth, "person_id": ids, "has_depth": np.bool_(True),
             "has_person_id": np.bool_(True), "source_kind": np.int32(0), "source_index": np.int64(k)},
            capture_ns=cap, frame_id=k,
        )  # fmt: skip
        wt = self.fields["world_truth"]
        wt["episode"] = np.asarray(k // self.episode_every if self.episode_every else 0, wt["episode"].dtype)
        self.blocks["world_truth"].write(wt, capture_ns=cap, frame_id=k)
        self.blocks["robot_state"].write(self.fields["robot_state"], capture_ns=cap, frame_id=k)
        heat = self.fields["attention_heatmap"]
        heat["heatmap"] = self.rng.random(heat["heatmap"].shape, np.float32)
        self.blocks["attention_heatmap"].write(heat, capture_ns=cap, frame_id=k)
        act = self.fields["r1_action"]
        if "vis_window" in act:
            act["vis_window"] = np.asarray((k // 5) % 5, act["vis_window"].dtype)  # sweep the windows
        self.blocks["r1_action"].write(act, capture_ns=cap, frame_id=k)


def figures() -> dict[str, float]:
    out = dict(memory.rss_parts_mb())
    heap = memory.heap_stats()
    if heap is not None:
        out.update(heap_in_use=heap.in_use_mb, heap_free=heap.free_mb, heap_mmapped=heap.mmapped_mb)
    py = memory.pymalloc_stats()
    if py is not None:
        out.update(pymalloc_arenas=float(py.arenas), pymalloc_in_use=py.allocated_mb)
    return out


def run(role_name: str, steps: int, every: int, episode_every: int, log: logging.Logger) -> list[dict]:
    layout = load_layout()
    run_id = f"rolemem{os.getpid()}"
    blocks = {n: Block.create(spec, run_id) for n, spec in layout.blocks.items()}
    try:
        cfg = load_run_config(None)
        rc = next(r for r in cfg.roles if r.name == role_name)
        cls = resolve_role_class(rc.kind)
        params = from_dict(cls.Params, rc.params, source=f"roles.{role_name}.params")
        index = [r.name for r in cfg.roles].index(role_name)
        # realtime, so that frame times come from capture_ns (0.1 s apart) and not from the clock
        ctx = RoleContext(run_id, rc, index, layout, "realtime", log)
        role = cls(ctx, params)
        loop = RoleLoop(role)
        loop._attach()  # the loop's own plumbing: this process plays its supervisor and its peers
        role.setup()
        sim = SyntheticSim(blocks, episode_every)
        readers = role.readers
        base_ns = 1_000_000_000
        samples = []
        for k in tqdm(range(steps), desc=f"{role_name} steps", unit="step"):
            sim.publish(k, base_ns)
            # every input as it is (a realtime age check would refuse made-up capture times)
            loop._run_step({n: readers[n].read() for n in role.wiring.inputs})
            if k % every == 0 or k == steps - 1:
                gc.collect()
                samples.append({"step": k, "model_runs": getattr(role, "model_runs", 0), **figures()})
        role.teardown()
        loop._close()
        return samples
    finally:
        for b in blocks.values():
            b.close()
            b.unlink()


def render(role_name: str, samples: list[dict], warmup_steps: int) -> str:
    cols = [
        c
        for c in ("VmRSS", "RssAnon", "RssFile", "heap_in_use", "heap_free", "pymalloc_arenas")
        if c in samples[0]
    ]
    lines = [f"{'STEP':>7}{'RUNS':>7}" + "".join(f"{c:>16}" for c in cols)]
    for s in samples:
        lines.append(f"{s['step']:>7}{s['model_runs']:>7}" + "".join(f"{s[c]:>16.1f}" for c in cols))
    fit = [s for s in samples if s["step"] >= warmup_steps]
    if len(fit) >= 3:
        t = np.array([s["step"] for s in fit], np.float64)
        anon = np.array([s["RssAnon"] for s in fit])
        per_step = theil_sen(t, anon) * 2**20
        span = fit[-1]["step"] - fit[0]["step"]
        lines.append(
            f"{role_name}: anonymous memory {anon[0]:.1f} -> {anon[-1]:.1f} MB over {span} steps after "
            f"step {fit[0]['step']}: {per_step:+.1f} B per step (Theil-Sen)"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = HelpParser(prog="python -m avsn.benchmarks.role_memory", description=__doc__.split("\n\n")[0])
    p.add_argument("--role", choices=ROLES, default="attention_inference")
    p.add_argument("--steps", type=int, default=4000, help="frames to step the role on")
    p.add_argument("--every", type=int, default=250, help="steps between samples")
    p.add_argument("--warmup-steps", type=int, default=500, help="samples before this are not fitted")
    p.add_argument("--episode-every", type=int, default=600, help="frames per episode (0: one episode)")
    args = p.parse_args(argv)
    if args.steps < 1 or args.every < 1:
        p.error("--steps and --every must be >= 1")
    logging.basicConfig(level=logging.WARNING)
    samples = run(
        args.role, args.steps, args.every, args.episode_every, logging.getLogger(f"avsn.role.{args.role}")
    )
    print(render(args.role, samples, args.warmup_steps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
