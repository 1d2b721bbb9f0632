"""A role's wiring: which blocks it reads and writes and what drives it, one frozen, checked value.

A role builds one :class:`Wiring` in its ``__init__`` (``self.wiring = Wiring(...)``). Its own
consistency (a trigger among the inputs, required and latest-value inputs among the inputs, a
clock owner that is a source) is checked when it is made; its fit to the run's layout (every
block declared, every output written by this role) when the role attaches. Either mistake is a
:class:`WiringError` naming the role and the block, before the role's first step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from .layout import Layout


class WiringError(ValueError):
    """A role's wiring contradicts itself or the run's layout."""


# the seven attributes a role set before Wiring existed
OLD_ATTRIBUTES = frozenset(
    {"inputs", "outputs", "required", "trigger", "latest_inputs", "answer", "clock_owner"}
)


@dataclasses.dataclass(frozen=True, init=False)
class Wiring:
    """``inputs``: blocks read every step, in order (the step gets one outcome per name).
    ``required``: inputs that must hold a valid, fresh snapshot, else ``on_unusable_inputs`` runs.
    ``trigger``: the input whose every new item steps the role (``None``: a rate-driven source).
    ``latest``: inputs fed back from downstream (fusion reading r1_action), read as the latest
    value and never waited for in lockstep (waiting would deadlock the loop).
    ``answer``: makes the role the lockstep clock owner: frame k+1 is emitted once this block
    carries frame_id k. ``outputs``: blocks this role writes (the layout must name it their writer).
    """

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    required: frozenset[str]
    trigger: str | None
    latest: frozenset[str]
    answer: str | None

    def __init__(
        self,
        inputs: Iterable[str] = (),
        outputs: Iterable[str] = (),
        required: Iterable[str] = (),
        trigger: str | None = None,
        latest: Iterable[str] = (),
        answer: str | None = None,
    ):
        values = {
            "inputs": tuple(inputs),
            "outputs": tuple(outputs),
            "required": frozenset(required),
            "trigger": trigger,
            "latest": frozenset(latest),
            "answer": answer,
        }
        for key, value in values.items():
            object.__setattr__(self, key, value)
        self._check_self()

    @property
    def clock_owner(self) -> bool:
        return self.answer is not None

    def _check_self(self) -> None:
        names = self.inputs + self.outputs
        bad = [n for n in (*names, *self.required, *self.latest) if not isinstance(n, str) or not n]
        if bad:
            raise WiringError(f"block names must be non-empty strings, got {bad[0]!r}")
        for what, names_ in (("inputs", self.inputs), ("outputs", self.outputs)):
            dup = sorted({n for n in names_ if names_.count(n) > 1})
            if dup:
                raise WiringError(f"block '{dup[0]}' is listed twice in {what}")
        for what, subset in (("required", self.required), ("latest", self.latest)):
            extra = sorted(subset - set(self.inputs))
            if extra:
                raise WiringError(f"{what} input '{extra[0]}' is not among the inputs {list(self.inputs)}")
        if self.trigger is not None:
            if self.trigger not in self.inputs:
                raise WiringError(f"trigger '{self.trigger}' is not among the inputs {list(self.inputs)}")
            if self.trigger in self.latest:
                raise WiringError(f"trigger '{self.trigger}' cannot also be a latest-value input")
            if self.answer is not None:
                raise WiringError("a clock owner (answer set) must be a source: it cannot have a trigger")

    def check(self, role: str, layout: Layout, instance: object = None) -> None:
        """Every block this role names exists in ``layout``, and the layout says ``role`` writes
        each of its outputs. Raises :class:`WiringError` naming the role and the block."""
        stale = sorted(set(vars(instance)) & OLD_ATTRIBUTES) if instance is not None else []
        if stale:  # a role written for the old API would otherwise run with no inputs at all
            raise WiringError(
                f"role '{role}' sets self.{stale[0]}; declare self.wiring = Wiring(inputs=..., ...) instead"
            )
        for kind, names in (
            ("input", self.inputs),
            ("output", self.outputs),
            ("answer", (self.answer,) if self.answer else ()),
        ):
            for name in names:
                if name not in layout.blocks:
                    raise WiringError(f"role '{role}': {kind} block '{name}' is not in the run's layout")
        for name in self.outputs:
            writer = layout.blocks[name].writer
            if writer != role:
                raise WiringError(
                    f"role '{role}' outputs block '{name}', but the layout says its writer is '{writer}'"
                )
