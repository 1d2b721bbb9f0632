"""The shareable policy file: a trained DreamerV3 agent as tensors plus plain data.

``policy.pt`` holds ``{"format": "avsn-dreamer-policy", "version": 1, "dreamer_config": {...},
"spec": {key: {"kind", "shape", "classes"}}, "num_actions": n, "model": state_dict, "meta": {...}}``
and loads with ``torch.load(weights_only=True)``: a file someone was given cannot run code. The
trainer writes it next to every resume checkpoint; curricula copy it at their milestones.
"""

from __future__ import annotations

from pathlib import Path

from avsn.checkpoint import load_weights, save_atomic, stamp
from avsn.config import from_dict, to_dict

from .dreamer import Dreamer
from .dreamer_config import DreamerConfig
from .spaces import ObsKey

POLICY_FORMAT = "avsn-dreamer-policy"
POLICY_VERSION = 1


def export_policy(agent: Dreamer, path: str | Path, meta: dict | None = None) -> Path:
    """Write ``agent`` (its weights on the CPU) as a weights-only policy file."""
    body = {
        "dreamer_config": to_dict(agent.cfg),
        "spec": {
            k: {"kind": v.kind, "shape": list(v.shape), "classes": v.classes} for k, v in agent.spec.items()
        },
        "num_actions": int(agent.num_actions),
        "model": {k: v.detach().cpu() for k, v in agent.state_dict().items()},
        "meta": dict(meta or {}),
    }
    return save_atomic(stamp(POLICY_FORMAT, POLICY_VERSION, body), path)


def load_policy_file(path: str | Path) -> tuple[Dreamer, dict]:
    """The agent stored in a policy file (weights-only load) and the file's ``meta``."""
    data = load_weights(path, POLICY_FORMAT, (POLICY_VERSION,))
    spec = {k: ObsKey(v["kind"], tuple(v["shape"]), v["classes"]) for k, v in data["spec"].items()}
    cfg = from_dict(DreamerConfig, {**data["dreamer_config"], "compile": False}, source=str(path))
    model = Dreamer(spec, data["num_actions"], cfg)
    model.load_state_dict(data["model"])
    return model, data.get("meta", {})
