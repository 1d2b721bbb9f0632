"""Where the center-view heatmap comes from (paper 3.2, 3.4): ``none`` or ``attention``.

``none`` is the YOLO+Depth ablation: no predicted occupancy, the heat vector is zeros and channel
1 of the fused image is the edge-plus-borders image alone. ``attention`` is the spatiotemporal
attention model (:mod:`avsn.perception.attention`) with its shipped CPU-preset weights, run on
the center window through :class:`~avsn.perception.attention.heat_source.AttentionHeat`. When the
weights cannot be loaded, asking for it is a :class:`HeatSourceUnavailable` error rather than a
silent fallback to ``none``.
"""

from __future__ import annotations

from avsn.errors import Unavailable

from .detectors import Detector

HEAT_SOURCES = ("none", "attention")


class HeatSourceUnavailable(Unavailable):
    """The requested heat source cannot be used in this installation (e.g. its weights are missing)."""


def check_heat_source(name: str) -> str:
    """``name`` if it is a known heat source; raises otherwise."""
    if name not in HEAT_SOURCES:
        raise ValueError(f"heat must be one of {HEAT_SOURCES}, got {name!r}")
    return name


def load_attention_predictor(weights: str | None = None):
    """The attention model's :class:`HeatmapPredictor` (``weights`` None: the shipped CPU preset)."""
    try:
        from .attention.inference import HeatmapPredictor

        return HeatmapPredictor.load(weights)
    except (ImportError, OSError, ValueError, RuntimeError, KeyError) as e:
        where = weights or "the shipped weights"
        raise HeatSourceUnavailable(
            f"heat='attention': cannot load the attention model from {where} ({e}); train one with "
            "`avsn-train attention` (docs/attention.md) or use heat='none'"
        ) from e


def make_attention_heat(detector: Detector, weights: str | None = None, period_s: float = 0.2):
    """The attention heat source over ``detector``'s center-view boxes, with the model of ``weights``."""
    from .attention.heat_source import AttentionHeat

    return AttentionHeat(load_attention_predictor(weights), detector, period_s=period_s)
