"""Depth behind one interface (paper 3.3.4 channel 3, 3.4 item 2): metres per window pixel.

- ``sim``: the simulated depth camera (z-depth of the rendered or rectified window);
- ``onnx``: a user's monocular depth model (e.g. a Depth Anything V2 export;
  :mod:`avsn.perception.onnx_depth`, optional extra ``avsn[onnx]``);
- ``none``: no depth at all (a video without a model): the channel is constant.

The names are the table :data:`avsn.registry.DEPTH` (implementations imported on first use).
:func:`depth_to_unit` is the paper's mapping: clipped to 0-10 m, linear to [-1, 1].
"""

from __future__ import annotations

import abc

import numpy as np

from avsn.registry import DEPTH, UnknownNameError

from .view import WindowView

DEPTH_MAX_M = 10.0


class DepthError(ValueError):
    """A depth source name or parameter is unknown, or a view lacks what the source needs."""


class DepthSource(abc.ABC):
    name = "depth"

    @abc.abstractmethod
    def depth_m(self, view: WindowView) -> np.ndarray | None:
        """float32 [S,S] metres, or None when this source has no depth for the view."""


class SimDepth(DepthSource):
    name = "sim"

    def depth_m(self, view: WindowView) -> np.ndarray:
        if view.depth_m is None:
            raise DepthError("the 'sim' depth needs the simulated depth camera; this view has none")
        return view.depth_m


class NoDepth(DepthSource):
    name = "none"

    def depth_m(self, view: WindowView) -> None:
        return None


def depth_to_unit(depth_m: np.ndarray | None, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Depth clipped to [0, 10] m and mapped linearly to [-1, 1] (0 m -> -1, 10 m -> +1).

    No depth (None) is the mid value 0 everywhere (``shape`` needed).
    """
    if depth_m is None:
        return np.zeros(shape, np.float32)
    d = np.clip(np.asarray(depth_m, np.float32), 0.0, DEPTH_MAX_M)
    return d * np.float32(2.0 / DEPTH_MAX_M) - np.float32(1.0)


def available_depth_sources() -> list[str]:
    return list(DEPTH.names())


def make_depth(name: str, **params) -> DepthSource:
    """The depth source registered as ``name`` (:data:`avsn.registry.DEPTH`) with its ``params``."""
    try:
        factory = DEPTH.load(name)
    except UnknownNameError as e:
        raise DepthError(str(e)) from None
    try:
        return factory(**params)
    except TypeError as e:
        raise DepthError(f"depth source {name!r}: bad parameters {sorted(params)} ({e})") from e
