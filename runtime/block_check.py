"""The checks a block write passes before shared memory is touched (fields, dtypes, shapes)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import BlockError


class BlockWriteError(BlockError, ValueError):
    """A write was refused (missing/extra field, wrong dtype or shape); the block is unchanged."""


def checked_fields(spec, wlayout, data: dict[str, Any] | None, valid: bool) -> list[np.ndarray]:
    """The arrays to copy into a slot, in field order; :class:`BlockWriteError` names what is wrong."""
    name = spec.name
    if data is None:
        if valid:
            raise BlockWriteError(f"block '{name}': data=None is only allowed with valid=False")
        return []
    if not isinstance(data, dict):
        raise BlockWriteError(f"block '{name}': expected a dict of fields, got {type(data).__name__}")
    out = []
    for fname, dtype, shape in wlayout:
        try:
            value = data[fname]
        except KeyError:
            raise BlockWriteError(f"block '{name}': missing field '{fname}'") from None
        if type(value) is np.ndarray and value.dtype == dtype and value.shape == shape:
            out.append(value)  # the fast path: an array of the declared dtype and shape
            continue
        if isinstance(value, (np.ndarray, np.generic)):
            if value.dtype != dtype:
                raise BlockWriteError(
                    f"block '{name}', field '{fname}': dtype {value.dtype}, expected {dtype}"
                )
            arr = np.asarray(value)
        else:
            arr = _from_python(value, spec.fields[fname], name)
        if arr.shape != shape:
            raise BlockWriteError(f"block '{name}', field '{fname}': shape {arr.shape}, expected {shape}")
        out.append(arr)
    if len(data) != len(out):
        extra = next(k for k in data if k not in spec.fields)
        raise BlockWriteError(f"block '{name}': unknown field '{extra}'")
    return out


def _from_python(value: Any, f, block: str) -> np.ndarray:
    """Python scalars / lists for convenience, refused when they do not fit the field's dtype."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as e:
        raise BlockWriteError(f"block '{block}', field '{f.name}': cannot convert {value!r}") from e
    kind, want = arr.dtype.kind, f.dtype.kind
    ok = (want == "b" and kind == "b") or (want in "iu" and kind in "iub") or (want == "f" and kind in "iuf")
    if not ok:
        raise BlockWriteError(f"block '{block}', field '{f.name}': {arr.dtype} value, expected {f.dtype}")
    converted = arr.astype(f.dtype)
    if want in "iu" and not np.array_equal(converted, arr):
        raise BlockWriteError(f"block '{block}', field '{f.name}': {value!r} does not fit {f.dtype}")
    return converted
