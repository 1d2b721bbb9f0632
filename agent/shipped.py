"""The policies that ship with the package (``agent/policies/*.pt``, weights-only files), found by
the paper's condition names (Table 1). A condition whose file is not there yet has no policy: the
evaluation reports it *missing* and ``load_policy("dreamer")`` says how to train it.

    shipped_policy("Active Vision")   # Path to agent/policies/active_vision.pt, or Unavailable
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from avsn.errors import Unavailable

# condition -> (file under agent/policies/, the curriculum that trains it)
SHIPPED = {
    "Active Vision": ("active_vision.pt", "configs/curriculum_active_vision.yaml"),
    "YOLO+Depth": ("yolo_depth.pt", "configs/curriculum_yolo_depth.yaml"),
    "No Social Nav": ("no_social_nav.pt", "configs/curriculum_no_social_nav.yaml"),
    "Attention": ("attention.pt", "configs/curriculum_attention.yaml"),
}
DEFAULT_CONDITION = "Active Vision"


def shipped_policy(condition: str = DEFAULT_CONDITION) -> Path:
    """The shipped policy file of ``condition``; :class:`Unavailable` (naming the command that
    trains it) while none ships."""
    if condition not in SHIPPED:
        raise KeyError(f"no learned condition {condition!r}; the learned ones are: {', '.join(SHIPPED)}")
    name, curriculum = SHIPPED[condition]
    path = Path(str(resources.files("avsn.agent").joinpath("policies", name)))
    if not path.is_file():
        raise Unavailable(
            f"no {condition} policy ships with this version ({path} is absent); train one with "
            f"`avsn-train curriculum --config {curriculum} --logdir runs/{Path(name).stem}` and pass "
            "its policy.pt as checkpoint="
        )
    return path
