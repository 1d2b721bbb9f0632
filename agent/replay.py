"""Uniform replay of fixed-length sequences (reference ``embodied/replay``, ``fracs: {uniform: 1.0}``).

Each of the E parallel environments writes one step per collection step into its own ring of
``capacity // E`` slots, so a stream is the environment's consecutive steps (episodes follow each other,
separated by ``is_first``). A sample picks a stream and a start uniformly among all windows of
``length`` consecutive stored steps. A step holds the observation keys, ``action`` (the action taken
at that observation), ``reward`` (the reward that came with the observation), ``is_first``, ``is_last``
and ``is_terminal``, the reference's step format, plus ``is_guided``: the action was a scripted
guide's, not the agent's (agent/guide.py). ``add`` takes a step without ``is_guided`` as the
agent's, and a replay saved before the flag existed loads with every step marked the agent's.

:meth:`Replay.save` / :meth:`Replay.load` write and read one ``.npz`` (written to a temporary file,
then renamed, so an interrupted save never destroys the previous one).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .spaces import ObsKey

FLAG_KEYS = ("is_first", "is_last", "is_terminal", "is_guided")
OPTIONAL_KEYS = ("is_guided",)  # False when a step or an older saved replay lacks it


class ReplayError(ValueError):
    """Bad input to the replay (names the key and what was expected); stored data is left intact."""


def step_fields(spec: dict[str, ObsKey]) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Per-step shape and dtype of every stored array: the observation keys, action, reward, flags."""
    fields = {}
    for k, key in spec.items():
        if key.kind == "image":
            fields[k] = (key.shape, np.dtype(np.uint8))
        elif key.kind == "discrete":
            fields[k] = ((), np.dtype(np.int64))
        else:
            fields[k] = (key.shape, np.dtype(np.float32))
    fields["action"] = ((), np.dtype(np.int64))
    fields["reward"] = ((), np.dtype(np.float32))
    for k in FLAG_KEYS:
        fields[k] = ((), np.dtype(bool))
    return fields


def replay_bytes(spec: dict[str, ObsKey], capacity: int) -> int:
    """Bytes that a replay of ``capacity`` steps preallocates."""
    per_step = sum(int(np.prod(shape)) * dtype.itemsize for shape, dtype in step_fields(spec).values())
    return per_step * capacity


class Replay:
    def __init__(self, spec: dict[str, ObsKey], num_envs: int, capacity: int):
        if capacity < num_envs:
            raise ReplayError(f"capacity={capacity} must be at least num_envs={num_envs}")
        self.spec, self.num_envs = spec, num_envs
        self.slots = capacity // num_envs
        e, c = num_envs, self.slots
        need = replay_bytes(spec, capacity)
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        if need > have:
            raise ReplayError(
                f"replay capacity={capacity} steps needs {need / 2**30:.1f} GiB, more than this machine's "
                f"{have / 2**30:.1f} GiB of memory; choose a smaller replay size (e.g. --replay-size "
                f"{max(num_envs, int(capacity * have / need / 2))})"
            )
        self.data = {k: np.zeros((e, c, *shape), dtype) for k, (shape, dtype) in step_fields(spec).items()}
        self.pos = 0  # next slot to write (shared by all streams)
        self.filled = 0  # stored steps per stream

    def __len__(self) -> int:
        return self.filled * self.num_envs

    def add(self, step: dict[str, np.ndarray]) -> None:
        """Store one step of every environment: each value has leading axis ``num_envs``."""
        step = {**{k: np.zeros(self.num_envs, bool) for k in OPTIONAL_KEYS}, **step}
        missing = [k for k in self.data if k not in step]
        if missing:
            raise ReplayError(f"step is missing keys {missing}; expected {sorted(self.data)}")
        for k, arr in self.data.items():
            v = np.asarray(step[k])
            if v.shape != (self.num_envs, *arr.shape[2:]):
                raise ReplayError(
                    f"step[{k!r}] has shape {v.shape}, expected {(self.num_envs, *arr.shape[2:])}"
                )
        for k, arr in self.data.items():
            arr[:, self.pos] = step[k]
        self.pos = (self.pos + 1) % self.slots
        self.filled = min(self.filled + 1, self.slots)

    def can_sample(self, length: int) -> bool:
        return self.filled >= length

    def sample(self, batch: int, length: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch`` sequences [B, T=length, ...], each uniform over all stored windows."""
        if not self.can_sample(length):
            raise ReplayError(f"need {length} stored steps per stream to sample, have {self.filled}")
        env = rng.integers(0, self.num_envs, batch)
        start = rng.integers(0, self.filled - length + 1, batch)
        oldest = self.pos if self.filled == self.slots else 0
        idx = (oldest + start[:, None] + np.arange(length)[None]) % self.slots  # [B, T]
        return {k: arr[env[:, None], idx] for k, arr in self.data.items()}

    def state_dict(self) -> dict[str, np.ndarray]:
        """The stored steps only: slots [0, filled) (all slots once the ring has wrapped)."""
        out = {f"data/{k}": v[:, : self.filled] for k, v in self.data.items()}
        out["pos"] = np.array(self.pos)
        out["filled"] = np.array(self.filled)
        out["slots"] = np.array(self.slots)
        return out

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, **self.state_dict())
        os.replace(tmp, path)

    def load(self, path: str | Path) -> None:
        """Replace the contents with a saved replay of the same layout (checked before any change)."""
        with np.load(path) as f:
            filled, slots = int(f["filled"]), int(f["slots"])
            if slots != self.slots:
                raise ReplayError(f"{path}: replay has {slots} slots per stream, expected {self.slots}")
            stored = [k for k in self.data if f"data/{k}" in f.files or k not in OPTIONAL_KEYS]
            for k in stored:
                want = (self.num_envs, filled, *self.data[k].shape[2:])
                if f"data/{k}" not in f.files or f[f"data/{k}"].shape != want:
                    raise ReplayError(f"{path}: replay key {k!r} missing or not of shape {want}")
            for k, arr in self.data.items():
                arr[:, :filled] = f[f"data/{k}"] if k in stored else 0
            self.pos, self.filled = int(f["pos"]), filled
