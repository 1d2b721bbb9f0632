"""Constructed worlds for the simulator tests (flat, empty, with known objects)."""

from __future__ import annotations

from avsn.sim.config import CurriculumConfig, ObstacleGroup, PedestrianConfig, TerrainConfig, WorldConfig


def flat_world(pedestrians: int = 1, slope_deg=(0.0, 0.0), obstacles=(), react: bool = False) -> WorldConfig:
    return WorldConfig(
        name="flat",
        size_m=(20.0, 20.0),
        goal_area_m=(14.0, 14.0),
        terrain=TerrainConfig(resolution_m=1.0, slope_deg=slope_deg, bumps_amplitude_m=0.0),
        obstacles=tuple(obstacles),
        pedestrians=PedestrianConfig(
            count=max(pedestrians, 1), routes=max(pedestrians, 1), react_to_robot=react
        ),
        curriculum=CurriculumConfig(pedestrians=pedestrians),
    )


def cluttered_world() -> WorldConfig:
    """Many small colored boxes and stacks around the origin: a textured scene."""
    return WorldConfig(
        name="textured",
        size_m=(16.0, 16.0),
        goal_area_m=(12.0, 12.0),
        terrain=TerrainConfig(resolution_m=1.0, bumps_amplitude_m=0.25, bumps_wavelength_m=3.0),
        obstacles=(
            ObstacleGroup(kind="stack", count=25, size_m=(0.4, 1.0), height_m=(0.5, 2.0)),
            ObstacleGroup(kind="container", count=8, size_m=(1.0, 2.0), height_m=(0.5, 2.5)),
            ObstacleGroup(kind="rack", count=6, size_m=(1.0, 2.0), height_m=(1.0, 2.0)),
        ),
        pedestrians=PedestrianConfig(count=0, routes=0),
    )
