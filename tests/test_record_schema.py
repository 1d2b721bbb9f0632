"""The viewer channels: every message is a valid instance of Foxglove's own schema definition
(``foxglove_schemas_protobuf``, the compiled well-known schemas), and the schema record stored in
the file is that definition, so Foxglove (or any protobuf reader) decodes the file as it is."""

from __future__ import annotations

import math

import cv2
import foxglove_schemas_protobuf
import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, unknown_fields
from mcap.reader import make_reader
from record_helpers import pipeline_snapshot

from avsn.record.foxglove_msgs import CONVERTERS, TOPIC_SCHEMAS, viewer_messages
from avsn.record.mcap_file import RecordingWriter
from avsn.record.views import window_outlines_px

PACKAGE_CLASSES = {  # the package's own classes, looked up by the schema name the file declares
    name: getattr(getattr(foxglove_schemas_protobuf, f"{name}_pb2"), name)
    for name in ("CompressedImage", "RawImage", "ImageAnnotations", "PoseInFrame", "FrameTransform",
                 "LaserScan", "SceneUpdate")
}  # fmt: skip


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("schema") / "viewer.mcap"
    rng = np.random.default_rng(0)
    w = RecordingWriter(path, {"run_id": "schema"})
    snaps = {}
    for block in CONVERTERS:
        snaps[block] = pipeline_snapshot(block, 3, rng)
        for topic, msg in viewer_messages(snaps[block], 1_700_000_000_123_456_789):
            w.write_viewer(topic, msg, 1_700_000_000_123_456_789)
    w.finish({})
    with open(path, "rb") as f:
        messages = [(s, c, m) for s, c, m in make_reader(f).iter_messages()]  # mcap's own reader
    return snaps, messages


def _class_from_file_schema(schema):
    """A message class built only from the schema record in the file (what Foxglove does)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)), fds


def test_every_viewer_topic_is_written(recorded):
    _, messages = recorded
    assert {c.topic for _, c, _ in messages} == set(TOPIC_SCHEMAS)


def test_messages_validate_against_foxglove_schemas(recorded):
    _, messages = recorded
    for schema, channel, message in messages:
        assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
        short = schema.name.removeprefix("foxglove.")
        assert schema.name.startswith("foxglove.") and short in PACKAGE_CLASSES, schema.name
        package_cls = PACKAGE_CLASSES[short]
        # the stored definition is the package's, byte for byte
        file_cls, fds = _class_from_file_schema(schema)
        stored = next(fd for fd in fds.file if fd.name == package_cls.DESCRIPTOR.file.name)
        reference = descriptor_pb2.FileDescriptorProto()
        package_cls.DESCRIPTOR.file.CopyToProto(reference)
        assert stored == reference, schema.name
        for cls in (package_cls, file_cls):
            msg = cls.FromString(message.data)
            assert msg.IsInitialized()
            assert len(unknown_fields.UnknownFieldSet(msg)) == 0, (
                f"{channel.topic}: fields outside {schema.name}"
            )
            assert msg.SerializeToString(deterministic=True) == package_cls.FromString(
                message.data
            ).SerializeToString(deterministic=True)


def _decoded(messages, topic):
    schema, _, message = next((s, c, m) for s, c, m in messages if c.topic == topic)
    return PACKAGE_CLASSES[schema.name.removeprefix("foxglove.")].FromString(message.data)


def test_viewer_messages_carry_the_snapshot(recorded):
    snaps, messages = recorded
    img = _decoded(messages, "/camera/fisheye")
    assert img.format == "jpeg" and img.timestamp.seconds == 1_700_000_000
    rgb = cv2.cvtColor(cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert rgb.shape == (640, 640, 3)
    assert np.abs(rgb.astype(int) - snaps["camera_raw"].fields["rgb"]).mean() < 60  # JPEG of noise is lossy
    fused = _decoded(messages, "/observation/fused")
    assert (fused.width, fused.height, fused.encoding, fused.step) == (96, 96, "rgb8", 288)
    assert fused.data == snaps["r1_observation"].fields["fused_image"].tobytes()
    pose = _decoded(messages, "/rover/pose")
    assert (pose.pose.position.x, pose.pose.position.y) == (1.0, -2.0)
    assert math.isclose(2 * math.atan2(pose.pose.orientation.z, pose.pose.orientation.w), 0.7)
    scan = _decoded(messages, "/lidar")
    assert len(scan.ranges) == 306 and scan.frame_id == "base_link"
    assert np.allclose(scan.ranges, snaps["lidar_scan"].fields["ranges_m"])
    assert math.isclose(scan.start_angle, -math.pi)
    scene = _decoded(messages, "/pedestrians")
    assert sorted(e.id for e in scene.entities) == ["goal", "pedestrian_1", "pedestrian_2"]
    windows = _decoded(messages, "/camera/windows")
    assert len(windows.points) == 5
    thick = [p.thickness for p in windows.points]
    assert thick.index(max(thick)) == 3  # r1_action's vis_window is highlighted


def test_window_outlines_surround_their_window_centres():
    # the centre of window k's outline lies left-to-right in order, the centre one at the image centre
    centres = [o.mean(axis=0) for o in window_outlines_px()]
    us = [c[0] for c in centres]
    assert us == sorted(us) or us == sorted(us, reverse=True)
    assert np.allclose(centres[2], [319.5, 319.5], atol=2.0)
