"""Where the center-view heatmap comes from (paper 3.2, 3.4): ``none`` or ``attention``.

``none`` is the YOLO+Depth ablation: no predicted occupancy, the heat vector is zeros and channel
1 of the fused image is the edge-plus-borders image alone. ``attention`` is the spatiotemporal
attention model; it arrives with the learned-perception issue (issue 7), and until then asking
for it is a :class:`HeatSourceUnavailable` error rather than a silent fallback.
"""

from __future__ import annotations

HEAT_SOURCES = ("none", "attention")


class HeatSourceUnavailable(RuntimeError):
    """The requested heat source is not available in this installation."""


def check_heat_source(name: str) -> str:
    """``name`` if it can be used here; raises otherwise."""
    if name not in HEAT_SOURCES:
        raise ValueError(f"heat must be one of {HEAT_SOURCES}, got {name!r}")
    if name == "attention":
        raise HeatSourceUnavailable(
            "heat='attention': the spatiotemporal attention model is not available yet (it arrives with "
            "issue 7, learned perception); use heat='none' (the YOLO+Depth ablation) until then"
        )
    return name
