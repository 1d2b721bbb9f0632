"""The LUT bank against an independent projection (cv2.fisheye.projectPoints), the window yaws,
and the on-disk cache."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from avsn import camera_model as cm
from avsn.perception.lut_bank import FisheyeCamera, LutBank


@pytest.fixture(scope="module")
def bank(tmp_path_factory):
    return LutBank(cache_dir=tmp_path_factory.mktemp("lut"))


def _window_rays_cv(index: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rays of window pixels (u, v) in OpenCV's fisheye camera frame (x right, y down, z forward),
    written from the window's pinhole geometry, not from the bank's rotation."""
    f, c = cm.WINDOW_F_PX, cm.WINDOW_C_PX
    yaw = math.radians(cm.WINDOW_YAWS_DEG[index])
    # window frame, body axes: forward 1, left -(u-c)/f, up -(v-c)/f; then yaw about up
    fwd, left, up = np.ones_like(u), -(u - c) / f, -(v - c) / f
    bx = math.cos(yaw) * fwd - math.sin(yaw) * left
    by = math.sin(yaw) * fwd + math.cos(yaw) * left
    return np.stack([-by, -up, bx], axis=-1)  # cv: right = -left, down = -up, forward


@pytest.mark.parametrize("index", range(5))
def test_maps_agree_with_cv2_fisheye_projectpoints(bank, index):
    rng = np.random.default_rng(index)
    u = rng.integers(0, cm.WINDOW_SIZE_PX, 400).astype(np.float64)
    v = rng.integers(0, cm.WINDOW_SIZE_PX, 400).astype(np.float64)
    rays = _window_rays_cv(index, u, v)
    cam = FisheyeCamera()
    proj, _ = cv2.fisheye.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.D)
    proj = proj.reshape(-1, 2)
    map_x, map_y = bank.luts[index].float_maps()
    got = np.stack([map_x[v.astype(int), u.astype(int)], map_y[v.astype(int), u.astype(int)]], -1)
    err = np.abs(got - proj)
    assert err.max() < 1 / 32 + 1e-3, f"window {index}: max LUT error {err.max():.4f} px"


@pytest.mark.parametrize("index", range(5))
def test_center_ray_has_the_window_yaw(bank, index):
    map_x, map_y = bank.luts[index].float_maps()
    c = cm.WINDOW_SIZE_PX // 2  # the optical axis passes between pixels c-1 and c
    u = float(map_x[c - 1 : c + 1, c - 1 : c + 1].mean()) - cm.FISHEYE_C_PX
    v = float(map_y[c - 1 : c + 1, c - 1 : c + 1].mean()) - cm.FISHEYE_C_PX
    theta = math.hypot(u, v) / cm.FISHEYE_F_PX  # equidistant: r = f theta
    yaw = math.copysign(theta, -u)  # left of the image center = positive yaw
    assert abs(v) < 0.05, "the center ray stays on the horizon"
    assert math.degrees(yaw) == pytest.approx(cm.WINDOW_YAWS_DEG[index], abs=0.05)


def test_rectified_window_shows_what_the_fisheye_shows_there(bank):
    # a fisheye whose pixels encode their own coordinates: the rectified window must read, at
    # each pixel, the fisheye coordinates that camera_model's projection predicts
    yy, xx = np.mgrid[0 : cm.FISHEYE_SIZE_PX, 0 : cm.FISHEYE_SIZE_PX].astype(np.float32)
    for index in (0, 2, 4):
        ref_x, ref_y = cm.window_lut(index)
        got_x = bank.rectify_nearest(xx, index)
        got_y = bank.rectify_nearest(yy, index)
        inside = (ref_x > 1) & (ref_y > 1) & (ref_x < cm.FISHEYE_SIZE_PX - 2)
        assert np.abs(got_x - np.rint(ref_x))[inside].max() <= 1.0
        assert np.abs(got_y - np.rint(ref_y))[inside].max() <= 1.0


def test_rectified_range_becomes_z_depth(bank):
    # a sphere of radius 5 m around the camera: range 5 everywhere, z-depth 5 cos(angle to axis)
    rng_m = np.full((cm.FISHEYE_SIZE_PX, cm.FISHEYE_SIZE_PX), 5.0, np.float32)
    z = bank.rectify_depth(rng_m, 2)
    c = cm.WINDOW_C_PX
    corner = 5.0 / math.sqrt(1 + 2 * (c / cm.WINDOW_F_PX) ** 2)
    assert z[80, 80] == pytest.approx(5.0, rel=1e-3)
    assert z[0, 0] == pytest.approx(corner, rel=1e-3)


def test_cache_is_written_reused_and_keyed_by_the_camera(tmp_path):
    first = LutBank(cache_dir=tmp_path)
    assert first.path.is_file()
    again = LutBank(cache_dir=tmp_path)
    assert again.path == first.path
    for a, b in zip(first.luts, again.luts, strict=True):
        assert np.array_equal(a.map1, b.map1) and np.array_equal(a.map2, b.map2)
    other = LutBank(FisheyeCamera(f_px=cm.FISHEYE_F_PX * 1.01), cache_dir=tmp_path)
    assert other.path != first.path
    assert not np.array_equal(other.luts[0].map1, first.luts[0].map1)


def test_corrupt_cache_is_rebuilt(tmp_path):
    bank = LutBank(cache_dir=tmp_path)
    good = bank.luts[3].map1.copy()
    bank.path.write_bytes(b"not an npz")
    rebuilt = LutBank(cache_dir=tmp_path)
    assert np.array_equal(rebuilt.luts[3].map1, good)


def test_bad_window_index_names_the_range(bank):
    with pytest.raises(ValueError, match=r"0\.\.4"):
        bank.rectify_rgb(np.zeros((640, 640, 3), np.uint8), 5)


def test_rectified_fisheye_windows_match_the_directly_rendered_ones(bank):
    from avsn.perception.pipeline import rectified_view
    from avsn.sim.simulator import Simulator

    with Simulator("inspection", windows=tuple(range(5)), fisheye=True, window_size_px=160) as sim:
        r = sim.reset(seed=2)
        fe = r.frame.fisheye
        for k in range(5):
            direct = r.frame.windows[k]
            rect = rectified_view(bank, fe.rgb, fe.depth_m, fe.person_id, k)
            valid = rect.depth_m > 0  # inside the fisheye's image circle
            diff = np.abs(rect.rgb.astype(int) - direct.rgb.astype(int))[valid].mean()
            mirrored = np.abs(rect.rgb.astype(int) - direct.rgb[:, ::-1].astype(int))[valid].mean()
            assert diff < 8, f"window {k}: mean rgb difference {diff:.1f}"
            assert diff < 0.5 * mirrored, f"window {k}: no better than the mirrored window"
            rel = np.abs(rect.depth_m - direct.depth_m)[valid] / direct.depth_m[valid]
            assert np.median(rel) < 0.02, f"window {k}: z-depth off by {np.median(rel):.3f} (median)"
