"""Recording the attention dataset from the simulator (paper 3.1; issue 7, item 1).

Per episode: a fresh :class:`~avsn.sim.simulator.Simulator` in one world, reset with the
episode's seed (which also generates the layout), moved to a vantage point before its first
frame, driven by :class:`WatchPolicy` at 10 Hz, one
frame per control step. Each frame: the 160 px center window rendered directly (fast path), the
``sim`` detector on it (boxes from the renderer's person mask), then exactly the code the runtime
uses: ``frames.model_frame`` (rgb to 320 px) and ``frames.box_mask`` (boxes to a 320 px mask);
boxes scaled to 320 px go through the tracker and into the occupancy heatmap.

The plan interleaves worlds (episode k of every world before episode k + 1 of any), so a
partial dataset already covers all worlds; the last ``val_episodes`` episodes of each world are
the validation split. Episode seeds are ``1000 * seed + 100 * world index + k``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable

import numpy as np

from avsn import camera_model as cm
from avsn.envs.watch_policy import WatchPolicy, place_at_vantage
from avsn.perception.attention.dataset import RATE_HZ, DatasetError, EpisodePlan
from avsn.perception.attention.dataset_writer import DatasetWriter
from avsn.perception.attention.frames import MODEL_FRAME_PX, box_mask, model_frame
from avsn.perception.attention.targets import TARGET_FORMS, occupancy_heatmap
from avsn.perception.attention.tracker import CentroidTracker
from avsn.perception.detectors import make_detector
from avsn.perception.view import WindowView
from avsn.sim.config import SimConfig
from avsn.sim.simulator import Simulator

log = logging.getLogger(__name__)

WINDOW_PX = cm.WINDOW_SIZE_PX  # 160
WORLDS = ("inspection", "island", "construction")


@dataclasses.dataclass(frozen=True)
class GenerationSettings:
    worlds: tuple[str, ...] = WORLDS
    episodes_per_world: int = 4
    seconds_per_episode: float = 100.0
    seed: int = 0
    target: str = "ellipse"
    sigma_px: float = 16.0
    val_episodes_per_world: int = 1
    detector: str = "sim"

    def __post_init__(self):
        if not self.worlds:
            raise DatasetError("at least one world is needed")
        if self.target not in TARGET_FORMS:
            raise DatasetError(f"target must be one of {TARGET_FORMS}, got {self.target!r}")
        if not 1 <= self.val_episodes_per_world < self.episodes_per_world:
            raise DatasetError(
                f"episodes_per_world ({self.episodes_per_world}) must exceed val_episodes_per_world "
                f"({self.val_episodes_per_world}) >= 1, so both splits get whole episodes of every world"
            )
        if self.frames_per_episode < 41:
            raise DatasetError(
                f"seconds_per_episode ({self.seconds_per_episode}) gives {self.frames_per_episode} frames; "
                "a sample needs 41 consecutive frames (2.0 s past, 2.0 s ahead at 10 Hz)"
            )

    @property
    def frames_per_episode(self) -> int:
        return round(self.seconds_per_episode * RATE_HZ)

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["worlds"] = list(self.worlds)
        return d


def make_plan(settings: GenerationSettings) -> list[EpisodePlan]:
    plan = []
    for k in range(settings.episodes_per_world):
        for w, world in enumerate(settings.worlds):
            split = "val" if k >= settings.episodes_per_world - settings.val_episodes_per_world else "train"
            seed = 1000 * settings.seed + 100 * w + k
            plan.append(EpisodePlan(len(plan), world, seed, split, settings.frames_per_episode))
    return plan


def _sim_config() -> SimConfig:
    cfg = SimConfig()
    # no goal-timeout respawn and no truncation inside an episode: frames must be continuous
    return dataclasses.replace(
        cfg, episode=dataclasses.replace(cfg.episode, goal_timeout_s=None, max_steps=None, control_hz=RATE_HZ)
    )


def record_episode(
    writer: DatasetWriter, settings: GenerationSettings, on_frame: Callable[[], None] | None = None
) -> dict:
    """Simulate and store the writer's next planned episode; returns its statistics."""
    plan = writer.next_episode
    detector = make_detector(settings.detector)
    detector.reset(plan.seed)
    tracker = CentroidTracker(first_id=writer.next_track_id)
    policy = WatchPolicy(plan.seed, control_hz=RATE_HZ)
    scale = MODEL_FRAME_PX / WINDOW_PX
    stats = {"frames": 0, "frames_with_person": 0, "boxes": 0}
    with Simulator(plan.world, config=_sim_config(), windows=(), window_size_px=WINDOW_PX) as sim:
        sim.reset(seed=plan.seed)
        stats["vantage"] = round(place_at_vantage(sim, policy.rng), 3)
        command = (0.0, 0.0)
        with writer.episode() as ep:
            for step in range(plan.num_frames):
                if step > 0:  # frame 0 is the state right after reset
                    sim.step(*command, windows=())
                win = sim.render_windows([cm.CENTER_WINDOW], size_px=WINDOW_PX)[cm.CENTER_WINDOW]
                dets = detector.detect(WindowView(win.rgb, win.depth_m, win.person_id))
                boxes_px = dets.boxes * np.float32(scale)
                ids = tracker.update(boxes_px)
                ep.add_frame(
                    model_frame(win.rgb),
                    box_mask(dets.boxes, WINDOW_PX),
                    occupancy_heatmap(boxes_px, settings.target, settings.sigma_px),
                    boxes_px,
                    ids,
                    dets.scores,
                )
                command = policy.act(sim, len(dets))
                stats["frames"] += 1
                stats["frames_with_person"] += int(len(dets) > 0)
                stats["boxes"] += len(dets)
                if on_frame is not None:
                    on_frame()
    stats["modes"] = dict(policy.mode_counts)
    return stats


def open_writer(root, settings: GenerationSettings, command: str = "") -> DatasetWriter:
    """Create the dataset at ``root`` or continue the one there; a directory holding a dataset of
    other settings is refused (DatasetError) and left as it is."""
    return DatasetWriter.open(
        root,
        make_plan(settings),
        settings.as_dict(),
        target=settings.target,
        sigma_px=settings.sigma_px,
        command=command,
    )


def generate(
    writer: DatasetWriter,
    settings: GenerationSettings,
    on_frame: Callable[[], None] | None = None,
    on_episode: Callable[[EpisodePlan, dict], None] | None = None,
) -> dict:
    """Record every planned episode still missing, then finalize; returns the manifest. A finished
    dataset is left exactly as it is."""
    if writer.manifest["complete"]:
        log.info("%s is already complete", writer.root)
        return writer.manifest
    if writer.episodes_done:
        log.info("continuing after %d of %d finished episodes", writer.episodes_done, len(writer.plan))
    while writer.next_episode is not None:
        ep = writer.next_episode
        stats = record_episode(writer, settings, on_frame)
        log.info("episode %d (%s, seed %d, %s): %s", ep.id, ep.world, ep.seed, ep.split, stats)
        if on_episode is not None:
            on_episode(ep, stats)
    return writer.finalize()
