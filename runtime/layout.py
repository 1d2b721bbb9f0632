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
import hashlib
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

LAYOUT_VERSION = 1
CACHE_LINE = 64
# magic, version, header size, slots, logical size, slot size, hash, writer pid, latest, count, ...
HEADER_SIZE = 256
SLOT_META_SIZE = 64
DEFAULT_SLOTS = 3
MAX_ROLES = 32

DTYPES = {
    name: np.dtype(name)
    for name in (
        "bool",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "float16",
        "float32",
        "float64",
    )
}
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_BLOCK_KEYS = {"writer", "max_age_ms", "slots", "doc", "fields"}
_FIELD_KEYS = {"dtype", "shape", "doc"}


class LayoutError(ValueError):
    """A layout declaration is wrong. ``block`` and ``field`` name where (either may be ``None``)."""

    def __init__(self, message: str, block: str | None = None, field: str | None = None, source: str = ""):
        self.block = block
        self.field = field
        self.source = source
        where = ""
        if block is not None:
            where = f"block '{block}'"
            if field is not None:
                where += f", field '{field}'"
            where += ": "
        prefix = f"{source}: " if source else ""
        super().__init__(f"{prefix}{where}{message}")


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """One array in a slot. ``offset`` is from the start of the slot's data area (after the meta)."""

    name: str
    dtype: np.dtype
    shape: tuple[int, ...]
    offset: int
    doc: str = ""

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) * self.dtype.itemsize


@dataclasses.dataclass(frozen=True)
class BlockSpec:
    """Everything needed to create or attach one block: fields, sizes, freshness, writer, hash."""

    name: str
    writer: str
    max_age_ms: float
    slots: int
    fields: dict[str, FieldSpec]
    doc: str
    version: int
    data_size: int  # bytes of field data in one slot, offsets included (padded to cache lines)
    slot_size: int  # SLOT_META_SIZE + data_size, a multiple of CACHE_LINE
    total_size: int  # HEADER_SIZE + slots * slot_size: the block's logical size
    layout_hash: bytes  # 16 bytes of sha256 over the normalized declaration

    @property
    def payload_bytes(self) -> int:
        """Bytes of field data without padding (what a transport must carry)."""
        return sum(f.nbytes for f in self.fields.values())

    def normalized(self) -> dict[str, Any]:
        """The plain-data declaration this spec was built from (what the hash covers)."""
        return _normalized_block(self.writer, self.max_age_ms, self.slots, self.fields, self.version)


def _normalized_block(writer, max_age_ms, slots, fields, version) -> dict[str, Any]:
    return {
        "version": version,
        "writer": writer,
        "max_age_ms": float(max_age_ms),
        "slots": int(slots),
        "fields": [[f.name, f.dtype.name, list(f.shape)] for f in fields.values()],
    }


def _round_up(n: int, to: int) -> int:
    return (n + to - 1) // to * to


def build_block_spec(
    name: str,
    fields: list[tuple[str, str, tuple[int, ...]]] | dict[str, Any],
    *,
    writer: str,
    max_age_ms: float,
    slots: int = DEFAULT_SLOTS,
    doc: str = "",
    version: int = LAYOUT_VERSION,
    source: str = "",
) -> BlockSpec:
    """Validate one block declaration and compute its offsets.

    ``fields`` is either a list of ``(name, dtype, shape)`` or the YAML mapping
    ``{name: {dtype: ..., shape: [...]}}``. Fields keep their declared order; each starts on a
    cache line so a field never shares a line with the next and copies start aligned.
    """
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise LayoutError(f"bad block name {name!r} (expected lower-case letters, digits, _)", source=source)
    if not isinstance(writer, str) or not writer:
        raise LayoutError("missing writer (the one role that writes this block)", name, source=source)
    if isinstance(max_age_ms, bool) or not isinstance(max_age_ms, (int, float)) or max_age_ms <= 0:
        raise LayoutError(f"max_age_ms must be a positive number, got {max_age_ms!r}", name, source=source)
    if isinstance(slots, bool) or not isinstance(slots, int) or not 2 <= slots <= 64:
        raise LayoutError(f"slots must be an integer in 2..64, got {slots!r}", name, source=source)

    items: list[tuple[str, Any, Any, str]] = []
    if isinstance(fields, dict):
        for fname, fdecl in fields.items():
            if not isinstance(fdecl, dict):
                raise LayoutError(
                    f"expected a mapping with dtype and shape, got {fdecl!r}", name, fname, source
                )
            unknown = sorted(set(fdecl) - _FIELD_KEYS)
            if unknown:
                raise LayoutError(
                    f"unknown key '{unknown[0]}' (known: dtype, shape, doc)", name, fname, source
                )
            if "dtype" not in fdecl:
                raise LayoutError("missing dtype", name, fname, source)
            if "shape" not in fdecl:
                raise LayoutError("missing shape (use [] for a scalar)", name, fname, source)
            items.append((fname, fdecl["dtype"], fdecl["shape"], str(fdecl.get("doc", ""))))
    elif isinstance(fields, (list, tuple)):
        seen = set()
        for fname, dt, shape in fields:
            if fname in seen:
                raise LayoutError("duplicate field name", name, fname, source)
            seen.add(fname)
            items.append((fname, dt, shape, ""))
    else:
        raise LayoutError(f"fields must be a mapping, got {type(fields).__name__}", name, source=source)
    if not items:
        raise LayoutError("a block needs at least one field", name, source=source)

    specs: dict[str, FieldSpec] = {}
    offset = 0
    for fname, dt, shape, fdoc in items:
        if not isinstance(fname, str) or not _NAME_RE.match(fname):
            raise LayoutError(f"bad field name {fname!r}", name, str(fname), source)
        if isinstance(dt, np.dtype):
            dt = dt.name
        if dt not in DTYPES:
            raise LayoutError(f"unknown dtype {dt!r} (known: {', '.join(DTYPES)})", name, fname, source)
        if isinstance(shape, int) and not isinstance(shape, bool):
            shape = [shape]
        if not isinstance(shape, (list, tuple)) or not all(
            isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in shape
        ):
            raise LayoutError(
                f"bad shape {shape!r} (expected a list of positive integers, [] for a scalar)",
                name,
                fname,
                source,
            )
        dtype, dims = DTYPES[dt], tuple(int(d) for d in shape)
        nbytes = int(np.prod(dims, dtype=np.int64)) * dtype.itemsize
        # arrays start on a cache line (aligned copies, no line shared with the next field);
        # small fields pack on 8 bytes so a status block stays a few lines long
        offset = _round_up(offset, CACHE_LINE if nbytes >= CACHE_LINE else 8)
        specs[fname] = FieldSpec(fname, dtype, dims, offset, fdoc)
        offset += nbytes

    data_size = _round_up(max(offset, 1), CACHE_LINE)
    slot_size = SLOT_META_SIZE + data_size
    normalized = _normalized_block(writer, max_age_ms, slots, specs, version)
    digest = hashlib.sha256(json.dumps(normalized, sort_keys=True).encode()).digest()[:16]
    return BlockSpec(
        name=name,
        writer=writer,
        max_age_ms=float(max_age_ms),
        slots=slots,
        fields=specs,
        doc=doc,
        version=version,
        data_size=data_size,
        slot_size=slot_size,
        total_size=HEADER_SIZE + slots * slot_size,
        layout_hash=digest,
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
