"""Every "name -> implementation" table of the project, in one style: ``"module:attr"`` strings.

A part's interface module (the policy base, the detector protocol) imports no implementation:
the implementations are named here by import path and imported only when asked for, so
``avsn.runtime`` never pulls in torch or pybullet, and no import circle can form. The names are
known without importing anything, so a command can validate a run config before it starts.

    from avsn.registry import POLICIES
    POLICIES.names()                       # ('dreamer', 'goal_seek_scan', 'nav2', ...)
    factory = POLICIES.load("nav2")        # imports the module, returns the attribute
    POLICIES.check("nav3", where="roles.rl.params.policy")   # UnknownNameError naming the key

A table may also take ``"package.module:attr"`` directly where a name is expected (a user's own
class), as run configs always could.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Any


class UnknownNameError(LookupError):
    """A name that no table entry has (and that is not a ``module:attr`` path)."""


class RegistryLoadError(ImportError):
    """A table entry (or a ``module:attr`` path) that does not import or lacks its attribute."""


class Registry:
    """One table: ``kind`` (what the names name, for messages) and ``name -> "module:attr"``."""

    def __init__(self, kind: str, entries: dict[str, str] | None = None):
        self.kind = kind
        self._entries: dict[str, str] = {}
        for name, target in (entries or {}).items():
            self.register(name, target)

    def register(self, name: str, target: str) -> None:
        """Add ``name``; a second registration of the same name with another target is a bug."""
        if ":" not in target:
            raise ValueError(f"{self.kind} {name!r}: target {target!r} is not 'module:attr'")
        old = self._entries.get(name)
        if old is not None and old != target:
            raise ValueError(f"{self.kind} {name!r} is already registered as {old!r}")
        self._entries[name] = target

    def entries(self) -> Mapping[str, str]:
        """A read-only, live view of ``name -> "module:attr"``."""
        return MappingProxyType(self._entries)

    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._entries))

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def target(self, name: str, *, where: str | None = None) -> str:
        """The ``module:attr`` for ``name`` (or ``name`` itself when it is such a path)."""
        if name in self._entries:
            return self._entries[name]
        if isinstance(name, str) and ":" in name:
            return name
        at = f"{where}: " if where else ""
        raise UnknownNameError(
            f"{at}unknown {self.kind} {name!r} (known: {', '.join(self.names())}, or 'module:attr')"
        )

    def check(self, name: str, *, where: str | None = None) -> None:
        """Raise :class:`UnknownNameError` (naming ``where``, e.g. a config key path) unless known."""
        self.target(name, where=where)

    def load(self, name: str, *, where: str | None = None) -> Any:
        """Import the entry's module and return its attribute."""
        target = self.target(name, where=where)
        module_name, _, attr = target.partition(":")
        at = f"{where}: " if where else ""
        try:
            module = importlib.import_module(module_name)
        except ImportError as e:
            raise RegistryLoadError(f"{at}{self.kind} {name!r}: cannot import {module_name} ({e})") from e
        try:
            return getattr(module, attr)
        except AttributeError:
            raise RegistryLoadError(f"{at}{self.kind} {name!r}: {module_name} has no {attr!r}") from None

    def extend(self, entries: Iterable[tuple[str, str]]) -> None:
        for name, target in entries:
            self.register(name, target)


# ---------------------------------------------------------------------------------------- tables
# Data only: nothing below is imported until a caller asks for it by name.

ROLES = Registry(
    "role kind",
    {
        # benchmark graph (runtime/bench_graph.py): real traffic without the simulator
        "test_pattern": "avsn.runtime.bench_graph:TestPatternSource",
        "relay": "avsn.runtime.bench_graph:Relay",
        "sink": "avsn.runtime.bench_graph:Sink",
        # the AVSN pipeline (docs/architecture.md, "Data flow")
        "sim": "avsn.sim.role:SimRole",
        "frame_acquisition": "avsn.perception.roles:FrameAcquisitionRole",
        "attention_inference": "avsn.perception.attention.role:AttentionInferenceRole",
        "fusion": "avsn.perception.roles:FusionRole",
        "rl": "avsn.agent.role:RLRole",
    },
)

# factories called with the policy's keyword arguments (avsn.agent.policy.load_policy)
POLICIES = Registry(
    "policy",
    {
        "random": "avsn.agent.policy:RandomPolicy",
        "dreamer": "avsn.agent.dreamer_policy:DreamerPolicy",
        "nav2": "avsn.agent.nav2.policy:make_nav2",
        "nav2_reverse": "avsn.agent.nav2.policy:make_nav2_reverse",
        "goal_seek_scan": "avsn.agent.scripted:GoalSeekScanPolicy",
    },
)

# classes called with the detector's parameters (avsn.perception.detectors.make_detector)
DETECTORS = Registry(
    "detector",
    {
        "sim": "avsn.perception.detectors:SimDetector",
        "hog": "avsn.perception.detectors:HogDetector",
        "onnx-yolo": "avsn.perception.onnx_yolo:OnnxYoloDetector",
        "learned": "avsn.perception.persondet.detector:LearnedDetector",
    },
)

# classes called with the depth source's parameters (avsn.perception.depth.make_depth)
DEPTH = Registry(
    "depth source",
    {
        "sim": "avsn.perception.depth:SimDepth",
        "none": "avsn.perception.depth:NoDepth",
        "onnx": "avsn.perception.onnx_depth:OnnxDepth",
    },
)

# where an evaluation episode's steps come from (avsn.evaluation.runner)
EPISODE_SOURCES = Registry(
    "episode source",
    {
        "env": "avsn.envs.sources:EnvSource",
        "sim": "avsn.envs.sources:SimulatorSource",
    },
)

# ``avsn-train PART`` and ``avsn-dataset PART``: each entry is the part's ``main(argv) -> int``
TRAIN_PARTS = Registry(
    "avsn-train part",
    {
        "agent": "avsn.agent.train:main",
        "curriculum": "avsn.agent.curriculum_cli:main",
        "attention": "avsn.perception.attention.train:main",
        "detector": "avsn.perception.persondet.train:main",
    },
)
DATASET_PARTS = Registry(
    "avsn-dataset part",
    {
        "attention": "avsn.envs.attention_dataset_cli:main",
        "detector": "avsn.envs.detector_data:main",
    },
)
PARTS = {"avsn-train": TRAIN_PARTS, "avsn-dataset": DATASET_PARTS}
