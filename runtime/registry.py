"""Role kinds by name: ``kind`` in a run config -> ``"module:Class"``, imported only when used.

The AVSN roles live in other packages (sim, perception, agent) and arrive with their own issues;
they register here by import path, so the runtime never imports them (nor torch, nor pybullet)
unless a run config names them. A run config may also give ``"package.module:Class"`` directly.
"""

from __future__ import annotations

import importlib

ROLE_KINDS: dict[str, str] = {
    # benchmark graph (runtime/bench_graph.py): real traffic before the simulator lands
    "test_pattern": "avsn.runtime.bench_graph:TestPatternSource",
    "relay": "avsn.runtime.bench_graph:Relay",
    "sink": "avsn.runtime.bench_graph:Sink",
    # the AVSN pipeline (docs/runtime.md); modules provided by their parts
    "sim": "avsn.sim.role:SimRole",
    "frame_acquisition": "avsn.perception.roles:FrameAcquisitionRole",
    "attention_inference": "avsn.perception.attention.role:AttentionInferenceRole",
    "fusion": "avsn.perception.roles:FusionRole",
    "rl": "avsn.agent.role:RLRole",
}


class RoleKindError(ValueError):
    """A role kind is unknown or its class cannot be imported."""


def resolve_role_class(kind: str):
    """The class for ``kind``; :class:`RoleKindError` names the kind and what went wrong."""
    from .role import Role

    target = ROLE_KINDS.get(kind, kind)
    if ":" not in target:
        raise RoleKindError(
            f"unknown role kind '{kind}' (known: {', '.join(sorted(ROLE_KINDS))}, or 'module:Class')"
        )
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise RoleKindError(f"role kind '{kind}': cannot import {module_name} ({e})") from e
    cls = getattr(module, class_name, None)
    if cls is None:
        raise RoleKindError(f"role kind '{kind}': {module_name} has no class {class_name}")
    if not (isinstance(cls, type) and issubclass(cls, Role)):
        raise RoleKindError(f"role kind '{kind}': {target} is not a subclass of avsn.runtime.role.Role")
    return cls
