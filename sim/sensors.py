"""Rendered and ray-cast sensors: pinhole windows, the synthesized fisheye, the planar LiDAR.

- :meth:`Cameras.render_window` is the fast path: one pinhole render with
  exactly the intrinsics of a rectified window (camera_model), z-depth.
- :meth:`Cameras.render_fisheye` renders five cube faces (front full, four side
  faces only over their forward half) and remaps them into the equidistant
  640 x 640 fisheye with range along the ray (paper section 3.4).
- :func:`lidar_scan` casts the 306-beam full-azimuth planar scan (section 3.6).
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from avsn import camera_model as cm
from avsn.quiet_pybullet import import_pybullet
from avsn.sim.config import CameraConfig, LidarConfig
from avsn.sim.scene import RAY_MASK_WORLD

p = import_pybullet()  # without its "pybullet build time" banner on stdout


@dataclasses.dataclass
class Image:
    rgb: np.ndarray  # uint8 [H,W,3]
    depth_m: np.ndarray  # float32 [H,W]: z-depth for windows, range along the ray for the fisheye
    person_id: np.ndarray  # uint8 [H,W]


@dataclasses.dataclass(frozen=True)
class Light:
    """TinyRenderer lighting for one render (data generation varies it; None keeps pybullet's own).

    ``direction`` points from the scene towards the light, in the world frame.
    """

    direction: tuple[float, float, float] = (1.0, 1.0, 3.0)
    ambient: float = 0.6
    diffuse: float = 0.35
    specular: float = 0.05

    def render_kwargs(self) -> dict:
        return {
            "lightDirection": [float(c) for c in self.direction],
            "lightAmbientCoeff": float(self.ambient),
            "lightDiffuseCoeff": float(self.diffuse),
            "lightSpecularCoeff": float(self.specular),
        }


@dataclasses.dataclass(frozen=True)
class _Face:
    axis: np.ndarray  # optical axis in the body frame
    up: np.ndarray  # image up in the body frame
    tans: tuple[float, float, float, float]  # frustum (left, right, bottom, top) in tan units


_X, _Y, _Z = np.eye(3)
FACES = (
    _Face(_X, _Z, (-1.0, 1.0, -1.0, 1.0)),  # front
    _Face(_Y, _Z, (0.0, 1.0, -1.0, 1.0)),  # left: forward half is the right half of its image
    _Face(-_Y, _Z, (-1.0, 0.0, -1.0, 1.0)),  # right
    _Face(_Z, -_X, (-1.0, 1.0, -1.0, 0.0)),  # up: forward half is the lower half
    _Face(-_Z, _X, (-1.0, 1.0, 0.0, 1.0)),  # down
)


def _face_size(face: _Face, f_px: float) -> tuple[int, int]:
    l, r, b, t = face.tans
    return round((r - l) * f_px), round((t - b) * f_px)


class Cameras:
    """Renders from a camera pose given as (eye [3], body rotation [3,3]) in world coordinates."""

    def __init__(self, client: int, cfg: CameraConfig, person_lut: np.ndarray, sky_rgb=(0.7, 0.8, 0.92)):
        self.client = client
        self.cfg = cfg
        self.person_lut = person_lut
        self.sky = np.array([int(255 * c) for c in sky_rgb], dtype=np.uint8)
        self.renderer = p.ER_TINY_RENDERER if cfg.renderer == "tiny" else p.ER_BULLET_HARDWARE_OPENGL
        self.window_proj = p.computeProjectionMatrixFOV(cm.WINDOW_FOV_DEG, 1.0, cfg.near_m, cfg.far_m)
        # cube-face focal lengths (px per tan unit), whole pixels so face sizes are exact
        front = float(max(8, round(cm.FISHEYE_F_PX * cfg.fisheye_front_scale)))
        side = float(max(8, round(cm.FISHEYE_F_PX * cfg.fisheye_side_scale)))
        self.face_f = (front, side, side, side, side)
        self._fisheye_maps = None

    # ------------------------------------------------------------ core render
    def _render(self, eye, axis_w, up_w, width, height, proj, light: Light | None = None) -> Image:
        view = p.computeViewMatrix(list(eye), list(eye + axis_w), list(up_w))
        lighting = {} if light is None else light.render_kwargs()
        _, _, rgba, zbuf, seg = p.getCameraImage(
            width,
            height,
            view,
            proj,
            renderer=self.renderer,
            shadow=0,
            physicsClientId=self.client,
            **lighting,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        seg = np.asarray(seg).reshape(height, width)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(height, width)
        n, f = self.cfg.near_m, self.cfg.far_m
        depth = (f * n / (f - (f - n) * zbuf)).astype(np.float32)
        rgb = np.ascontiguousarray(rgba[..., :3])
        sky = seg < 0
        rgb[sky] = self.sky
        pid = self.person_lut[np.clip(seg, -1, len(self.person_lut) - 2) + 1]
        return Image(rgb, depth, pid)

    def render_window(
        self,
        eye: np.ndarray,
        rot: np.ndarray,
        index: int,
        size_px: int = cm.WINDOW_SIZE_PX,
        light: Light | None = None,
    ) -> Image:
        """Pinhole window ``index`` (0..4), 40 deg, z-depth (fast path).

        At the contract's 160 px it has exactly the LUT bank's intrinsics; a
        smaller ``size_px`` (e.g. the agent's 96) keeps the field of view, so it
        is that window downscaled (f = size/2 / tan 20 deg). ``light`` (optional) overrides
        the renderer's default lighting.
        """
        yaw = cm.yaw_rotation(cm.window_yaw_rad(index))
        return self._render(eye, rot @ yaw @ _X, rot @ _Z, size_px, size_px, self.window_proj, light)

    def render_pinhole(self, eye, rot, size_px: int, fov_deg: float, yaw_rad: float = 0.0) -> Image:
        proj = p.computeProjectionMatrixFOV(fov_deg, 1.0, self.cfg.near_m, self.cfg.far_m)
        yaw = cm.yaw_rotation(yaw_rad)
        return self._render(eye, rot @ yaw @ _X, rot @ _Z, size_px, size_px, proj)

    # ------------------------------------------------------------ fisheye
    def _build_fisheye_maps(self):
        """Atlas remap maps: every fisheye pixel -> (face, pixel) laid side by side in one atlas."""
        rays, inside = cm.fisheye_rays()
        comps = np.stack([rays @ face.axis for face in FACES], axis=-1)  # [H,W,5]
        face_idx = np.argmax(comps, axis=-1)
        sizes = [_face_size(face, f) for face, f in zip(FACES, self.face_f, strict=True)]
        offsets = np.cumsum([0] + [w for w, _ in sizes])[:-1]
        atlas_h = max(h for _, h in sizes)
        map_x = np.zeros(face_idx.shape, np.float32)
        map_y = np.zeros(face_idx.shape, np.float32)
        range_factor = np.zeros(face_idx.shape, np.float32)
        for k, face in enumerate(FACES):
            sel = face_idx == k
            d = rays[sel]
            along = d @ face.axis
            right = np.cross(face.axis, face.up)
            t_r = (d @ right) / along
            t_u = (d @ face.up) / along
            l, _, _, t = face.tans
            w, h = sizes[k]
            f = self.face_f[k]
            u = np.clip(f * (t_r - l) - 0.5, 0, w - 1.001)
            v = np.clip(f * (t - t_u) - 0.5, 0, h - 1.001)
            map_x[sel] = u + offsets[k]
            map_y[sel] = v
            range_factor[sel] = 1.0 / along
        map_x[~inside] = -10.0  # outside the image circle: border value
        map_y[~inside] = -10.0
        range_factor[~inside] = 0.0
        self._fisheye_maps = (map_x, map_y, range_factor, sizes, atlas_h)

    def render_fisheye(self, eye: np.ndarray, rot: np.ndarray, light: Light | None = None) -> Image:
        """Equidistant 640 x 640 fisheye (160 deg), range along the ray, person ids; ``light``
        (optional) overrides the renderer's default lighting."""
        if self._fisheye_maps is None:
            self._build_fisheye_maps()
        map_x, map_y, range_factor, sizes, atlas_h = self._fisheye_maps
        n, far = self.cfg.near_m, self.cfg.far_m
        total_w = sum(w for w, _ in sizes)
        atlas_rgb = np.zeros((atlas_h, total_w, 3), np.uint8)
        atlas_z = np.zeros((atlas_h, total_w), np.float32)
        atlas_id = np.zeros((atlas_h, total_w), np.uint8)
        x0 = 0
        for face, (w, h) in zip(FACES, sizes, strict=True):
            l, r, b, t = face.tans
            proj = p.computeProjectionMatrix(l * n, r * n, b * n, t * n, n, far)
            img = self._render(eye, rot @ face.axis, rot @ face.up, w, h, proj, light)
            atlas_rgb[:h, x0 : x0 + w] = img.rgb
            atlas_z[:h, x0 : x0 + w] = img.depth_m
            atlas_id[:h, x0 : x0 + w] = img.person_id
            x0 += w
        rgb = cv2.remap(
            atlas_rgb, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        z = cv2.remap(atlas_z, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        pid = cv2.remap(
            atlas_id, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        return Image(rgb, (z * range_factor).astype(np.float32), pid)


def lidar_scan(client: int, origin: np.ndarray, rot: np.ndarray, cfg: LidarConfig) -> np.ndarray:
    """Ranges [beams] float32 of a planar scan in the rover's (tilted) plane; beam k at -pi + k*2pi/beams.

    Beams without a return read ``max_range_m``.
    """
    angles = -math.pi + np.arange(cfg.beams) * (2 * math.pi / cfg.beams)
    dirs_body = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    dirs = dirs_body @ rot.T
    start = origin[None] + dirs * cfg.min_range_m
    end = origin[None] + dirs * cfg.max_range_m
    hits = p.rayTestBatch(start, end, collisionFilterMask=RAY_MASK_WORLD, physicsClientId=client)
    frac = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits])
    return (cfg.min_range_m + frac * (cfg.max_range_m - cfg.min_range_m)).astype(np.float32)
