"""The gymnasium environments ``avsn/Inspection-v0``, ``avsn/Island-v0``, ``avsn/Construction-v0``.

One process composes the simulator (:class:`avsn.sim.simulator.Simulator`) and the perception
(:mod:`avsn.perception.pipeline`) into the paper's observation (section 3.4): the fused 96x96x3
uint8 image of the selected window, the 192-D heat vector, the view token, IMU, target and
velocities. Actions are the Discrete(180) of :mod:`avsn.action_codec` (the one decoder):
speed x heading offset (turned into an angular rate by the codec's documented proportional
controller) x pan, the window moving by at most one step and staying in 0..4. Reward, goal
respawns, the 207 s goal timeout and the 6000-step truncation (``mode="train"``) are the
simulator's. The paper's task has no terminal state, so ``terminated`` is always False.

Camera paths:
- ``"fast"``: the simulator renders the selected window directly as a pinhole with the window's
  field of view at ``fast_window_px`` (96 by default: the observation's own size, the cheapest
  render; 160 gives the rectified window's exact intrinsics);
- ``"fisheye"``: the full 640 px fisheye is rendered and the selected window is rectified by the
  LUT bank, exactly as the runtime's ``fusion`` role does; in lockstep the multi-process pipeline
  and this path give byte-identical fused images for the same seed and actions.

``step_command(cmd)`` steps with a policy's :class:`~avsn.agent.policy.Command` (also policies
outside the 180-way space, e.g. Nav2). Velocities are rounded to float32 before the simulator
sees them, as they are when they cross the runtime's ``r1_action`` block, so both paths drive
the rover identically. ``info`` carries ``sensors`` (LiDAR, pose, goal, time: the policy's
sensor keys), ``reward_terms``, ``truth`` (ground truth for metrics), ``events`` and ``command``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avsn import action_codec as codec
from avsn import camera_model as cm
from avsn.command import Command
from avsn.config import load_yaml
from avsn.perception.detectors import make_detector
from avsn.perception.fusion import FUSED_SIZE_PX, HEAT_VECTOR_DIM, FusionConfig
from avsn.perception.heat import check_heat_source, make_attention_heat
from avsn.perception.lut_bank import LutBank
from avsn.perception.pipeline import Perception, observation, rectified_view
from avsn.perception.view import WindowView
from avsn.sim.config import CurriculumConfig, SimConfig, WorldConfig
from avsn.sim.layout import load_world
from avsn.sim.results import StepResult, step_info
from avsn.sim.simulator import Simulator

CameraPath = Literal["fast", "fisheye"]
WORLD_ENV_IDS = {"inspection": "avsn/Inspection-v0", "island": "avsn/Island-v0",
                 "construction": "avsn/Construction-v0"}  # fmt: skip


def observation_space() -> spaces.Dict:
    inf = np.float32(np.inf)
    pi = np.float32(math.pi)
    return spaces.Dict(
        {
            "fused_image": spaces.Box(0, 255, (FUSED_SIZE_PX, FUSED_SIZE_PX, 3), np.uint8),
            # column / row sums of a [0,1] heatmap of 96 x 96
            "heat_vector": spaces.Box(0.0, float(FUSED_SIZE_PX), (HEAT_VECTOR_DIM,), np.float32),
            "vis_window": spaces.Discrete(codec.NUM_WINDOWS),
            "imu": spaces.Box(-pi, pi, (3,), np.float32),
            "target": spaces.Box(np.array([0.0, -pi], np.float32), np.array([inf, pi], np.float32)),
            "velocities": spaces.Box(-inf, inf, (2,), np.float32),
        }
    )


def _world(
    world: str | WorldConfig,
    density_scale: float | None,
    num_pedestrians: int | None,
    goal_max_distance_m: float | None = None,
) -> WorldConfig:
    cfg = world if isinstance(world, WorldConfig) else load_world(world)
    if density_scale is None and num_pedestrians is None and goal_max_distance_m is None:
        return cfg
    cur = cfg.curriculum
    cur = CurriculumConfig(
        density_scale=cur.density_scale if density_scale is None else float(density_scale),
        pedestrians=cur.pedestrians if num_pedestrians is None else int(num_pedestrians),
        goal_max_distance_m=(
            cur.goal_max_distance_m if goal_max_distance_m is None else float(goal_max_distance_m)
        ),
    )
    return dataclasses.replace(cfg, curriculum=cur)


def _sim_config(sim_config: SimConfig | str | None, mode: str, social_reward: bool = True) -> SimConfig:
    if mode not in ("train", "eval"):
        raise ValueError(f"mode must be 'train' or 'eval', got {mode!r}")
    cfg = load_yaml(SimConfig, sim_config) if isinstance(sim_config, str) else sim_config or SimConfig()
    cfg = dataclasses.replace(cfg, episode=dataclasses.replace(cfg.episode, mode=mode))
    if not social_reward:  # the No Social Nav ablation: the proxemic term of eq. (6) is zero
        zero = tuple(0.0 for _ in cfg.reward.proxemic_penalties)
        cfg = dataclasses.replace(cfg, reward=dataclasses.replace(cfg.reward, proxemic_penalties=zero))
    return cfg


class AVSNEnv(gym.Env):
    """See the module docstring. ``world``: inspection | island | construction | a YAML path."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        world: str | WorldConfig = "inspection",
        *,
        camera: CameraPath = "fast",
        detector: str = "sim",
        depth: str = "sim",
        heat: str = "none",
        fixed_gaze: bool = False,
        density_scale: float | None = None,
        num_pedestrians: int | None = None,
        goal_max_distance_m: float | None = None,
        mode: str = "train",
        world_seed: int | None = None,
        sim_config: SimConfig | str | None = None,
        fast_window_px: int = FUSED_SIZE_PX,
        detector_params: dict[str, Any] | None = None,
        depth_params: dict[str, Any] | None = None,
        fusion: FusionConfig | None = None,
        lut_cache_dir: str | None = None,
        render_mode: str | None = None,
        heat_weights: str | None = None,
        heat_period_s: float = 0.2,
        social_reward: bool = True,
    ):
        if camera not in ("fast", "fisheye"):
            raise ValueError(f"camera must be 'fast' or 'fisheye', got {camera!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.heat = check_heat_source(heat)
        self.camera = camera
        self.fixed_gaze = bool(fixed_gaze)
        self.render_mode = render_mode
        self.perception = Perception(detector, depth, fusion, detector_params, depth_params)
        # the center-view attention has a detector of its own: its noise must not shift the
        # selected view's (same seed, same boxes with heat on or off)
        self.attention = (
            make_attention_heat(
                make_detector(detector, **(detector_params or {})), heat_weights, heat_period_s
            )
            if self.heat == "attention"
            else None
        )
        self.bank = LutBank(cache_dir=lut_cache_dir) if camera == "fisheye" else None
        fisheye = camera == "fisheye"
        self.sim = Simulator(
            _world(world, density_scale, num_pedestrians, goal_max_distance_m),
            _sim_config(sim_config, mode, social_reward),
            world_seed=world_seed,
            windows=() if fisheye else (cm.CENTER_WINDOW,),
            fisheye=fisheye,
            window_size_px=fast_window_px,
        )
        self.observation_space = observation_space()
        self.action_space = spaces.Discrete(codec.NUM_ACTIONS)
        self.vis_window = codec.CENTER_WINDOW
        self.episode_seed: int | None = None
        self._episode_base = 0
        self._last_view: WindowView | None = None
        self._heat_episode: int | None = None
        self.last_percept = None

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        explicit_seed = seed is not None
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        self.episode_seed = int(seed)
        self.vis_window = codec.CENTER_WINDOW
        self.perception.reset(self.episode_seed)
        self._heat_episode = None  # the attention history restarts with the first frame
        result = self.sim.reset(self.episode_seed)
        if explicit_seed:  # truth["episode"] counts from the last seeded reset (same seed, same info)
            self._episode_base = result.truth.episode
        command = {"linear_mps": 0.0, "angular_radps": 0.0, "vis_window": self.vis_window, "pan": 0,
                   "action_index": -1}  # fmt: skip
        obs = self._observe(result)
        return obs, self._info(result, command)

    def step(self, action):
        if not self.action_space.contains(action):
            raise codec.ActionError(f"action {action!r} is not in Discrete({codec.NUM_ACTIONS})")
        if self.fixed_gaze:  # the Attention-only ablation: the pan branch is ignored
            action = codec.hold_pan(int(action))
        return self.step_command(Command.from_action(int(action), self.vis_window))

    def step_command(self, cmd: Command):
        """One control step under a policy's command; returns (obs, reward, terminated, truncated, info)."""
        if self.episode_seed is None:
            raise RuntimeError("call reset() before step()")
        window, pan = int(cmd.vis_window), int(cmd.pan)
        if not 0 <= window < codec.NUM_WINDOWS:
            raise codec.ActionError(f"command vis_window {cmd.vis_window} outside 0..{codec.NUM_WINDOWS - 1}")
        if self.fixed_gaze:
            window, pan = codec.CENTER_WINDOW, 0
        # the runtime carries velocities as float32 (r1_action): round here too, so both agree
        linear = float(np.float32(cmd.linear_mps))
        angular = float(np.float32(cmd.angular_radps))
        if not (math.isfinite(linear) and math.isfinite(angular)):
            raise ValueError(f"command velocities must be finite, got {cmd.linear_mps}, {cmd.angular_radps}")
        panned = False if self.fixed_gaze else codec.pan_chosen(cmd.action_index, pan)
        if self.camera == "fast":
            result = self.sim.step(linear, angular, panned=panned, windows=(window,), fisheye=False)
        else:
            result = self.sim.step(linear, angular, panned=panned, windows=(), fisheye=True)
        self.vis_window = window
        obs = self._observe(result)
        command = {"linear_mps": linear, "angular_radps": angular, "vis_window": window, "pan": pan,
                   "action_index": -1 if cmd.action_index is None else int(cmd.action_index)}  # fmt: skip
        info = self._info(result, command)
        return obs, float(result.reward.total), False, bool(result.truncated), info

    def render(self):
        if self.render_mode == "rgb_array" and self._last_view is not None:
            return self._last_view.rgb.copy()
        return None

    def close(self):
        if getattr(self, "sim", None) is not None:
            self.sim.close()
            self.sim = None

    # ------------------------------------------------------------------ internals
    def _view(self, result: StepResult) -> WindowView:
        if self.camera == "fast":
            img = result.frame.windows[self.vis_window]
            return WindowView(img.rgb, img.depth_m, img.person_id)
        fe = result.frame.fisheye
        return rectified_view(self.bank, fe.rgb, fe.depth_m, fe.person_id, self.vis_window)

    def _center_view(self, result: StepResult) -> WindowView:
        """The 160 px center window the attention model reads (as the attention_inference role)."""
        if self.camera == "fast":
            img = self.sim.render_windows([cm.CENTER_WINDOW], size_px=cm.WINDOW_SIZE_PX)[cm.CENTER_WINDOW]
            return WindowView(img.rgb, img.depth_m, img.person_id)
        fe = result.frame.fisheye
        return rectified_view(self.bank, fe.rgb, None, fe.person_id, cm.CENTER_WINDOW)

    def _heatmap(self, result: StepResult) -> np.ndarray | None:
        if self.attention is None:
            return None
        if result.truth.episode != self._heat_episode:  # a respawn: the history starts again
            self.attention.reset(self.episode_seed)
            self._heat_episode = result.truth.episode
        self.attention.update(result.truth.time_s, self._center_view(result))
        return self.attention.heatmap96

    def _observe(self, result: StepResult) -> dict[str, Any]:
        view = self._view(result)
        self._last_view = view
        percept = self.perception.perceive(view, self.vis_window, heatmap=self._heatmap(result))
        self.last_percept = percept  # detections and raw channels of the latest frame (inspection, tools)
        p = result.proprio
        return observation(percept.fused_image, percept.heat_vector, self.vis_window, p.imu, p.target,
                           p.velocities)  # fmt: skip

    def _info(self, result: StepResult, command: dict) -> dict[str, Any]:
        return step_info(result, command, self._episode_base)
