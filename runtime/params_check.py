"""The checks a role's ``validate_params`` is made of: a name from a known list, a file that exists.

They raise :class:`RoleParamsError` with the key under ``roles.<role>.params``; the supervisor adds
the prefix, so the user reads ``roles.rl.params.policy: unknown policy 'nav3' (known: ...)``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


class RoleParamsError(ValueError):
    """A role's parameter is wrong; ``key`` is its name under ``roles.<role>.params``."""

    def __init__(self, key: str, message: str):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}")


def check_name(key: str, value: str, known: Iterable[str], what: str) -> None:
    """``value`` must be one of ``known`` (``what``: "policy", "world", ... for the message)."""
    known = sorted(known)
    if value not in known:
        raise RoleParamsError(key, f"unknown {what} {value!r} (known: {', '.join(known)})")


def check_file(key: str, path: str | Path | None, what: str = "file") -> None:
    """``path`` (when given) must be an existing file."""
    if path is not None and not Path(path).is_file():
        raise RoleParamsError(key, f"{what} {str(path)!r} does not exist")
