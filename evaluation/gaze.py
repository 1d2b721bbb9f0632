"""Does the gaze follow pedestrians? The link between pans and people that issue 11 asks for.

An *event* is a step at which a pedestrian within ``max_dist_m`` of the rover comes into the field
of view of a window other than the selected one (it was outside that window's field the step
before). The gaze *responds* when, within ``horizon_steps`` (1 s at 10 Hz), the selected window
comes closer to that window. *Chance* is how often the window moves the same way within the same
horizon from any step at all: a gaze that pans blind to people responds at about chance.

    link = gaze_link(yaw_rad, x_m, y_m, ped_xy_m, vis_window)
    link.response_rate, link.chance_rate, link.events

Window yaws and field of view are the camera model's (:mod:`avsn.camera_model`): a pedestrian at
bearing ``b`` (rover frame, counter-clockwise positive, as the windows' yaws) is in window ``k``
when ``|b - yaw_k| <= fov / 2``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from avsn.camera_model import WINDOW_FOV_DEG, WINDOW_YAWS_DEG


@dataclasses.dataclass(frozen=True)
class GazeLink:
    events: int  # pedestrians entering a window other than the selected one
    responses: int  # events after which the gaze moved toward that window within the horizon
    chance_rate: float  # the same move from any step, averaged over the events' directions
    horizon_steps: int

    @property
    def response_rate(self) -> float:
        return self.responses / self.events if self.events else math.nan

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "response_rate": self.response_rate}


def in_window(bearing_rad: np.ndarray) -> np.ndarray:
    """bool [..., W]: which windows' fields hold each bearing."""
    yaws = np.radians(np.asarray(WINDOW_YAWS_DEG))
    off = np.angle(np.exp(1j * (bearing_rad[..., None] - yaws)))  # wrapped to [-pi, pi]
    return np.abs(off) <= math.radians(WINDOW_FOV_DEG) / 2


def gaze_link(
    yaw_rad: np.ndarray,  # [T]
    x_m: np.ndarray,  # [T]
    y_m: np.ndarray,  # [T]
    ped_xy_m: np.ndarray,  # [T,P,2]; NaN where a pedestrian is absent
    vis_window: np.ndarray,  # [T] the window selected at each step
    episode: np.ndarray | None = None,  # [T]; events and horizons do not cross a respawn
    horizon_steps: int = 10,
    max_dist_m: float = 8.0,
) -> GazeLink:
    T = len(vis_window)
    w = np.asarray(vis_window, np.int64)
    ep = np.zeros(T, np.int64) if episode is None else np.asarray(episode)
    rel = ped_xy_m - np.stack([x_m, y_m], axis=-1)[:, None, :]  # [T,P,2]
    dist = np.hypot(rel[..., 0], rel[..., 1])
    bearing = np.arctan2(rel[..., 1], rel[..., 0]) - np.asarray(yaw_rad)[:, None]
    seen = in_window(bearing) & (dist <= max_dist_m)[..., None]  # [T,P,W]; NaN compares False

    # valid[t]: a whole horizon follows t in the same episode; moved[d][t]: within it the window
    # moved in direction d
    valid = np.zeros(T, bool)
    valid[: T - horizon_steps] = ep[horizon_steps:] == ep[: T - horizon_steps]
    moved = {d: np.zeros(T, bool) for d in (-1, 1)}
    for t in np.flatnonzero(valid):
        ahead = w[t + 1 : t + 1 + horizon_steps] - w[t]
        moved[-1][t], moved[1][t] = bool((ahead < 0).any()), bool((ahead > 0).any())

    n_windows = len(WINDOW_YAWS_DEG)
    chance_by_dir = {}
    for d in (-1, 1):  # from the steps where the window could move that way at all
        can = valid & (w + d >= 0) & (w + d < n_windows)
        chance_by_dir[d] = float(moved[d][can].mean()) if can.any() else math.nan

    events = responses = 0
    chances = []
    for t in range(1, T):
        if not valid[t] or ep[t] != ep[t - 1]:
            continue
        entered = seen[t] & ~seen[t - 1]  # [P,W]
        for k in np.flatnonzero(entered.any(axis=0)):
            if k == w[t]:
                continue
            d = 1 if k > w[t] else -1
            events += 1
            responses += int(moved[d][t])
            chances.append(chance_by_dir[d])
    chance = float(np.nanmean(chances)) if chances else math.nan
    return GazeLink(events, responses, chance, horizon_steps)
