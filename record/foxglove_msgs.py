"""Viewer channels: snapshots converted to Foxglove's well-known schemas, protobuf-encoded.

The message classes come from ``foxglove_schemas_protobuf`` (Foxglove's own compiled schemas), and
each channel's schema record is the ``FileDescriptorSet`` of its message, so Foxglove opens the
file as it is. Which viewer channels a block feeds:

==================  =========================  ==============================================
block               topic                      schema
==================  =========================  ==============================================
camera_raw          /camera/fisheye            foxglove.CompressedImage (JPEG)
r1_action           /camera/windows            foxglove.ImageAnnotations (5 windows, chosen bold)
r1_observation      /observation/fused         foxglove.RawImage (rgb8, the chosen window fused)
attention_heatmap   /attention/heatmap         foxglove.RawImage (mono8)
robot_state         /rover/pose, /tf, /goal    foxglove.PoseInFrame, FrameTransform, PoseInFrame
lidar_scan          /lidar                     foxglove.LaserScan (frame base_link)
world_truth         /pedestrians               foxglove.SceneUpdate (spheres + goal cylinder)
==================  =========================  ==============================================
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
from foxglove_schemas_protobuf import (
    Color_pb2,
    CompressedImage_pb2,
    CylinderPrimitive_pb2,
    FrameTransform_pb2,
    ImageAnnotations_pb2,
    LaserScan_pb2,
    Point2_pb2,
    PointsAnnotation_pb2,
    Pose_pb2,
    PoseInFrame_pb2,
    Quaternion_pb2,
    RawImage_pb2,
    SceneEntity_pb2,
    SceneUpdate_pb2,
    SpherePrimitive_pb2,
    Vector3_pb2,
)
from google.protobuf import descriptor_pb2, timestamp_pb2
from google.protobuf.message import Message

from .blocks_io import Captured
from .views import lidar_angles, window_outlines_px

WORLD, BASE = "world", "base_link"
PED_RADIUS_M = 0.3


def file_descriptor_set(message_class: type[Message]) -> bytes:
    """The serialized FileDescriptorSet of a message's file and everything it imports."""
    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_class.DESCRIPTOR.file)
    return fds.SerializeToString()


def _stamp(ns: int) -> timestamp_pb2.Timestamp:
    return timestamp_pb2.Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _quat_yaw(yaw_rad: float) -> Quaternion_pb2.Quaternion:
    return Quaternion_pb2.Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def _pose(x: float, y: float, z: float = 0.0, yaw_rad: float = 0.0) -> Pose_pb2.Pose:
    return Pose_pb2.Pose(position=Vector3_pb2.Vector3(x=x, y=y, z=z), orientation=_quat_yaw(yaw_rad))


def _color(r: float, g: float, b: float, a: float = 1.0) -> Color_pb2.Color:
    return Color_pb2.Color(r=r, g=g, b=b, a=a)


def compressed_image(rgb: np.ndarray, stamp_ns: int, frame_id: str, quality: int = 80):
    ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return CompressedImage_pb2.CompressedImage(
        timestamp=_stamp(stamp_ns), frame_id=frame_id, data=jpg.tobytes(), format="jpeg"
    )


def raw_image(img: np.ndarray, stamp_ns: int, frame_id: str) -> RawImage_pb2.RawImage:
    img = np.ascontiguousarray(img, np.uint8)
    h, w = img.shape[:2]
    channels = 1 if img.ndim == 2 else img.shape[2]
    return RawImage_pb2.RawImage(
        timestamp=_stamp(stamp_ns),
        frame_id=frame_id,
        width=w,
        height=h,
        encoding="mono8" if channels == 1 else "rgb8",
        step=w * channels,
        data=img.tobytes(),
    )


def window_annotations(selected: int, stamp_ns: int) -> ImageAnnotations_pb2.ImageAnnotations:
    points = []
    for i, outline in enumerate(window_outlines_px()):
        chosen = i == selected
        points.append(
            PointsAnnotation_pb2.PointsAnnotation(
                timestamp=_stamp(stamp_ns),
                type=PointsAnnotation_pb2.PointsAnnotation.LINE_LOOP,
                points=[Point2_pb2.Point2(x=float(u), y=float(v)) for u, v in outline],
                outline_color=_color(1.0, 0.8, 0.0) if chosen else _color(0.6, 0.6, 0.6, 0.7),
                thickness=4.0 if chosen else 1.5,
            )
        )
    return ImageAnnotations_pb2.ImageAnnotations(points=points)


def _robot_state(s: Captured, stamp_ns: int) -> list[tuple[str, Message]]:
    x, y, z, _, _, yaw = (float(v) for v in s.fields["pose"])
    gx, gy = (float(v) for v in s.fields["goal_xy"])
    tf = FrameTransform_pb2.FrameTransform(
        timestamp=_stamp(stamp_ns),
        parent_frame_id=WORLD,
        child_frame_id=BASE,
        translation=Vector3_pb2.Vector3(x=x, y=y, z=z),
        rotation=_quat_yaw(yaw),
    )
    pose = PoseInFrame_pb2.PoseInFrame(timestamp=_stamp(stamp_ns), frame_id=WORLD, pose=_pose(x, y, z, yaw))
    goal = PoseInFrame_pb2.PoseInFrame(timestamp=_stamp(stamp_ns), frame_id=WORLD, pose=_pose(gx, gy))
    return [("/rover/pose", pose), ("/tf", tf), ("/goal", goal)]


def _lidar(s: Captured, stamp_ns: int) -> list[tuple[str, Message]]:
    ranges = s.fields["ranges_m"].astype(np.float64)
    start, end = lidar_angles(ranges.size)
    scan = LaserScan_pb2.LaserScan(
        timestamp=_stamp(stamp_ns), frame_id=BASE, pose=_pose(0.0, 0.0), start_angle=start, end_angle=end,
        ranges=ranges.tolist(),
    )  # fmt: skip
    return [("/lidar", scan)]


def _world_truth(s: Captured, stamp_ns: int) -> list[tuple[str, Message]]:
    n = int(s.fields["ped_count"])
    entities = []
    for k in range(n):
        px, py = (float(v) for v in s.fields["ped_xy"][k])
        sphere = SpherePrimitive_pb2.SpherePrimitive(
            pose=_pose(px, py, 0.9),
            size=Vector3_pb2.Vector3(x=2 * PED_RADIUS_M, y=2 * PED_RADIUS_M, z=1.8),
            color=_color(0.9, 0.2, 0.2, 0.9),
        )
        entities.append(
            SceneEntity_pb2.SceneEntity(
                timestamp=_stamp(stamp_ns), frame_id=WORLD, id=f"pedestrian_{k + 1}", spheres=[sphere]
            )
        )
    gx, gy = (float(v) for v in s.fields["goal_xy"])
    goal = CylinderPrimitive_pb2.CylinderPrimitive(
        pose=_pose(gx, gy, 0.05),
        size=Vector3_pb2.Vector3(x=0.6, y=0.6, z=0.1),
        color=_color(0.1, 0.8, 0.2, 0.8),
    )
    entities.append(SceneEntity_pb2.SceneEntity(timestamp=_stamp(stamp_ns), frame_id=WORLD, id="goal",
                                                cylinders=[goal]))  # fmt: skip
    return [("/pedestrians", SceneUpdate_pb2.SceneUpdate(entities=entities))]


def _heatmap(s: Captured, stamp_ns: int) -> list[tuple[str, Message]]:
    heat = np.clip(s.fields["heatmap"], 0.0, 1.0)
    return [("/attention/heatmap", raw_image((heat * 255).astype(np.uint8), stamp_ns, "center_window"))]


CONVERTERS: dict[str, Callable[[Captured, int], list[tuple[str, Message]]]] = {
    "camera_raw": lambda s, t: [("/camera/fisheye", compressed_image(s.fields["rgb"], t, "fisheye"))],
    "r1_action": lambda s, t: [("/camera/windows", window_annotations(int(s.fields["vis_window"]), t))],
    "r1_observation": lambda s, t: [("/observation/fused", raw_image(s.fields["fused_image"], t, "window"))],
    "attention_heatmap": _heatmap,
    "robot_state": _robot_state,
    "lidar_scan": _lidar,
    "world_truth": _world_truth,
}
# topic -> message class: the channels' schemas
TOPIC_SCHEMAS: dict[str, type[Message]] = {
    "/camera/fisheye": CompressedImage_pb2.CompressedImage,
    "/camera/windows": ImageAnnotations_pb2.ImageAnnotations,
    "/observation/fused": RawImage_pb2.RawImage,
    "/attention/heatmap": RawImage_pb2.RawImage,
    "/rover/pose": PoseInFrame_pb2.PoseInFrame,
    "/tf": FrameTransform_pb2.FrameTransform,
    "/goal": PoseInFrame_pb2.PoseInFrame,
    "/lidar": LaserScan_pb2.LaserScan,
    "/pedestrians": SceneUpdate_pb2.SceneUpdate,
}


def viewer_messages(snap: Captured, stamp_ns: int) -> list[tuple[str, Message]]:
    """(topic, message) pairs for one snapshot; none for blocks without a viewer channel or invalid."""
    conv = CONVERTERS.get(snap.block)
    if conv is None or not snap.valid:
        return []
    return conv(snap, stamp_ns)
