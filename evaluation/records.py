"""Raw per-step records of one evaluation unit: the ground truth the metrics are computed from.

One row per control step (10 Hz), taken from the contract's ``info`` after the step. Stored as one
compressed ``.npz`` per unit, written atomically (a temporary file renamed into place), so a file
that exists is complete. The file's bytes depend on the arrays alone (fixed zip timestamps and
modes, the fields in one order), so a unit computed twice, on any backend or machine, gives the
same file byte for byte.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from avsn.limits import MAX_PEDESTRIANS

FIELDS = {
    "time_s": np.float64,  # sim time since the unit's reset
    "x": np.float64,
    "y": np.float64,
    "yaw": np.float64,
    "goal_x": np.float64,
    "goal_y": np.float64,
    "ped_dist_m": np.float64,  # [T,3]: rover-to-pedestrian surface distance, inf where no pedestrian
    "ped_contact": np.bool_,  # any pedestrian touching the rover
    "blocked": np.bool_,  # the rover pushed against an obstacle this step
    "goal_reached": np.bool_,
    "timed_out": np.bool_,  # 207 s goal timeout: robot and pedestrians respawned
    "episode": np.int32,
    "vis_window": np.int8,
    "linear_mps": np.float32,
    "angular_radps": np.float32,
}


class RecordError(ValueError):
    pass


class StepRecorder:
    def __init__(self):
        self.rows: dict[str, list] = {k: [] for k in FIELDS}

    def add(self, info: dict[str, Any]) -> None:
        t, ev, cmd = info["truth"], info["events"], info["command"]
        pose = t["robot_pose"]
        d = np.full(MAX_PEDESTRIANS, np.inf, np.float64)
        n = min(len(t["ped_dist_m"]), MAX_PEDESTRIANS)
        d[:n] = t["ped_dist_m"][:n]
        r = self.rows
        r["time_s"].append(t["time_s"])
        r["x"].append(pose[0])
        r["y"].append(pose[1])
        r["yaw"].append(pose[5])
        r["goal_x"].append(t["goal_xy"][0])
        r["goal_y"].append(t["goal_xy"][1])
        r["ped_dist_m"].append(d)
        r["ped_contact"].append(bool(np.any(t["ped_contact"])))
        r["blocked"].append(bool(t["blocked"]))
        r["goal_reached"].append(bool(ev["goal_reached"]))
        r["timed_out"].append(bool(ev["timed_out"]))
        r["episode"].append(int(t["episode"]))
        r["vis_window"].append(int(cmd["vis_window"]))
        r["linear_mps"].append(cmd["linear_mps"])
        r["angular_radps"].append(cmd["angular_radps"])

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v, dtype=FIELDS[k]) for k, v in self.rows.items()}
        if len(out["time_s"]) == 0:
            out["ped_dist_m"] = np.zeros((0, MAX_PEDESTRIANS), np.float64)
        return out


# np.savez stamps each member with the wall clock; a fixed stamp makes the file a function of the data
_ZIP_DATE_TIME = (1980, 1, 1, 0, 0, 0)
_ZIP_MODE = 0o644 << 16


def save_records(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` as a compressed ``.npz`` (readable by ``np.load``), atomically, deterministically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
    with zipfile.ZipFile(tmp, mode="w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, value in arrays.items():
            member = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE_TIME)
            member.compress_type = zipfile.ZIP_DEFLATED
            member.external_attr = _ZIP_MODE
            # force_zip64 as np.savez does (large members)
            with zf.open(member, mode="w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    os.replace(tmp, path)


def load_records(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        missing = set(FIELDS) - set(data.files)
        if missing:
            raise RecordError(f"{path}: records lack fields {sorted(missing)}")
        return {k: data[k] for k in FIELDS}


def concatenate(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Units of one run in order; time continues across units (each unit restarts at its reset)."""
    if not parts:
        return StepRecorder().arrays()
    out, offset = {}, 0.0
    times = []
    for p in parts:
        times.append(p["time_s"] + offset)
        offset = times[-1][-1] if len(times[-1]) else offset
    out = {k: np.concatenate([p[k] for p in parts]) for k in FIELDS}
    out["time_s"] = np.concatenate(times)
    # the first step of each later unit starts a new episode (a reset): mark it like a respawn
    starts = np.cumsum([len(p["time_s"]) for p in parts])[:-1]
    out["unit_start"] = np.zeros(len(out["time_s"]), bool)
    out["unit_start"][starts] = True
    if len(out["unit_start"]):
        out["unit_start"][0] = True
    return out
