"""The web role: renders the pipeline's blocks into one JSON update per step, for the page.

Rate-driven (``rate_hz``, 10 by default), it reads the latest snapshot of each block it knows
(through :mod:`avsn.record.blocks_io`, read-only; a reader never slows a writer) and, only while a
browser is connected, draws the pictures (:mod:`avsn.web.render`) and hands the update to the
server thread (:mod:`avsn.web.server`). Pedestrian paths are kept for ``trail_s`` seconds either
way. The reward terms are the paper's equation (5) (avsn.sim.reward with its default constants),
recomputed from robot_state, world_truth and r1_action: a view, not the sim's own bookkeeping.

Run config entry (what ``avsn-supervisor start --web 127.0.0.1:8080`` adds)::

    - {name: web, kind: avsn.web.role:WebRole, rate_hz: 10, params: {host: 127.0.0.1, port: 8080}}
"""

from __future__ import annotations

import base64
import collections
import dataclasses
import json
import time

import numpy as np

from avsn.record.blocks_io import BlockError, Captured, Poller, attach
from avsn.runtime import manifest as mf
from avsn.runtime.role import Role
from avsn.runtime.status_view import StatusView
from avsn.sim.reward import compute_reward

from . import render
from .server import WebServer

VIEW_BLOCKS = ("fisheye_frame", "camera_raw", "robot_state", "lidar_scan", "world_truth",
               "attention_heatmap", "r1_observation", "r1_action")  # fmt: skip


class WebRoleError(ValueError):
    """The web role's parameters are wrong."""


class WebRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        host: str = "127.0.0.1"  # loopback only unless asked: the page shows the whole run
        port: int = 8080
        jpeg_quality: int = 75
        fisheye_px: int = 320  # the fisheye is shown at this size
        trail_s: float = 10.0  # pedestrian paths this long

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        if not 0 < params.port < 65536:
            raise WebRoleError(f"web: port must be in 1..65535, got {params.port}")
        if not 1 <= params.jpeg_quality <= 100:
            raise WebRoleError(f"web: jpeg_quality must be in 1..100, got {params.jpeg_quality}")
        self.view_blocks = [b for b in VIEW_BLOCKS if b in ctx.layout.blocks]
        if "fisheye_frame" in self.view_blocks and "camera_raw" in self.view_blocks:
            self.view_blocks.remove("camera_raw")  # the same picture: copy one 3 MB block, not two
        self.pollers: dict[str, Poller] = {}
        self.snaps: dict[str, Captured] = {}  # the newest valid snapshot of each block
        self._images: dict[str, tuple[int, str]] = {}  # image key -> (source seq, base64 JPEG)
        self.trails: dict[int, collections.deque] = {}
        self._prev_goal_dist: float | None = None
        self._goals_reached: int | None = None
        self._last_reward: dict | None = None
        self.updates = 0

    def setup(self) -> None:
        for b in self.view_blocks:
            self.pollers[b] = Poller(attach(self.ctx.layout.blocks[b], self.ctx.run_id))
        roles = mf.read_manifest(self.ctx.run_id)["roles"]
        self.status = StatusView(self.ctx.run_id, self.ctx.layout, roles)
        self.server = WebServer(self.params.host, self.params.port)
        self.server.start()
        self.log.info("web view on http://%s:%d/", self.params.host, self.params.port)

    def _latest(self) -> tuple[dict[str, Captured], set[str]]:
        """The newest valid snapshot of each block, and which blocks had a new one (only those
        are copied out: a block that did not change costs one counter load)."""
        new = set()
        for name, p in self.pollers.items():
            try:
                snap = p.poll()
            except BlockError:
                snap = None
            if snap is not None and snap.valid:
                self.snaps[name] = snap
                new.add(name)
        return self.snaps, new

    def _update_trails(self, truth: Captured | None) -> None:
        if truth is None:
            return
        keep = max(2, int(self.params.trail_s * self.ctx.config.rate_hz))
        n = int(truth.fields["ped_count"])
        for k in range(n):
            self.trails.setdefault(k, collections.deque(maxlen=keep)).append(truth.fields["ped_xy"][k].copy())
        for k in [k for k in self.trails if k >= n]:
            del self.trails[k]

    def _reward(self, s: dict[str, Captured]) -> dict[str, float] | None:
        state, truth, action = s.get("robot_state"), s.get("world_truth"), s.get("r1_action")
        if state is None or truth is None:
            return None
        dist_m, heading = (float(v) for v in state.fields["target"])
        lin, ang = (float(v) for v in state.fields["velocities"])
        prev = self._prev_goal_dist if self._prev_goal_dist is not None else dist_m
        reached = int(truth.fields["goals_reached"])
        n = int(truth.fields["ped_count"])
        terms = compute_reward(
            prev, dist_m, heading, lin, ang, [float(d) for d in truth.fields["closest_dist_m"][:n]],
            panned=action is not None and int(action.fields["pan"]) != 0,
            goal_reached=self._goals_reached is not None and reached > self._goals_reached,
        )  # fmt: skip
        self._prev_goal_dist, self._goals_reached = dist_m, reached
        self._last_reward = terms.as_dict()
        return self._last_reward

    def step(self, inputs) -> None:
        s, new = self._latest()
        if "world_truth" in new:
            self._update_trails(s.get("world_truth"))
        reward = self._reward(s) if new & {"robot_state", "world_truth"} else self._last_reward
        if not self.server.clients:
            return  # nobody watching: draw nothing
        self.server.publish(json.dumps(self.payload(s, reward)))
        self.updates += 1

    def payload(self, s: dict[str, Captured], reward: dict | None) -> dict:
        q = self.params.jpeg_quality
        images: dict[str, str] = {}

        def put(key: str, source: tuple[int, ...], draw) -> None:
            """Encode ``draw()`` unless its sources (snapshot numbers) are the ones already shown."""
            cached = self._images.get(key)
            if cached is None or cached[0] != source:
                cached = (source, base64.b64encode(render.jpeg(draw(), q)).decode("ascii"))
                self._images[key] = cached
            images[key] = cached[1]

        action, obs = s.get("r1_action"), s.get("r1_observation")
        selected = int(action.fields["vis_window"]) if action is not None else (
            int(obs.fields["vis_window"]) if obs is not None else 2)  # fmt: skip
        frame = s.get("fisheye_frame") or s.get("camera_raw")
        if frame is not None:
            rgb, key = frame.fields["rgb"], (frame.seq, selected)
            put("fisheye", key, lambda: render.fisheye_with_windows(rgb, selected, self.params.fisheye_px))
            put("window", key, lambda: render.selected_window(rgb, selected))
        if obs is not None:
            for c in range(3):
                put(f"fused{c}", (obs.seq,), lambda c=c: render.channel(obs.fields["fused_image"], c))
        if "attention_heatmap" in s:
            heat = s["attention_heatmap"]
            put("heatmap", (heat.seq,), lambda: render.heatmap(heat.fields["heatmap"]))
        state, truth, lidar = s.get("robot_state"), s.get("world_truth"), s.get("lidar_scan")
        peds = np.zeros((0, 2)) if truth is None else truth.fields["ped_xy"][: int(truth.fields["ped_count"])]

        def draw_map() -> np.ndarray:
            return render.top_down_map(
                None if state is None else state.fields["pose"],
                None if state is None else state.fields["goal_xy"],
                peds,
                [np.array(t) for t in self.trails.values()],
                None if lidar is None else lidar.fields["ranges_m"],
            )

        put("map", tuple(0 if x is None else x.seq for x in (state, truth, lidar)), draw_map)
        meta = {b: {"frame_id": v.frame_id, "age_ms": (time.monotonic_ns() - v.capture_ns) * 1e-6}
                for b, v in s.items()}  # fmt: skip
        return {
            "update": self.updates,
            "run_id": self.ctx.run_id,
            "clock": self.ctx.clock,
            "selected_window": selected,
            "images": images,
            "reward": reward,
            "status": self.status.render(),
            "blocks": meta,
        }

    def teardown(self) -> None:
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()
        if getattr(self, "status", None) is not None:
            self.status.close()
        for p in self.pollers.values():
            p.close()
