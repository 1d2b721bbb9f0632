"""The one configuration system: typed dataclasses, loaded from YAML.

Every configurable part declares a (frozen or plain) dataclass with defaults.
:func:`from_dict` builds it from a mapping (what ``yaml.safe_load`` returns),
checking every key and every value against the declared types, so a typo in a
YAML file is an error that names the key path instead of a silently ignored
setting. :func:`load_yaml` reads a file; :func:`to_dict` goes the other way
(for manifests and checkpoints); :func:`override` applies ``key.sub=value``
strings from a command line.

Supported field types: ``bool``, ``int``, ``float``, ``str``, ``Literal[...]``,
``Optional[T]`` / ``T | None``, ``list[T]``, ``tuple[T, ...]``, fixed tuples,
``dict[str, T]`` and nested dataclasses.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or key does not fit its declared type.

    ``path`` is the dotted key path (``"world.pedestrians.count"``), ``source``
    the file it came from (or ``"<dict>"``).
    """

    def __init__(self, path: str, message: str, source: str = "<dict>"):
        self.path = path
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{path or '<root>'}: {message}")


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _convert(value: Any, tp: Any, path: str, source: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)

    if tp is Any:
        return value
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, path, source)
            except ConfigError:
                continue
        raise ConfigError(path, f"expected {_type_name(tp)}, got {value!r}", source)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(path, f"expected one of {list(args)}, got {value!r}", source)
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(path, f"expected a mapping for {tp.__name__}, got {value!r}", source)
        return _build(tp, value, path, source)
    if origin in (list, tuple) or tp in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"expected a list, got {value!r}", source)
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise ConfigError(path, f"expected {len(args)} items, got {len(value)}", source)
            pairs = enumerate(zip(value, args, strict=True))
            return tuple(_convert(v, a, f"{path}[{i}]", source) for i, (v, a) in pairs)
        item_tp = args[0] if args else Any
        items = [_convert(v, item_tp, f"{path}[{i}]", source) for i, v in enumerate(value)]
        return tuple(items) if (origin is tuple or tp is tuple) else items
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(path, f"expected a mapping, got {value!r}", source)
        val_tp = args[1] if args else Any
        return {str(k): _convert(v, val_tp, f"{path}.{k}", source) for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(path, f"expected true or false, got {value!r}", source)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"expected an integer, got {value!r}", source)
        return value
    if tp is float:
        if isinstance(value, str):
            # YAML 1.1 (PyYAML) reads "1e-4" as a string; only "1.0e-4" is a float to it
            try:
                return float(value)
            except ValueError:
                raise ConfigError(path, f"expected a number, got {value!r}", source) from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(path, f"expected a number, got {value!r}", source)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(path, f"expected a string, got {value!r}", source)
        return value
    if isinstance(tp, type) and isinstance(value, tp):
        return value
    raise ConfigError(path, f"unsupported field type {_type_name(tp)}", source)


def _build(cls: type[T], data: dict, path: str, source: str) -> T:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        prefix = f"{path}." if path else ""
        raise ConfigError(
            f"{prefix}{unknown[0]}",
            f"unknown key (known keys of {cls.__name__}: {', '.join(sorted(fields))})",
            source,
        )
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], sub, source)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(sub, "missing required key", source)
    try:
        obj = cls(**kwargs)
    except ConfigError:
        raise
    except (ValueError, TypeError) as e:  # __post_init__ validation
        raise ConfigError(path, str(e), source) from e
    return obj


def from_dict(cls: type[T], data: dict | None, source: str = "<dict>") -> T:
    """Build dataclass ``cls`` from ``data``; raise :class:`ConfigError` on any mismatch."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("", f"expected a mapping at the top level, got {type(data).__name__}", source)
    return _build(cls, data, "", source)


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Read ``path`` (YAML) into dataclass ``cls``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError("", f"cannot read config file: {e.strerror}", str(path)) from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError("", f"malformed YAML: {e}", str(path)) from e
    return from_dict(cls, data, source=str(path))


def to_dict(obj: Any) -> Any:
    """Plain-data form of a config (dataclasses to dicts, tuples to lists), YAML/msgpack safe."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def override(obj: T, assignments: list[str]) -> T:
    """Apply ``["a.b=1", "c=[1,2]"]`` (values parsed as YAML) and re-validate.

    A step through a list names an element by its index or, for a list of named entries, by
    its ``name``: ``roles.rl.params.policy=nav2`` (the role called "rl") or ``roles.3.rate_hz=5``.
    """
    data = to_dict(obj)
    for item in assignments:
        if "=" not in item:
            raise ConfigError(item, "expected KEY=VALUE", "<command line>")
        key, raw = item.split("=", 1)
        node = data
        parts = key.strip().split(".")
        for p in parts[:-1]:
            node = node[_slot(node, p, key)]
        node[_slot(node, parts[-1], key)] = yaml.safe_load(raw)
    return from_dict(type(obj), data, source="<command line>")


def _slot(node, part: str, key: str) -> int | str:
    """The index (list) or key (dict) that ``part`` names in ``node``; ConfigError if none."""
    if isinstance(node, list):
        if part.lstrip("-").isdigit() and -len(node) <= int(part) < len(node):
            return int(part)
        names = [e.get("name") for e in node if isinstance(e, dict)]
        if part in names:
            return names.index(part)
        raise ConfigError(
            key, f"no element {part!r} (indices 0..{len(node) - 1}, names {names})", "<command line>"
        )
    if not isinstance(node, dict) or part not in node:
        raise ConfigError(key, "no such key", "<command line>")
    return part
