"""A small pixel-observation task for checking that the agent learns from images.

``PixelGoalGrid``: an ``size`` x ``size`` grid (default 5) drawn as a 32x32 RGB image: dark floor, the
agent as a white square, the goal as a green square. Agent and goal start in distinct random cells.
Actions: 0 up, 1 down, 2 left, 3 right (moving into the wall stays). Reward +1 when the agent reaches
the goal (the episode terminates), -0.02 per step otherwise; episodes are truncated after
``max_steps`` (default 40). The image is the whole observation (``{"image": uint8 [32, 32, 3]}``), so
the agent must find both squares in pixels.

A random policy reaches the goal in about half the episodes and scores near 0; the optimal policy
needs at most 8 moves and scores above 0.84.

``-v1`` versions draw the agent yellow on the frame where it reaches the goal (the terminal frame),
so that reward and termination can be read off that frame; in ``-v0`` that frame shows only the
white agent where the goal was, and our first runs' world models had not learned the terminal reward
after 2.4k updates (docs/agent/README.md).

``PixelGoalGridDense-v0`` is the same task with a progress term, ``progress_reward`` (0.1) times the
decrease of the Manhattan distance to the goal, added every step (in the spirit of the distance
progress term of the AVSN reward, paper eq. 5): the same optimum, a denser signal.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np

ENV_ID = "avsn-agent/PixelGoalGrid-v0"
DENSE_ENV_ID = "avsn-agent/PixelGoalGridDense-v0"
ENV_ID_V1 = "avsn-agent/PixelGoalGrid-v1"
DENSE_ENV_ID_V1 = "avsn-agent/PixelGoalGridDense-v1"
MOVES = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])
# colours of the drawing (RGB uint8): outside the grid, floor, goal, agent, agent on the goal (-v1)
BORDER_RGB, FLOOR_RGB, GOAL_RGB = (30, 30, 30), (60, 60, 60), (40, 220, 40)
AGENT_RGB, SUCCESS_RGB = (240, 240, 240), (240, 220, 40)


class PixelGoalGrid(gym.Env):
    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        size: int = 5,
        max_steps: int = 40,
        image_px: int = 32,
        step_penalty: float = 0.02,
        progress_reward: float = 0.0,
        success_color: bool = False,
    ):
        cell = image_px // size
        if cell < 2:
            raise ValueError(f"PixelGoalGrid: image_px={image_px} too small for a {size}x{size} grid")
        self.size, self.max_steps, self.image_px, self.cell = size, max_steps, image_px, cell
        self.step_penalty = step_penalty
        self.progress_reward = progress_reward
        self.success_color = success_color
        self.offset = (image_px - cell * size) // 2
        self.observation_space = gym.spaces.Dict(
            {"image": gym.spaces.Box(0, 255, (image_px, image_px, 3), np.uint8)}
        )
        self.action_space = gym.spaces.Discrete(4)
        self.agent = np.zeros(2, int)
        self.goal = np.zeros(2, int)
        self.t = 0

    def _draw(self) -> np.ndarray:
        img = np.full((self.image_px, self.image_px, 3), BORDER_RGB, np.uint8)
        o, c = self.offset, self.cell
        img[o : o + c * self.size, o : o + c * self.size] = FLOOR_RGB
        reached = bool((self.agent == self.goal).all())
        agent_color = SUCCESS_RGB if (reached and self.success_color) else AGENT_RGB
        for (r, col), color in ((self.goal, GOAL_RGB), (self.agent, agent_color)):
            img[o + r * c : o + (r + 1) * c, o + col * c : o + (col + 1) * c] = color
        return img

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        cells = self.np_random.choice(self.size * self.size, 2, replace=False)
        self.agent = np.array(divmod(int(cells[0]), self.size))
        self.goal = np.array(divmod(int(cells[1]), self.size))
        self.t = 0
        return {"image": self._draw()}, {}

    def step(self, action):
        before = int(np.abs(self.agent - self.goal).sum())
        self.agent = np.clip(self.agent + MOVES[int(action)], 0, self.size - 1)
        self.t += 1
        reached = bool((self.agent == self.goal).all())
        reward = 1.0 if reached else -self.step_penalty
        reward += self.progress_reward * (before - int(np.abs(self.agent - self.goal).sum()))
        truncated = (not reached) and self.t >= self.max_steps
        return {"image": self._draw()}, reward, reached, truncated, {}

    def render(self):
        return self._draw()


def register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point=PixelGoalGrid)
    if DENSE_ENV_ID not in gym.registry:
        gym.register(DENSE_ENV_ID, entry_point=PixelGoalGrid, kwargs={"progress_reward": 0.1})
    if ENV_ID_V1 not in gym.registry:
        gym.register(ENV_ID_V1, entry_point=PixelGoalGrid, kwargs={"success_color": True})
    if DENSE_ENV_ID_V1 not in gym.registry:
        gym.register(
            DENSE_ENV_ID_V1, entry_point=PixelGoalGrid, kwargs={"progress_reward": 0.1, "success_color": True}
        )


register()  # importing this module makes its ids known (the trainer's env_modules imports it)
