"""Per-channel statistics of the fused image over a generated training set (paper 3.3.4).

``python -m avsn.envs.fusion_stats`` drives the fast-path environment of each world with uniformly
random actions (every window and speed), collects the raw channels (after the bilinear resize,
before standardization) and writes their mean and standard deviation, with the command line that
made them, to ``perception/fusion_stats.yaml`` (or ``--out``). Episodes use seeds 0, 1, 2, ...
so layouts vary (the layout follows the seed).
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

log = logging.getLogger("avsn.envs.fusion_stats")

IDENTITY = dict(mean=(0.0, 0.0, 0.0), std=(1.0, 1.0, 1.0))


class ChannelMoments:
    """Running per-channel sums in float64 (exact enough for millions of pixels)."""

    def __init__(self, channels: int = 3):
        self.n = 0
        self.s1 = np.zeros(channels, np.float64)
        self.s2 = np.zeros(channels, np.float64)

    def add(self, raw: np.ndarray) -> None:
        x = raw.reshape(-1, raw.shape[-1]).astype(np.float64)
        self.n += len(x)
        self.s1 += x.sum(0)
        self.s2 += (x * x).sum(0)

    def mean_std(self) -> tuple[np.ndarray, np.ndarray]:
        mean = self.s1 / self.n
        var = np.maximum(self.s2 / self.n - mean * mean, 0.0)
        return mean, np.sqrt(var)


def collect(
    worlds,
    frames_per_world: int,
    episode_steps: int,
    seed: int,
    camera: str = "fast",
    fast_window_px: int = 96,
    heat: str = "none",
) -> tuple[ChannelMoments, int]:
    import tempfile

    from avsn.envs.env import AVSNEnv
    from avsn.perception.fusion import FusionConfig

    # the raw channels do not depend on the statistics; identity ones let a first run bootstrap
    identity = Path(tempfile.mkdtemp(prefix="avsn_stats_")) / "identity.yaml"
    identity.write_text(yaml.safe_dump({k: list(v) for k, v in IDENTITY.items()}))

    moments = ChannelMoments()
    rng = np.random.default_rng(seed)
    total = 0
    with tqdm(total=frames_per_world * len(worlds), desc="fusion stats", unit="frame") as bar:
        for w_i, world in enumerate(worlds):
            env = AVSNEnv(
                world,
                camera=camera,
                fast_window_px=fast_window_px,
                heat=heat,
                fusion=FusionConfig(stats=str(identity)),
            )
            done, episode = 0, 0
            while done < frames_per_world:
                env.reset(seed=seed + 1000 * w_i + episode)
                episode += 1
                for _ in range(min(episode_steps, frames_per_world - done)):
                    env.step(int(rng.integers(0, env.action_space.n)))
                    moments.add(env.perception.last_raw)
                    done += 1
                    bar.update()
            env.close()
            total += done
    return moments, total


def main(argv: list[str] | None = None) -> int:
    from avsn.perception.fusion import packaged_stats_path

    p = argparse.ArgumentParser(prog="python -m avsn.envs.fusion_stats", description=__doc__.split("\n")[0])
    p.add_argument("--worlds", nargs="+", default=["inspection", "island", "construction"])
    p.add_argument("--frames", type=int, default=1500, help="frames per world")
    p.add_argument("--episode-steps", type=int, default=300, help="steps per episode (new seed after)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--camera", choices=["fast", "fisheye"], default="fast", help="camera path (default: fast)"
    )
    p.add_argument("--fast-window-px", type=int, default=96, help="fast path render size")
    p.add_argument(
        "--heat", choices=["none", "attention"], default="attention",
        help="heat source (default: attention, the full system's channel 1)",
    )  # fmt: skip
    p.add_argument("--out", type=Path, default=None, help="default: the packaged fusion_stats.yaml")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [stats] %(levelname)s %(message)s")
    t0 = time.time()
    moments, frames = collect(
        args.worlds, args.frames, args.episode_steps, args.seed, args.camera, args.fast_window_px, args.heat
    )
    mean, std = moments.mean_std()
    out = args.out or packaged_stats_path()
    argv_s = " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    doc = {
        "mean": [round(float(v), 6) for v in mean],
        "std": [round(float(v), 6) for v in std],
        "frames": int(frames),
        "command": f"python -m avsn.envs.fusion_stats {argv_s}".strip(),
        "made_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "notes": "raw channels (gray [-1,1] with boxes -1, edges [0,1] with borders, depth [-1,1]) after "
        f"the bilinear resize to 96 px; {args.camera} camera path, sim detector and depth, heat {args.heat}, "
        "random actions",
    }
    out.write_text(
        "# Per-channel statistics of the fused image (avsn.perception.fusion); made by the command below.\n"
        + yaml.safe_dump(doc, sort_keys=False)
    )
    log.info("%d frames in %.0f s: mean %s std %s -> %s", frames, time.time() - t0, mean, std, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
