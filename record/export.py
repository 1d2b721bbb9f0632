"""Channel -> images: PNG frames or a video file (cv2), for ``avsn-record export``."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
from foxglove_schemas_protobuf import CompressedImage_pb2, RawImage_pb2

from . import envelope
from .mcap_file import Recording, RecordingError

VIDEO_SUFFIXES = {".mp4": "mp4v", ".avi": "MJPG"}


def _to_bgr(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.dtype != np.uint8:  # float maps (depth, heatmap): scaled to 0..255 by their own range
        lo, hi = float(np.nanmin(img)), float(np.nanmax(img))
        img = ((img - lo) / (hi - lo) * 255 if hi > lo else np.zeros_like(img)).astype(np.uint8)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    return cv2.cvtColor(img, cv2.COLOR_RGB2BGR)


def image_field(declared: list, field: str | None, block: str) -> str:
    """The field to export: the one named, else the first image-like array (H,W[,3])."""
    names = [n for n, _, _ in declared]
    if field is not None:
        if field not in names:
            raise RecordingError(f"block '{block}' has no field '{field}' (fields: {', '.join(names)})")
        return field
    for name, _, shape in declared:
        if len(shape) == 2 or (len(shape) == 3 and shape[2] == 3):
            return name
    raise RecordingError(f"block '{block}' has no image-like field; name one with --field")


def frames(rec: Recording, channel: str, field: str | None = None) -> Iterator[np.ndarray]:
    """BGR images of a channel: a viewer image topic, or a block name / exact topic with a field."""
    topic = channel if channel.startswith("/") else envelope.exact_topic(channel)
    block = envelope.block_of_topic(topic)
    chosen = None
    found = False
    for ch, msg in rec.records():
        if ch.topic != topic:
            continue
        found = True
        if block is not None:
            declared = envelope.fields_of_metadata(dict(ch.metadata))
            chosen = chosen or image_field(declared, field, block)
            yield _to_bgr(envelope.decode(msg.data, declared, block).fields[chosen])
        elif ch.message_encoding == "protobuf" and rec.channels[ch.id].schema == "foxglove.CompressedImage":
            m = CompressedImage_pb2.CompressedImage.FromString(msg.data)
            yield cv2.imdecode(np.frombuffer(m.data, np.uint8), cv2.IMREAD_COLOR)
        elif ch.message_encoding == "protobuf" and rec.channels[ch.id].schema == "foxglove.RawImage":
            m = RawImage_pb2.RawImage.FromString(msg.data)
            c = 1 if m.encoding == "mono8" else 3
            yield _to_bgr(np.frombuffer(m.data, np.uint8).reshape(m.height, m.width, c).squeeze())
        else:
            raise RecordingError(f"channel {topic} is not an image channel")
    if not found:
        raise RecordingError(f"{rec.path}: no channel {topic}")


def export(rec: Recording, channel: str, out: str | Path, field: str | None = None, fps: float = 10.0) -> int:
    """Write the channel's images to ``out``: a folder of PNGs, or a .mp4/.avi video. Returns the count."""
    out = Path(out)
    n = 0
    if out.suffix.lower() in VIDEO_SUFFIXES:
        out.parent.mkdir(parents=True, exist_ok=True)
        video = None
        try:
            for img in frames(rec, channel, field):
                if video is None:
                    h, w = img.shape[:2]
                    fourcc = cv2.VideoWriter_fourcc(*VIDEO_SUFFIXES[out.suffix.lower()])
                    video = cv2.VideoWriter(str(out), fourcc, fps, (w, h))
                    if not video.isOpened():
                        raise RecordingError(f"cv2 cannot write the video {out}")
                video.write(img)
                n += 1
        finally:
            if video is not None:
                video.release()
        return n
    out.mkdir(parents=True, exist_ok=True)
    for img in frames(rec, channel, field):
        cv2.imwrite(str(out / f"frame_{n:06d}.png"), img)
        n += 1
    return n
