"""The MCAP file of a recording: writing (channels, metadata, drops) and tolerant reading.

Written with the ``mcap`` library: chunked (``chunk_size``, default 1 MiB; a chunk goes to the file
as soon as it is full, and at least every ``flush_s``), compressed per chunk (``lz4`` by default:
zstd costs more CPU than the recorder's budget on two cores). Metadata record ``avsn.run`` holds
the run id, clock, run config and layout (JSON); ``avsn.recording`` at the end the written and
dropped counts. A JSON channel ``/avsn/recorder`` repeats the counts every second, so that a
recording cut short still says what it lost.

Reading goes through the MCAP records in file order (``mcap.stream_reader.StreamReader``), which
also works on a file whose writer was killed: everything up to the last complete chunk is read,
and :attr:`Recording.truncated` says the rest was lost.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import struct
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from avsn.runtime.layout import BlockSpec

from . import envelope
from .blocks_io import Captured
from .foxglove_msgs import TOPIC_SCHEMAS, file_descriptor_set

PROFILE = "avsn"
RECORDER_TOPIC = "/avsn/recorder"
COMPRESSION = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}


class RecordingError(ValueError):
    """A file is not a readable AVSN recording (names the file and what is wrong)."""


class RecordingWriter:
    """One open recording. Not thread-safe: one thread writes."""

    def __init__(self, path: str | Path, run_info: dict, compression: str = "lz4",
                 chunk_size: int = 1 << 20, flush_s: float = 1.0):  # fmt: skip
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(COMPRESSION)}, got {compression!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 (closed in finish)
        self._w = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSION[compression])
        self._w.start(profile=PROFILE, library="avsn-record")
        self._w.add_metadata("avsn.run", {k: json.dumps(v) for k, v in run_info.items()})
        self._exact: dict[str, int] = {}
        self._viewer: dict[str, int] = {}
        self._status = self._w.register_channel(RECORDER_TOPIC, "json", schema_id=0)
        self.flush_s = flush_s
        self._last_flush = time.monotonic()
        self.written: collections.Counter[str] = collections.Counter()

    def add_block(self, spec: BlockSpec) -> None:
        self._exact[spec.name] = self._w.register_channel(
            envelope.exact_topic(spec.name), envelope.MESSAGE_ENCODING, schema_id=0,
            metadata=envelope.channel_metadata(spec),
        )  # fmt: skip

    def _viewer_channel(self, topic: str) -> int:
        if topic not in self._viewer:
            cls = TOPIC_SCHEMAS[topic]
            schema = self._w.register_schema(cls.DESCRIPTOR.full_name, "protobuf", file_descriptor_set(cls))
            self._viewer[topic] = self._w.register_channel(topic, "protobuf", schema_id=schema)
        return self._viewer[topic]

    def write_exact(self, snap: Captured, log_ns: int) -> None:
        self._w.add_message(self._exact[snap.block], log_ns, envelope.encode(snap), log_ns, sequence=snap.seq)
        self.written[snap.block] += 1
        self._maybe_flush()

    def write_viewer(self, topic: str, message, log_ns: int) -> None:
        self._w.add_message(self._viewer_channel(topic), log_ns, message.SerializeToString(), log_ns)

    def write_status(self, counts: dict, log_ns: int) -> None:
        self._w.add_message(self._status, log_ns, json.dumps(counts).encode(), log_ns)

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self.flush_s:
            self._w.flush()  # the open chunk to the file: a killed run loses at most flush_s
            self._last_flush = now

    def finish(self, summary: dict) -> None:
        self._w.add_metadata("avsn.recording", {k: json.dumps(v) for k, v in summary.items()})
        self._w.finish()
        self._file.close()


@dataclasses.dataclass
class ChannelInfo:
    topic: str
    message_encoding: str
    schema: str
    metadata: dict[str, str]
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None


class Recording:
    """A recording on disk, read in file order; tolerant of a file cut short."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingError(f"{self.path}: no such file")
        self.truncated = False
        self.metadata: dict[str, dict] = {}
        self.channels: dict[int, ChannelInfo] = {}

    def records(self) -> Iterator[tuple[Channel, Message]]:
        """(channel, message) of every message in file order; stops quietly at a truncated tail."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with open(self.path, "rb") as f:
            try:
                for rec in StreamReader(f).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                        if rec.id not in self.channels:
                            schema = schemas[rec.schema_id].name if rec.schema_id in schemas else ""
                            self.channels[rec.id] = ChannelInfo(
                                rec.topic, rec.message_encoding, schema, dict(rec.metadata)
                            )
                    elif isinstance(rec, Metadata):
                        self.metadata[rec.name] = {k: json.loads(v) for k, v in rec.metadata.items()}
                    elif isinstance(rec, Message):
                        yield channels[rec.channel_id], rec
            except (EndOfFile, McapError, struct.error) as e:  # struct.error: a record cut inside a field
                if isinstance(e, McapError) and not isinstance(e, EndOfFile) and not channels:
                    raise RecordingError(f"{self.path}: not an MCAP file ({e})") from e
                self.truncated = True

    def scan(self) -> Recording:
        """Read the whole file once: channels with counts and times, metadata, truncation."""
        for ch, msg in self.records():
            info = self.channels[ch.id]
            info.count += 1
            info.first_ns = msg.log_time if info.first_ns is None else min(info.first_ns, msg.log_time)
            info.last_ns = msg.log_time if info.last_ns is None else max(info.last_ns, msg.log_time)
        return self

    def snapshots(self, blocks: Iterable[str] | None = None, start_ns: int | None = None,
                  end_ns: int | None = None) -> Iterator[Captured]:  # fmt: skip
        """The exact snapshots of ``blocks`` (default: all) in file order, optionally in a time range."""
        wanted = None if blocks is None else set(blocks)
        declared: dict[int, list] = {}
        for ch, msg in self.records():
            block = envelope.block_of_topic(ch.topic)
            if block is None or (wanted is not None and block not in wanted):
                continue
            if (start_ns is not None and msg.log_time < start_ns) or (
                end_ns is not None and msg.log_time > end_ns
            ):
                continue
            if ch.id not in declared:
                declared[ch.id] = envelope.fields_of_metadata(dict(ch.metadata))
            yield envelope.decode(msg.data, declared[ch.id], block)

    def run_info(self) -> dict:
        """The ``avsn.run`` metadata (read from the start of the file)."""
        if "avsn.run" not in self.metadata:
            for _ in self.records():
                if "avsn.run" in self.metadata:
                    break
        if "avsn.run" not in self.metadata:
            raise RecordingError(f"{self.path}: no 'avsn.run' metadata (not an AVSN recording?)")
        return self.metadata["avsn.run"]
