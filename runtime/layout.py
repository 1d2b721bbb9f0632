"""The shared-memory layout: ``shm_layout.yaml`` parsed, validated and turned into byte offsets.

docs/runtime.md "The block protocol" fixes the binary form of a block; this module holds the
declaration side of it. :func:`load_layout` reads the YAML, checks every block (known dtype,
positive integer shape, a writer, a ``max_age_ms``, no duplicate names, the right ``version``) and
computes for each block a :class:`BlockSpec` with its header size, slot size, field offsets and a
hash of its normalized declaration. Any mistake is a :class:`LayoutError` naming the block and the
field, raised before anything exists in ``/dev/shm``.

Status blocks are not written out one by one: the layout declares the ``roles`` of the pipeline and
one ``status_fields`` template, and every role gets a block ``status_<role>`` (writer: that role).
Run configs may add blocks and roles of their own (the benchmark graph does) through
:meth:`Layout.extended`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from .block_spec import (  # noqa: F401  (re-exported: the layout's public names)
    _BLOCK_KEYS,
    _NAME_RE,
    CACHE_LINE,
    DEFAULT_SLOTS,
    DTYPES,
    HEADER_SIZE,
    LAYOUT_VERSION,
    MAX_ROLES,
    SLOT_META_SIZE,
    BlockSpec,
    FieldSpec,
    LayoutError,
    build_block_spec,
)


@dataclasses.dataclass(frozen=True)
class Layout:
    """All blocks of a run. ``blocks`` keeps declaration order; ``roles`` the pipeline's roles."""

    version: int
    blocks: dict[str, BlockSpec]
    roles: tuple[str, ...]
    status_fields: dict[str, Any]
    source: str = ""

    def extended(
        self, blocks: dict[str, Any] | None = None, roles: list[str] | tuple[str, ...] = ()
    ) -> Layout:
        """A new layout with extra block declarations (YAML form) and status blocks for ``roles``."""
        data = self.to_dict()
        for name, decl in (blocks or {}).items():
            if name in data["blocks"]:
                raise LayoutError(
                    "duplicate block name (already declared in the layout)", name, source="run config"
                )
            data["blocks"][name] = decl
        data["roles"] = list(self.roles) + [r for r in roles if r not in self.roles]
        return layout_from_dict(data, source=self.source)

    def restricted(self, writers: set[str]) -> Layout:
        """Only the blocks written by ``writers`` (a run's roles and "supervisor")."""
        blocks = {n: s for n, s in self.blocks.items() if s.writer in writers}
        roles = tuple(r for r in self.roles if r in writers)
        return Layout(self.version, blocks, roles, self.status_fields, self.source)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (YAML/JSON safe) that :func:`layout_from_dict` turns back into this layout."""
        blocks = {}
        for name, spec in self.blocks.items():
            if name.startswith("status_") and name[len("status_") :] in self.roles:
                continue  # regenerated from roles + status_fields
            blocks[name] = {
                "writer": spec.writer,
                "max_age_ms": spec.max_age_ms,
                "slots": spec.slots,
                "doc": spec.doc,
                "fields": {
                    f.name: {
                        "dtype": f.dtype.name,
                        "shape": list(f.shape),
                        **({"doc": f.doc} if f.doc else {}),
                    }
                    for f in spec.fields.values()
                },
            }
        return {
            "version": self.version,
            "roles": list(self.roles),
            "status_fields": self.status_fields,
            "blocks": blocks,
        }


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.safe_load keeps the last of two equal keys silently; a layout must refuse them.

    Mappings load as :class:`_Mapping`, which remembers repeated keys, so the validator can name
    the block (and field) that was declared twice.
    """


class _Mapping(dict):
    duplicates: tuple[str, ...] = ()


def _construct_mapping(loader, node, deep=False):
    seen, dups = set(), []
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            dups.append(key)
        seen.add(key)
    out = _Mapping(yaml.SafeLoader.construct_mapping(loader, node, deep=True))
    out.duplicates = tuple(dups)
    return out


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _refuse_duplicates(mapping: Any, what: str, block: str | None, source: str) -> None:
    dups = getattr(mapping, "duplicates", ())
    if dups:
        if block is None:
            raise LayoutError(f"duplicate {what} name", block=str(dups[0]), source=source)
        raise LayoutError(f"duplicate {what} name", block, str(dups[0]), source)


def layout_from_dict(data: Any, source: str = "<dict>") -> Layout:
    """Validate a layout given as plain data (the parsed YAML)."""
    if not isinstance(data, dict):
        raise LayoutError(f"expected a mapping at the top level, got {type(data).__name__}", source=source)
    unknown = sorted(set(data) - {"version", "slots", "roles", "status_fields", "blocks"})
    if unknown:
        raise LayoutError(f"unknown top-level key '{unknown[0]}'", source=source)
    version = data.get("version")
    if version != LAYOUT_VERSION:
        raise LayoutError(
            f"wrong layout version {version!r} (this runtime reads version {LAYOUT_VERSION})", source=source
        )
    default_slots = data.get("slots", DEFAULT_SLOTS)
    roles = data.get("roles", [])
    if not isinstance(roles, list) or not all(isinstance(r, str) and _NAME_RE.match(r) for r in roles):
        raise LayoutError(f"roles must be a list of names, got {roles!r}", source=source)
    if len(set(roles)) != len(roles):
        raise LayoutError("duplicate role in roles", source=source)
    if len(roles) > MAX_ROLES:
        raise LayoutError(f"at most {MAX_ROLES} roles, got {len(roles)}", source=source)
    blocks_decl = data.get("blocks")
    if not isinstance(blocks_decl, dict) or not blocks_decl:
        raise LayoutError("expected a non-empty mapping 'blocks'", source=source)

    _refuse_duplicates(data, "top-level key", None, source)
    _refuse_duplicates(blocks_decl, "block", None, source)
    decls: list[tuple[str, dict]] = list(blocks_decl.items())
    status_fields = data.get("status_fields")
    if roles:
        if not isinstance(status_fields, dict):
            raise LayoutError(
                "roles are declared but status_fields (the status block template) is not", source=source
            )
        for role in roles:
            name = f"status_{role}"
            if name in blocks_decl:
                raise LayoutError(
                    "duplicate block name (generated for the role's status)", name, source=source
                )
            decls.append((name, {"writer": role, "max_age_ms": 1000, "fields": status_fields}))

    blocks: dict[str, BlockSpec] = {}
    for name, decl in decls:
        if not isinstance(decl, dict):
            raise LayoutError(f"expected a mapping, got {decl!r}", name, source=source)
        unknown = sorted(set(decl) - _BLOCK_KEYS)
        if unknown:
            raise LayoutError(
                f"unknown key '{unknown[0]}' (known: {', '.join(sorted(_BLOCK_KEYS))})", name, source=source
            )
        _refuse_duplicates(decl, "key", name, source)
        if isinstance(decl.get("fields"), dict):
            _refuse_duplicates(decl["fields"], "field", name, source)
        if "max_age_ms" not in decl:
            raise LayoutError("missing max_age_ms", name, source=source)
        if "fields" not in decl:
            raise LayoutError("missing fields", name, source=source)
        blocks[name] = build_block_spec(
            name,
            decl["fields"],
            writer=decl.get("writer", ""),
            max_age_ms=decl["max_age_ms"],
            slots=decl.get("slots", default_slots),
            doc=str(decl.get("doc", "")),
            version=version,
            source=source,
        )
    return Layout(version, blocks, tuple(roles), status_fields or {}, source)


def default_layout_path() -> Path:
    """The layout shipped inside the package (the repository's shm_layout.yaml links to it)."""
    return Path(__file__).with_name("shm_layout.yaml")


def load_layout(path: str | Path | None = None) -> Layout:
    """Read and validate a layout file (default: the packaged ``shm_layout.yaml``)."""
    path = Path(path) if path is not None else default_layout_path()
    try:
        text = path.read_text()
    except OSError as e:
        raise LayoutError(f"cannot read layout file: {e.strerror}", source=str(path)) from e
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as e:
        raise LayoutError(f"malformed YAML: {e}", source=str(path)) from e
    return layout_from_dict(data, source=str(path))
