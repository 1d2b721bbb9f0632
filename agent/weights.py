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


def policy_parts(path: str | Path) -> tuple[dict, list[str]]:
    """A policy file (weights-only load) and the names of its networks (``actor``, ``critic``, ...)."""
    data = load_weights(path, POLICY_FORMAT, (POLICY_VERSION,))
    return data, sorted({_part(k) for k in data["model"]})


def check_reset(path: str | Path, reset: list[str]) -> dict:
    """The file at ``path`` (a policy file) if every name in ``reset`` is one of its networks; a
    ``ValueError`` naming the file and its networks otherwise."""
    data, parts = policy_parts(path)
    unknown = sorted(set(reset) - set(parts))
    if unknown:
        names = ", ".join(map(repr, unknown))
        raise ValueError(f"{path}: holds no network {names} (it holds {', '.join(parts)})")
    return data


def init_from_policy(agent: Dreamer, path: str | Path, reset: list[str] = ()) -> dict:
    """Load a policy file's weights into a fresh ``agent``, except the networks named in ``reset``,
    which keep their fresh initialization; the file's ``meta``. The file must be of the same
    observation keys, action count and network shapes (a ``ValueError`` naming the difference)."""
    data = check_reset(path, list(reset))
    spec = {k: (v.kind, list(v.shape), v.classes) for k, v in agent.spec.items()}
    theirs = {k: (v["kind"], list(v["shape"]), v["classes"]) for k, v in data["spec"].items()}
    if theirs != spec or int(data["num_actions"]) != int(agent.num_actions):
        raise ValueError(
            f"{path}: built for observation {theirs} and {data['num_actions']} actions; this run has "
            f"{spec} and {agent.num_actions}"
        )
    own, skip = agent.state_dict(), set(reset)
    keep = {k: v for k, v in data["model"].items() if _part(k) not in skip}
    wanted = {k for k in own if _part(k) not in skip}
    wrong = sorted(keep.keys() ^ wanted)  # a tensor only one side has, then shapes that differ
    wrong += sorted(k for k in keep.keys() & wanted if keep[k].shape != own[k].shape)
    if wrong:
        raise ValueError(
            f"{path}: its networks differ from this run's (model size or decoder design; differing "
            f"tensors: {', '.join(wrong[:3])}{' ...' if len(wrong) > 3 else ''})"
        )
    agent.load_state_dict({**own, **{k: v.to(own[k].device) for k, v in keep.items()}})
    return dict(data.get("meta", {}))


def _part(key: str) -> str:
    return key.split(".", 1)[0]  # "actor.mlp.0.weight" -> "actor"
