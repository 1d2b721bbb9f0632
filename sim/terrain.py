"""Terrain as a height grid: generation from a seed, and exact height queries.

The grid is triangulated the same way for rendering, collision (a static
concave triangle mesh in pybullet) and :meth:`Terrain.height_at`, so the rover,
the pedestrians, the LiDAR and the camera all see one surface. (pybullet's
GEOM_HEIGHTFIELD visual costs seconds per TinyRenderer frame; a mesh of the
same grid costs about a millisecond, see docs/sim.md.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from avsn.sim.config import TerrainConfig


@dataclasses.dataclass(frozen=True)
class Terrain:
    """Heights [ny, nx] at x = x0 + i*res (columns), y = y0 + j*res (rows)."""

    heights_m: np.ndarray
    x0_m: float
    y0_m: float
    res_m: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights_m.shape

    def height_at(self, x, y) -> np.ndarray:
        """Height of the triangulated surface at (x, y) (arrays or scalars)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        ny, nx = self.shape
        fx = np.clip((x - self.x0_m) / self.res_m, 0, nx - 1 - 1e-9)
        fy = np.clip((y - self.y0_m) / self.res_m, 0, ny - 1 - 1e-9)
        i, j = np.floor(fx).astype(int), np.floor(fy).astype(int)
        tx, ty = fx - i, fy - j
        h = self.heights_m
        h00, h10, h01, h11 = h[j, i], h[j, i + 1], h[j + 1, i], h[j + 1, i + 1]
        # cells are split along the diagonal (i, j)-(i+1, j+1)
        lower = tx >= ty
        z_lower = h00 + tx * (h10 - h00) + ty * (h11 - h10)
        z_upper = h00 + ty * (h01 - h00) + tx * (h11 - h01)
        return np.where(lower, z_lower, z_upper)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices [ny*nx, 3] and triangle indices [K] (counter-clockwise seen from above)."""
        ny, nx = self.shape
        xs = self.x0_m + self.res_m * np.arange(nx)
        ys = self.y0_m + self.res_m * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys)
        verts = np.stack([gx.ravel(), gy.ravel(), self.heights_m.ravel()], axis=1)
        jj, ii = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
        a = (jj * nx + ii).ravel()
        b, c, d = a + 1, a + nx + 1, a + nx  # (i+1,j), (i+1,j+1), (i,j+1)
        tris = np.stack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)], axis=1).reshape(-1)
        return verts, tris.astype(np.int64)


def generate_terrain(cfg: TerrainConfig, size_m: tuple[float, float], rng: np.random.Generator) -> Terrain:
    """Planar slope plus a sum of random plane waves (smooth bumps), deterministic in ``rng``."""
    nx = math.ceil(size_m[0] / cfg.resolution_m) + 1
    ny = math.ceil(size_m[1] / cfg.resolution_m) + 1
    x0, y0 = -(nx - 1) * cfg.resolution_m / 2, -(ny - 1) * cfg.resolution_m / 2
    xs = x0 + cfg.resolution_m * np.arange(nx)
    ys = y0 + cfg.resolution_m * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys)
    h = math.tan(math.radians(cfg.slope_deg[0])) * gx + math.tan(math.radians(cfg.slope_deg[1])) * gy
    n_waves = 6
    angles = rng.uniform(0, 2 * math.pi, n_waves)
    phases = rng.uniform(0, 2 * math.pi, n_waves)
    scales = rng.uniform(0.7, 1.4, n_waves)
    bumps = np.zeros_like(h)
    for a, ph, s in zip(angles, phases, scales, strict=True):
        k = 2 * math.pi / (cfg.bumps_wavelength_m * s)
        bumps += np.sin(k * (math.cos(a) * gx + math.sin(a) * gy) + ph)
    bumps *= cfg.bumps_amplitude_m / math.sqrt(n_waves / 2)
    return Terrain(heights_m=h + bumps, x0_m=float(x0), y0_m=float(y0), res_m=cfg.resolution_m)
