"""The exact channel of a block: one msgpack message per snapshot, carrying the raw field bytes.

A message is ``{"seq", "capture_ns", "publish_ns", "frame_id", "valid", "fields": {name: bytes}}``;
the dtype and shape of every field live once in the channel's metadata (``fields`` as JSON, plus
the block's layout hash), so a replay rebuilds the arrays bit for bit and refuses a recording made
from another declaration of the block.
"""

from __future__ import annotations

import json

import msgpack
import numpy as np

from avsn.runtime.layout import BlockSpec

from .blocks_io import Captured

EXACT_PREFIX = "/avsn/block/"  # topic of the exact channel of block B: /avsn/block/B
MESSAGE_ENCODING = "msgpack"


class EnvelopeError(ValueError):
    """An exact-channel message does not fit its channel's declaration."""


def exact_topic(block: str) -> str:
    return EXACT_PREFIX + block


def block_of_topic(topic: str) -> str | None:
    return topic[len(EXACT_PREFIX) :] if topic.startswith(EXACT_PREFIX) else None


def channel_metadata(spec: BlockSpec) -> dict[str, str]:
    """MCAP channel metadata (string -> string) declaring the block's fields."""
    fields = [[f.name, f.dtype.str, list(f.shape)] for f in spec.fields.values()]
    return {
        "avsn.block": spec.name,
        "avsn.writer": spec.writer,
        "avsn.layout_hash": spec.layout_hash.hex(),
        "avsn.fields": json.dumps(fields),
    }


def fields_of_metadata(metadata: dict[str, str]) -> list[tuple[str, np.dtype, tuple[int, ...]]]:
    try:
        return [(n, np.dtype(d), tuple(s)) for n, d, s in json.loads(metadata["avsn.fields"])]
    except (KeyError, ValueError, TypeError) as e:
        raise EnvelopeError(f"channel metadata has no valid 'avsn.fields' ({e})") from e


def encode(snap: Captured) -> bytes:
    """The msgpack envelope of one snapshot (field bytes in C order, no dtype conversion)."""
    fields = {k: np.ascontiguousarray(v).data for k, v in snap.fields.items()}
    return msgpack.packb(
        {
            "seq": snap.seq,
            "capture_ns": snap.capture_ns,
            "publish_ns": snap.publish_ns,
            "frame_id": snap.frame_id,
            "valid": snap.valid,
            "fields": fields,
        },
        use_bin_type=True,
    )


def decode(data: bytes, declared: list[tuple[str, np.dtype, tuple[int, ...]]], block: str) -> Captured:
    """An envelope back to a :class:`Captured` with arrays of the declared dtype and shape."""
    msg = msgpack.unpackb(data, raw=False)
    raw = msg["fields"]
    if set(raw) != {n for n, _, _ in declared}:
        raise EnvelopeError(f"block '{block}': message fields {sorted(raw)} != declared fields")
    fields = {}
    for name, dtype, shape in declared:
        buf = raw[name]
        want = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        if len(buf) != want:
            raise EnvelopeError(f"block '{block}', field '{name}': {len(buf)} bytes, expected {want}")
        fields[name] = np.frombuffer(buf, dtype=dtype).reshape(shape)
    return Captured(
        block, msg["seq"], msg["capture_ns"], msg["publish_ns"], msg["frame_id"], bool(msg["valid"]), fields
    )
