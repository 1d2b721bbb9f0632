"""The ``attention_inference`` runtime role (docs/architecture.md "Data flow", paper 3.3.3-3.4).

Triggered by every ``fisheye_frame``: it rectifies the center window (always the center: the
model needs one consistent view over time), detects persons there and pushes the frame into the
:class:`~avsn.perception.attention.heat_source.AttentionHeat` history, the very code the
environment's ``heat="attention"`` runs. Frame times are ``capture_ns`` in ``realtime`` (so the
history is chosen by time even when frames come irregularly or some are missed) and the frame
clock ``frame_id * frame_period_s`` in ``lockstep`` (the sim's time step, which wall-clock stamps
do not follow there).

The model runs at its own rate (``model_period_s``, 0.2 s = 5 Hz by default) once the history
covers all five offsets; each run writes ``attention_heatmap`` stamped with the ``capture_ns``
and ``frame_id`` of its newest input frame. Until the history is full (and after a gap longer
than the tolerance) the role writes ``valid = 0`` instead. In ``lockstep`` the model runs on
every frame and every frame is answered, so that ``fusion`` can wait for the heatmap of its own
frame and a lockstep run is reproducible (the environment with ``heat_period_s=0`` gives the same
bytes). A new episode of the sim (``world_truth.episode`` changes, when that block exists)
restarts the history, as in the environment.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from avsn import camera_model as cm
from avsn.runtime.params_check import check_file, check_name
from avsn.runtime.role import Role
from avsn.runtime.wiring import Wiring

from ..detectors import available_detectors, make_detector, resolve_detector_name
from ..heat import load_attention_predictor
from ..lut_bank import LutBank
from ..pipeline import rectified_view
from .heat_source import AttentionHeat


class AttentionInferenceRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        detector: str = "auto"  # the center view's person masks: auto (sim with a mask, else learned) | any
        detector_params: dict[str, Any] = dataclasses.field(default_factory=dict)
        weights: str | None = None  # attention checkpoint (None: the shipped CPU-preset weights)
        model_period_s: float = 0.2  # realtime: the model's period (an absolute schedule)
        frame_period_s: float = 0.1  # lockstep: time between two frames (the sim's control period)
        tolerance_s: float = 0.075  # how far a picked frame may be from its offset's target time
        lut_cache_dir: str | None = None
        seed: int = 0  # detector noise seed
        threads: int = 1  # torch threads for the model (the other roles need the other cores)

    @classmethod
    def validate_params(cls, params: Params) -> None:
        check_name("detector", params.detector, [*available_detectors(), "auto"], "detector")
        check_file("weights", params.weights, "attention weights")

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        if params.model_period_s < 0 or params.frame_period_s <= 0 or params.tolerance_s <= 0:
            raise ValueError(
                "attention_inference: model_period_s must be >= 0, frame_period_s and tolerance_s > 0"
            )
        self.lockstep = ctx.clock == "lockstep"
        inputs, latest = ["fisheye_frame"], []
        if "world_truth" in ctx.layout.blocks:  # optional: only to see a new episode of the sim
            inputs.append("world_truth")
            if not self.lockstep:
                latest.append("world_truth")
        self.wiring = Wiring(
            inputs=inputs,
            required=["fisheye_frame"],
            trigger="fisheye_frame",
            latest=latest,
            outputs=["attention_heatmap"],
        )
        self._heat: dict[str, Any] = {}
        self._episode: int | None = None
        self.model_runs = 0
        self.not_full = 0  # model runs skipped: the history lacked a frame near some offset
        self._log_at: float | None = None

    def setup(self) -> None:
        self.bank = LutBank(cache_dir=self.params.lut_cache_dir)
        self.predictor = load_attention_predictor(self.params.weights)  # fail at setup, not mid-run
        import torch

        torch.set_num_threads(max(1, int(self.params.threads)))
        # the detector the frames will most likely need (sim frames carry a person mask), now
        self._heat_for(resolve_detector_name(self.params.detector, "camera_raw" in self.ctx.layout.blocks))
        self.log.info(
            "attention model loaded; detector %s; LUT bank %s", self.params.detector, self.bank.path
        )

    def _heat_for(self, detector_name: str) -> AttentionHeat:
        """One heat source per detector actually used (``auto`` picks per frame)."""
        if detector_name not in self._heat:
            p = self.params
            det = make_detector(detector_name, **(p.detector_params if p.detector != "auto" else {}))
            period = 0.0 if self.lockstep else p.model_period_s
            heat = AttentionHeat(self.predictor, det, period_s=period, tolerance_s=p.tolerance_s)
            heat.reset(p.seed)
            self._heat[detector_name] = heat
        return self._heat[detector_name]

    def step(self, inputs) -> None:
        frame = inputs["fisheye_frame"]
        d = frame.data
        has_ids = bool(d["has_person_id"])
        heat = self._heat_for(resolve_detector_name(self.params.detector, has_ids))
        truth = inputs.get("world_truth")
        if truth and truth.valid:
            episode = int(truth.data["episode"])
            if episode != self._episode:
                heat.reset(self.params.seed)
                self._episode = episode
        time_s = frame.frame_id * self.params.frame_period_s if self.lockstep else frame.capture_ns * 1e-9
        view = rectified_view(
            self.bank, d["rgb"], None, d["person_id"] if has_ids else None, cm.CENTER_WINDOW
        )
        ran = heat.update(time_s, view, tag=(frame.capture_ns, frame.frame_id))
        if ran:
            self.model_runs += 1
            capture_ns, frame_id = heat.pick.tags[-1]
            fields = {"heatmap": heat.heatmap96, "density": heat.density.astype(np.float32)}
            self.write("attention_heatmap", fields, capture_ns=capture_ns, frame_id=frame_id)
        elif self.lockstep or heat.due(time_s):
            # no heatmap for this frame: the history is not full (or has a gap)
            self.not_full += 1
            self.write(
                "attention_heatmap", None, valid=False, capture_ns=frame.capture_ns, frame_id=frame.frame_id
            )
        if self._log_at is None or time_s - self._log_at >= 10.0:
            self.log.info(
                "model runs %d, skipped for an incomplete history %d", self.model_runs, self.not_full
            )
            self._log_at = time_s
