"""One block's declaration turned into bytes: field offsets, slot and total sizes, the layout hash.

:func:`build_block_spec` validates one block (known dtype, positive integer shape, a writer, a
``max_age_ms``) and computes its :class:`BlockSpec`; :mod:`.layout` reads whole layout files.
Any mistake is a :class:`LayoutError` naming the block and the field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from typing import Any

import numpy as np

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
