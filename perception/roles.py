"""The ``frame_acquisition`` and ``fusion`` runtime roles (docs/architecture.md "Data flow", paper 3.3.3).

Thin adapters: the per-frame work is :mod:`avsn.perception.pipeline`, the very functions the
gymnasium environment calls, so in lockstep both give byte-identical observations.

``frame_acquisition`` publishes ``fisheye_frame`` from one source:
- ``sim``: triggered by each ``camera_raw`` frame of the sim role; it carries the frame's
  ``capture_ns`` (the render time) and ``frame_id``, so the lockstep chain stays one frame;
- ``video``: a video file (looped unless ``loop: false``), at the role's ``rate_hz``;
- ``camera``: a cv2 camera index, at the role's ``rate_hz``.
Video and camera frames are stamped with CLOCK_MONOTONIC right after the grab and numbered by the
loop's frame counter; they have no depth and no person mask (``has_depth``/``has_person_id`` 0).

``fusion`` is triggered by ``fisheye_frame``. It rectifies the window named by the latest
``r1_action`` (the center window until rl has answered; the last known one while r1_action is
stale), detects, takes depth, fuses, adds the heat vector of ``attention_heatmap`` when that is
fresh (zeros otherwise) and the proprioception of ``robot_state``, and writes ``r1_observation``
with ``inputs_fresh`` saying which inputs were fresh (bits: 0 fisheye_frame, 1 robot_state,
2 attention_heatmap, 3 r1_action). Blocks whose writer is not in the run (a video run has no
``robot_state``) are simply not read. ``detector: auto`` uses ``sim`` on frames with a person
mask and ``learned`` (the detector trained on our renders) otherwise; ``depth: auto`` uses
``sim`` where there is depth, else ``none``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from avsn import camera_model as cm
from avsn.runtime.params_check import check_file, check_name
from avsn.runtime.role import Role
from avsn.runtime.wiring import Wiring

from .depth import available_depth_sources
from .detectors import available_detectors, resolve_detector_name
from .fusion import FusionConfig
from .lut_bank import LutBank
from .pipeline import Perception, rectified_view
from .sources import CameraSource, VideoSource

SOURCE_SIM, SOURCE_VIDEO, SOURCE_CAMERA = 0, 1, 2
FRESH_FRAME, FRESH_ROBOT_STATE, FRESH_HEATMAP, FRESH_ACTION = 1, 2, 4, 8


class PerceptionRoleError(ValueError):
    """A perception role's parameters do not fit the run."""


class FrameAcquisitionRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        source: str = "sim"  # sim | video | camera
        path: str | None = None  # video file (source: video)
        camera_index: int = 0  # cv2 camera (source: camera)
        loop: bool = True  # video: start over at the end

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        if params.source not in ("sim", "video", "camera"):
            raise PerceptionRoleError(
                f"frame_acquisition: source must be sim, video or camera, got {params.source!r}"
            )
        if params.source == "video" and not params.path:
            raise PerceptionRoleError("frame_acquisition: source 'video' needs a path")
        self.wiring = Wiring(outputs=["fisheye_frame"])
        if params.source == "sim":
            if "camera_raw" not in ctx.layout.blocks:
                raise PerceptionRoleError("frame_acquisition: source 'sim' needs the sim role (camera_raw)")
            self.wiring = Wiring(
                inputs=["camera_raw"],
                required=["camera_raw"],
                trigger="camera_raw",
                outputs=["fisheye_frame"],
            )
        self.source = None
        n = cm.FISHEYE_SIZE_PX
        self._no_depth = np.zeros((n, n), np.float32)
        self._no_ids = np.zeros((n, n), np.uint8)

    def setup(self) -> None:
        p = self.params
        if p.source == "video":
            self.source = VideoSource(p.path, loop=p.loop)
        elif p.source == "camera":
            self.source = CameraSource(p.camera_index)
        self.log.info("frame source: %s", p.source if p.source != "video" else p.path)

    def step(self, inputs) -> None:
        if self.params.source == "sim":
            s = inputs["camera_raw"]
            d = s.data
            fields = {
                "rgb": d["rgb"],
                "depth_m": d["depth_m"],
                "person_id": d["person_id"],
                "has_depth": np.bool_(True),
                "has_person_id": np.bool_(True),
                "source_kind": np.int32(SOURCE_SIM),
                "source_index": np.int64(s.frame_id),
            }
            self.write("fisheye_frame", fields, capture_ns=s.capture_ns, frame_id=s.frame_id)
            return
        rgb = self.source.read()
        capture_ns = time.monotonic_ns()
        if rgb is None:  # a finished video: say so instead of repeating the last frame
            self.write("fisheye_frame", None, valid=False, capture_ns=capture_ns, frame_id=self.frame_id)
            return
        fields = {
            "rgb": rgb,
            "depth_m": self._no_depth,
            "person_id": self._no_ids,
            "has_depth": np.bool_(False),
            "has_person_id": np.bool_(False),
            "source_kind": np.int32(self.source.kind),
            "source_index": np.int64(self.source.index),
        }
        self.write("fisheye_frame", fields, capture_ns=capture_ns, frame_id=self.frame_id)

    def teardown(self) -> None:
        if self.source is not None:
            self.source.close()


class FusionRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        detector: str = (
            "auto"  # auto | sim | learned | hog | onnx-yolo (auto: sim with a person mask, else learned)
        )
        depth: str = "auto"  # auto | sim | onnx | none (auto: sim with depth, else none)
        detector_params: dict[str, Any] = dataclasses.field(default_factory=dict)
        depth_params: dict[str, Any] = dataclasses.field(default_factory=dict)
        stats: str | None = None  # fusion statistics YAML (None: the packaged one)
        lut_cache_dir: str | None = None
        seed: int = 0  # detector noise seed (use the sim's seed to match the environment)

    @classmethod
    def validate_params(cls, params: Params) -> None:
        check_name("detector", params.detector, [*available_detectors(), "auto"], "detector")
        check_name("depth", params.depth, [*available_depth_sources(), "auto"], "depth source")
        check_file("stats", params.stats, "fusion statistics")
        for key in ("model", "weights"):
            check_file(f"detector_params.{key}", params.detector_params.get(key), f"detector {key}")
        check_file("depth_params.model", params.depth_params.get("model"), "depth model")

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        blocks = ctx.layout.blocks
        inputs, latest = ["fisheye_frame"], []
        self.has_state = "robot_state" in blocks
        if self.has_state:
            inputs.append("robot_state")
        if "r1_action" in blocks:  # feedback from downstream: never waited for
            inputs.append("r1_action")
            latest.append("r1_action")
        if "attention_heatmap" in blocks:
            inputs.append("attention_heatmap")
            # in lockstep the heatmap of the same frame is waited for (attention_inference answers
            # every frame there), so a lockstep run is reproducible; in realtime it is the latest
            if ctx.clock != "lockstep":
                latest.append("attention_heatmap")
        self.wiring = Wiring(
            inputs=inputs,
            required=["fisheye_frame"],
            trigger="fisheye_frame",
            latest=latest,
            outputs=["r1_observation"],
        )
        self.window = cm.CENTER_WINDOW
        self._perception: dict[tuple[str, str], Perception] = {}

    def setup(self) -> None:
        self.bank = LutBank(cache_dir=self.params.lut_cache_dir)
        self.fusion_config = FusionConfig(stats=self.params.stats)
        # build the perception the frames will most likely need now, not in the first step (loading
        # a learned detector takes longer than a heartbeat): sim frames carry a mask and depth
        sim_frames = "camera_raw" in self.ctx.layout.blocks
        self._perception_for(has_ids=sim_frames, has_depth=sim_frames)
        self.log.info(
            "LUT bank %s; detector %s, depth %s", self.bank.path, self.params.detector, self.params.depth
        )

    def _perception_for(self, has_ids: bool, has_depth: bool) -> Perception:
        p = self.params
        det = resolve_detector_name(p.detector, has_ids)
        depth = p.depth if p.depth != "auto" else ("sim" if has_depth else "none")
        key = (det, depth)
        if key not in self._perception:
            det_params = p.detector_params if p.detector != "auto" else {}  # params name one detector
            perception = Perception(det, depth, self.fusion_config, det_params, p.depth_params)
            perception.reset(p.seed)
            self._perception[key] = perception
        return self._perception[key]

    def step(self, inputs) -> None:
        frame = inputs["fisheye_frame"]
        fresh = FRESH_FRAME
        action = inputs.get("r1_action")
        if action and action.valid:
            self.window = min(max(int(action.data["vis_window"]), 0), len(cm.WINDOW_YAWS_DEG) - 1)
            fresh |= FRESH_ACTION
        heat = inputs.get("attention_heatmap")
        heatmap = None
        if heat and heat.valid:
            age_s = (time.monotonic_ns() - heat.capture_ns) * 1e-9
            if (
                self.ctx.clock == "lockstep"
                or age_s <= self.ctx.layout.blocks["attention_heatmap"].max_age_ms * 1e-3
            ):
                heatmap = heat.data["heatmap"]
                fresh |= FRESH_HEATMAP
        d = frame.data
        has_ids, has_depth = bool(d["has_person_id"]), bool(d["has_depth"])
        view = rectified_view(
            self.bank,
            d["rgb"],
            d["depth_m"] if has_depth else None,
            d["person_id"] if has_ids else None,
            self.window,
        )
        percept = self._perception_for(has_ids, has_depth).perceive(view, self.window, heatmap)
        state = inputs.get("robot_state")
        if state and state.valid:
            imu, target, vel = state.data["imu"], state.data["target"], state.data["velocities"]
            fresh |= FRESH_ROBOT_STATE
        else:
            imu, target, vel = np.zeros(3, np.float32), np.zeros(2, np.float32), np.zeros(2, np.float32)
        fields = {
            "fused_image": percept.fused_image,
            "heat_vector": percept.heat_vector,
            "vis_window": np.int32(self.window),
            "imu": np.asarray(imu, np.float32),
            "target": np.asarray(target, np.float32),
            "velocities": np.asarray(vel, np.float32),
            "inputs_fresh": np.uint8(fresh),
        }
        self.write("r1_observation", fields, capture_ns=frame.capture_ns, frame_id=frame.frame_id)

    def on_unusable_inputs(self, inputs, missing) -> None:
        # no usable frame (a finished video, a stalled camera): say "no meaningful observation"
        frame = inputs.get("fisheye_frame")
        out = self.writers["r1_observation"]
        last = out.latest_meta().frame_id if out.publish_count else 0
        self.write("r1_observation", None, valid=False, frame_id=frame.frame_id if frame else last)
