"""The pybullet scene of a layout: terrain, obstacles, boundary, rover and pedestrians.

Everything is built from primitive shapes (boxes, cylinders, spheres, capsules)
plus one terrain mesh, in its own ``p.DIRECT`` client, so several worlds can
live in one process. Bodies are static (mass 0) and moved kinematically.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from avsn.quiet_pybullet import import_pybullet
from avsn.sim.config import PedestrianConfig, RoverConfig
from avsn.sim.layout import Layout, Part

p = import_pybullet()  # without its "pybullet build time" banner on stdout

# collision filter bits: the rover gets its own group, so the LiDAR's rays ignore it
GROUP_ROVER = 16
RAY_MASK_WORLD = 0xFFFF & ~GROUP_ROVER


def _visual_array(client: int, parts: list[Part]) -> int:
    kinds = {
        "box": p.GEOM_BOX,
        "cylinder": p.GEOM_CYLINDER,
        "sphere": p.GEOM_SPHERE,
        "capsule": p.GEOM_CAPSULE,
    }
    shape_types, radii, half_extents, lengths, colors, positions, orientations = [], [], [], [], [], [], []
    for part in parts:
        shape_types.append(kinds[part.shape])
        radii.append(part.dims[0] if part.shape != "box" else 0.0)
        half_extents.append(list(part.dims) if part.shape == "box" else [0.0, 0.0, 0.0])
        lengths.append(part.dims[1] if part.shape in ("cylinder", "capsule") else 0.0)
        colors.append(list(part.rgba))
        positions.append(list(part.pos))
        orientations.append(list(p.getQuaternionFromEuler(part.rpy)))
    return p.createVisualShapeArray(
        shapeTypes=shape_types,
        radii=radii,
        halfExtents=half_extents,
        lengths=lengths,
        rgbaColors=colors,
        visualFramePositions=positions,
        visualFrameOrientations=orientations,
        physicsClientId=client,
    )


def pedestrian_parts(cfg: PedestrianConfig, rng: np.random.Generator) -> list[Part]:
    """A person from primitives: legs, torso, arms, head (x forward, origin at the feet)."""
    h = cfg.height_m
    shirt = (*tuple(rng.uniform(0.1, 0.9, 3)), 1.0)
    trousers = (*tuple(rng.uniform(0.05, 0.4, 3)), 1.0)
    skin = (0.87, 0.70, 0.55, 1.0) if rng.uniform() < 0.5 else (0.55, 0.38, 0.26, 1.0)
    leg_len, torso_len = 0.47 * h, 0.30 * h
    parts = [
        Part("cylinder", (0.075, leg_len), (0.0, side * 0.1, leg_len / 2), (0, 0, 0), trousers)
        for side in (-1, 1)
    ]
    parts.append(
        Part("box", (0.12, 0.2, torso_len / 2), (0.0, 0.0, leg_len + torso_len / 2), (0, 0, 0), shirt)
    )
    parts += [
        Part(
            "cylinder",
            (0.05, 0.6 * torso_len * 1.5),
            (0.0, side * 0.26, leg_len + torso_len * 0.45),
            (0, 0, 0),
            shirt,
        )
        for side in (-1, 1)
    ]
    head_r = 0.11
    parts.append(Part("sphere", (head_r,), (0.0, 0.0, leg_len + torso_len + 0.03 + head_r), (0, 0, 0), skin))
    return parts


def rover_parts(cfg: RoverConfig) -> list[Part]:
    """Chassis, four wheels, camera mast and head (origin at the ground under the center)."""
    r = cfg.wheel_radius_m
    body = (0.85, 0.80, 0.20, 1.0)
    tyre = (0.08, 0.08, 0.08, 1.0)
    z_body = cfg.clearance_m + cfg.body_height_m / 2
    parts = [
        Part(
            "box",
            (cfg.length_m / 2 - 0.05, cfg.width_m / 2 - 0.07, cfg.body_height_m / 2),
            (0, 0, z_body),
            (0, 0, 0),
            body,
        )
    ]
    for sx in (-1, 1):
        for sy in (-1, 1):
            pos = (sx * cfg.wheelbase_m / 2, sy * (cfg.width_m / 2 - 0.03), r)
            parts.append(Part("cylinder", (r, 0.06), pos, (math.pi / 2, 0, 0), tyre))
    parts.append(
        Part(
            "box",
            (0.03, 0.03, 0.06),
            (cfg.camera_forward_m - 0.02, 0, cfg.camera_height_m - 0.06),
            (0, 0, 0),
            tyre,
        )
    )
    return parts


def ground_texture(color, rng: np.random.Generator, size_px: int = 128) -> np.ndarray:
    """Seamless RGB uint8 [size,size,3] ground texture: soft blotches and fine grain around ``color``."""
    from scipy import ndimage

    blotch = ndimage.gaussian_filter(rng.standard_normal((size_px, size_px)), 10, mode="wrap")
    grain = ndimage.gaussian_filter(rng.standard_normal((size_px, size_px)), 0.8, mode="wrap")
    shade = 1.0 + 0.18 * blotch / (blotch.std() + 1e-9) + 0.08 * grain / (grain.std() + 1e-9)
    rgb = np.clip(np.asarray(color)[None, None, :] * 255 * shade[..., None], 0, 255)
    return rgb.astype(np.uint8)


def _write_obj(path: Path, terrain, uvs: np.ndarray) -> Path:
    """The terrain mesh as a Wavefront OBJ with texture coordinates and per-vertex normals."""
    verts, tris = terrain.mesh()
    gy, gx = np.gradient(terrain.heights_m, terrain.res_m)
    normals = np.stack([-gx.ravel(), -gy.ravel(), np.ones(gx.size)], 1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    lines = [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts]
    lines += [f"vt {u:.5f} {v:.5f}" for u, v in uvs]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in normals]
    lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in (tris.reshape(-1, 3) + 1)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


class Scene:
    """pybullet bodies of one world, in client ``client``."""

    def __init__(
        self,
        client: int,
        layout: Layout,
        rover_cfg: RoverConfig,
        n_pedestrians: int,
        seed: int,
        files_dir: str,
        egl: bool = False,
    ):
        """``files_dir`` receives the generated terrain texture (and, for EGL, the terrain OBJ)."""
        self.client = client
        self.layout = layout
        # Creation order is drawing order. TinyRenderer z-tests a fragment before shading it, so
        # bodies that are usually nearer the camera go first: the rover (always in the lower rows),
        # the pedestrians, the obstacles (which stand on the terrain and hide it), the terrain, and
        # last the boundary walls (always the farthest). The image is the same; the render is a few
        # percent faster than terrain-first (docs/benchmarks.md has TinyRenderer's cost model).
        self._add_rover(rover_cfg)
        self._add_pedestrians(n_pedestrians, seed)
        self._add_obstacles()
        self._add_terrain(seed, files_dir, egl)
        self._add_walls()
        # segmentation uid -> person id (1-based), 0 elsewhere; index uid + 1 so that -1 (sky) maps to 0
        max_uid = max(
            [self.terrain_id, self.rover_id, *self.obstacle_ids, *self.wall_ids, *self.pedestrian_ids]
        )
        self.person_lut = np.zeros(max_uid + 3, dtype=np.uint8)
        for k, uid in enumerate(self.pedestrian_ids):
            self.person_lut[uid + 1] = k + 1

    def _add_terrain(self, seed: int, files_dir: str, egl: bool) -> None:
        c, layout = self.client, self.layout
        verts, tris = layout.terrain.mesh()
        col = p.createCollisionShape(
            p.GEOM_MESH,
            vertices=verts.tolist(),
            indices=tris.tolist(),
            flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
            physicsClientId=c,
        )
        tcfg = layout.config.terrain
        uvs = verts[:, :2] / tcfg.texture_tile_m
        rgba = [1.0, 1.0, 1.0, 1.0] if tcfg.textured else [*list(tcfg.color), 1.0]
        stem = Path(files_dir) / f"terrain_{layout.config.name}_{seed}"
        if not egl:
            vis = p.createVisualShape(
                p.GEOM_MESH,
                vertices=verts.tolist(),
                indices=tris.tolist(),
                uvs=uvs.tolist(),
                rgbaColor=rgba,
                physicsClientId=c,
            )
        else:  # the EGL plugin cannot draw in-memory meshes: hand it an OBJ file
            path = _write_obj(stem.with_suffix(".obj"), layout.terrain, uvs)
            vis = p.createVisualShape(p.GEOM_MESH, fileName=str(path), rgbaColor=rgba, physicsClientId=c)
        self.terrain_id = p.createMultiBody(0, col, vis, physicsClientId=c)
        if tcfg.textured:
            tex_rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7E47]))
            png = stem.with_suffix(".png")
            png.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(png), ground_texture(tcfg.color, tex_rng)[..., ::-1])
            texture = p.loadTexture(str(png), physicsClientId=c)
            p.changeVisualShape(self.terrain_id, -1, textureUniqueId=texture, physicsClientId=c)

    def _add_obstacles(self) -> None:
        c = self.client
        self.obstacle_ids = []
        for ob in self.layout.obstacles:
            half_z = (ob.height + 0.1) / 2
            if ob.kind == "rock":  # the dome itself, so the LiDAR sees its curved flank
                dome = ob.parts[0]
                cshape = p.createCollisionShape(
                    p.GEOM_SPHERE,
                    radius=dome.dims[0],
                    collisionFramePosition=list(dome.pos),
                    physicsClientId=c,
                )
            elif ob.is_circle:
                cshape = p.createCollisionShape(
                    p.GEOM_CYLINDER,
                    radius=ob.footprint[2],
                    height=2 * half_z,
                    collisionFramePosition=[0, 0, half_z],
                    physicsClientId=c,
                )
            else:
                cshape = p.createCollisionShape(
                    p.GEOM_BOX,
                    halfExtents=[ob.footprint[2], ob.footprint[3], half_z],
                    collisionFramePosition=[0, 0, half_z],
                    physicsClientId=c,
                )
            body = p.createMultiBody(
                0,
                cshape,
                _visual_array(c, list(ob.parts)),
                basePosition=[ob.x, ob.y, ob.base_z],
                baseOrientation=p.getQuaternionFromEuler([0, 0, ob.yaw]),
                physicsClientId=c,
            )
            self.obstacle_ids.append(body)

    def _add_walls(self) -> None:
        c, layout = self.client, self.layout
        self.wall_ids = []
        wall_h = layout.config.boundary_wall_height_m
        for rect in layout.rects[:4]:
            z = float(layout.terrain.heights_m.min()) - 0.2
            top = float(layout.terrain.heights_m.max()) + wall_h
            half_z = (top - z) / 2
            he = [rect[2], rect[3], half_z]
            body = p.createMultiBody(
                0,
                p.createCollisionShape(p.GEOM_BOX, halfExtents=he, physicsClientId=c),
                p.createVisualShape(
                    p.GEOM_BOX, halfExtents=he, rgbaColor=[0.45, 0.42, 0.40, 1], physicsClientId=c
                ),
                basePosition=[rect[0], rect[1], z + half_z],
                physicsClientId=c,
            )
            self.wall_ids.append(body)

    def _add_rover(self, rover_cfg: RoverConfig) -> None:
        c = self.client
        self.rover_id = p.createMultiBody(
            0,
            p.createCollisionShape(
                p.GEOM_BOX,
                halfExtents=[rover_cfg.length_m / 2, rover_cfg.width_m / 2, rover_cfg.body_height_m / 2],
                collisionFramePosition=[0, 0, rover_cfg.clearance_m + rover_cfg.body_height_m / 2],
                physicsClientId=c,
            ),
            _visual_array(c, rover_parts(rover_cfg)),
            physicsClientId=c,
        )
        p.setCollisionFilterGroupMask(self.rover_id, -1, GROUP_ROVER, 0, physicsClientId=c)

    def _add_pedestrians(self, n_pedestrians: int, seed: int) -> None:
        c = self.client
        ped_cfg = self.layout.config.pedestrians
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xFACE]))
        self.pedestrian_ids = []
        for _ in range(n_pedestrians):
            body = p.createMultiBody(
                0,
                p.createCollisionShape(
                    p.GEOM_CYLINDER,
                    radius=ped_cfg.radius_m,
                    height=ped_cfg.height_m,
                    collisionFramePosition=[0, 0, ped_cfg.height_m / 2],
                    physicsClientId=c,
                ),
                _visual_array(c, pedestrian_parts(ped_cfg, rng)),
                basePosition=[0, 0, -50],
                physicsClientId=c,
            )
            self.pedestrian_ids.append(body)

    def set_rover_pose(self, x, y, z, roll, pitch, yaw) -> None:
        quat = p.getQuaternionFromEuler([roll, pitch, yaw])
        p.resetBasePositionAndOrientation(self.rover_id, [x, y, z], quat, physicsClientId=self.client)

    def set_pedestrian_poses(self, xy: np.ndarray, z: np.ndarray, yaw: np.ndarray) -> None:
        for uid, (px, py), pz, a in zip(self.pedestrian_ids, xy, z, yaw, strict=True):
            quat = p.getQuaternionFromEuler([0.0, 0.0, float(a)])
            p.resetBasePositionAndOrientation(
                uid, [float(px), float(py), float(pz)], quat, physicsClientId=self.client
            )
