"""Sensors: LiDAR range and bearing, window intrinsics, fisheye vs fast path, person masks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from sim_worlds import cluttered_world, flat_world

from avsn import camera_model as cm
from avsn.sim.simulator import Simulator


@pytest.fixture(scope="module")
def flat_sim():
    sim = Simulator(flat_world(pedestrians=1), windows=(2,))
    sim.reset(0)
    sim.set_goal([6.0, 6.0])
    yield sim
    sim.close()


@pytest.mark.parametrize("xy", [(3.0, 1.0), (-2.0, -4.0), (0.5, 6.5)])
def test_lidar_sees_pedestrian_at_known_range(flat_sim, xy):
    flat_sim.place_robot(0.0, 0.0, 0.3)
    flat_sim.place_pedestrians(np.array([xy]))
    scan = flat_sim.observe(windows=()).frame.lidar_m
    assert scan.shape == (306,) and scan.dtype == np.float32
    radius = flat_sim.world_cfg.pedestrians.radius_m
    bearing = math.atan2(xy[1], xy[0]) - 0.3  # in the rover frame
    expected_beam = round((bearing + math.pi) / (2 * math.pi / 306)) % 306
    hit = int(np.argmin(scan))
    assert min(abs(hit - expected_beam), 306 - abs(hit - expected_beam)) <= 1
    assert abs(scan[expected_beam] - (math.hypot(*xy) - radius)) < 0.05
    assert scan.max() == pytest.approx(12.0)  # nothing else within range


def test_window_pixel_geometry_and_person_mask(flat_sim):
    flat_sim.place_robot(0.0, 0.0, 0.0)
    bearing = math.radians(15.0)  # to the left of the center window's axis
    d = 4.0
    eye, _ = flat_sim.camera_pose()
    flat_sim.place_pedestrians(np.array([[eye[0] + d * math.cos(bearing), d * math.sin(bearing)]]))
    img = flat_sim.observe(windows=(2, 3)).frame.windows
    pid = img[2].person_id
    cols = np.flatnonzero((pid == 1).any(axis=0))
    expected_u = cm.WINDOW_C_PX - cm.WINDOW_F_PX * math.tan(bearing)
    assert abs(cols.mean() - expected_u) < 3.0
    # z-depth of the nearest body part is a bit less than the center distance along the axis
    z = img[2].depth_m[pid == 1]
    assert d * math.cos(bearing) - 0.35 < z.min() < d * math.cos(bearing)
    # window 3 looks 30 deg left: the person sits right of its center
    cols3 = np.flatnonzero((img[3].person_id == 1).any(axis=0))
    assert abs(cols3.mean() - (cm.WINDOW_C_PX - cm.WINDOW_F_PX * math.tan(bearing - math.radians(30)))) < 3.0


def test_fisheye_range_and_person_ids(flat_sim):
    flat_sim.place_robot(0.0, 0.0, 0.0)
    eye, _ = flat_sim.camera_pose()
    flat_sim.place_pedestrians(np.array([[eye[0] + 1.5, eye[1] + 1.5]]))  # 45 deg left
    fe = flat_sim.observe(windows=(), fisheye=True).frame.fisheye
    assert fe.rgb.shape == (640, 640, 3) and fe.depth_m.dtype == np.float32 and fe.person_id.dtype == np.uint8
    mask = fe.person_id == 1
    assert mask.sum() > 200
    rng = fe.depth_m[mask]
    horizontal = math.hypot(1.5, 1.5) - 0.25
    assert horizontal - 0.15 < np.percentile(rng, 5) < horizontal + 0.3
    _vs, us = np.nonzero(mask)
    assert us.mean() < cm.FISHEYE_C_PX  # left of the image center
    # outside the image circle there is nothing
    assert (fe.rgb[0, 0] == 0).all() and fe.depth_m[0, 0] == 0 and fe.person_id[0, 0] == 0


def _reference_rectify(fisheye_gray: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Independent rectification: our own pinhole rays, equidistant mapping, scipy bilinear sampling."""
    n, f_w = 160, 80.0 / math.tan(math.radians(20.0))
    f_fe = 320.0 / math.radians(80.0)
    c_w, c_fe = (n - 1) / 2.0, (640 - 1) / 2.0
    v, u = np.mgrid[0:n, 0:n].astype(np.float64)
    x, y, z = np.ones_like(u), -(u - c_w) / f_w, -(v - c_w) / f_w  # forward, left, up
    a = math.radians(yaw_deg)
    x, y = x * math.cos(a) - y * math.sin(a), x * math.sin(a) + y * math.cos(a)
    theta = np.arctan2(np.hypot(y, z), x)
    phi = np.arctan2(-z, -y)  # image angle measured from +u toward +v
    uf = c_fe + f_fe * theta * np.cos(phi)
    vf = c_fe + f_fe * theta * np.sin(phi)
    return ndimage.map_coordinates(fisheye_gray, [vf, uf], order=1)


def test_fast_path_windows_match_rectified_fisheye():
    with Simulator(cluttered_world(), windows=()) as sim:
        sim.reset(5)
        sim.place_robot(0.0, 0.0, 0.4)
        r = sim.observe(windows=range(5), fisheye=True)
        gray_fe = r.frame.fisheye.rgb.astype(np.float64).mean(axis=2)
        # a 1 px blur on both sides: the two renders sample the ground texture on different grids
        # (TinyRenderer samples textures nearest-neighbour), and aliasing is not what is tested here
        for k in range(5):
            direct = ndimage.gaussian_filter(r.frame.windows[k].rgb.astype(np.float64).mean(axis=2), 1.0)
            rect = ndimage.gaussian_filter(_reference_rectify(gray_fe, cm.WINDOW_YAWS_DEG[k]), 1.0)
            assert direct.std() > 10, "the scene must be textured for this test to mean anything"
            corr = np.corrcoef(direct.ravel(), rect.ravel())[0, 1]
            assert corr > 0.9, f"window {k}: correlation {corr:.3f}"
            # and a one-window misalignment is clearly worse
            if k < 4:
                wrong = ndimage.gaussian_filter(_reference_rectify(gray_fe, cm.WINDOW_YAWS_DEG[k + 1]), 1.0)
                assert np.corrcoef(direct.ravel(), wrong.ravel())[0, 1] < corr - 0.2


@pytest.mark.slow
def test_egl_renderer_agrees_with_tiny_renderer():
    import pkgutil

    from avsn.sim.config import CameraConfig, SimConfig

    if pkgutil.get_loader("eglRenderer") is None:
        pytest.skip("pybullet's eglRenderer plugin is not installed")
    images = {}
    for renderer in ("tiny", "egl"):
        with Simulator(flat_world(1), SimConfig(camera=CameraConfig(renderer=renderer)), windows=()) as sim:
            sim.reset(0)
            sim.place_robot(0.0, 0.0, 0.0)
            sim.place_pedestrians(np.array([[3.0, 0.3]]))
            images[renderer] = sim.observe(windows=(2,)).frame.windows[2]
    a, b = images["tiny"], images["egl"]
    assert (a.person_id == b.person_id).mean() > 0.99 and (a.person_id == 1).any()
    assert np.median(np.abs(a.depth_m - b.depth_m)) < 0.05
