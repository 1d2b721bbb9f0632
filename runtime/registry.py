"""Role kinds by name: ``kind`` in a run config -> its :class:`~avsn.runtime.role.Role` class.

The table is :data:`avsn.registry.ROLES` (``"module:Class"``, imported only when used): the AVSN
roles live in other packages (sim, perception, agent), so the runtime never imports them (nor
torch, nor pybullet) unless a run config names them. A run config may also give
``"package.module:Class"`` directly. This module adds the runtime's check that the class is a
``Role`` and its error type.
"""

from __future__ import annotations

from avsn.registry import ROLES, RegistryLoadError, UnknownNameError

ROLE_KINDS = ROLES.entries()  # read-only view: kind -> "module:Class"


class RoleKindError(ValueError):
    """A role kind is unknown or its class cannot be imported."""


def resolve_role_class(kind: str):
    """The class for ``kind``; :class:`RoleKindError` names the kind and what went wrong."""
    from .role import Role

    try:
        cls = ROLES.load(kind)
    except (UnknownNameError, RegistryLoadError) as e:
        raise RoleKindError(str(e)) from e
    if not (isinstance(cls, type) and issubclass(cls, Role)):
        raise RoleKindError(
            f"role kind '{kind}': {ROLES.target(kind)} is not a subclass of avsn.runtime.role.Role"
        )
    return cls
