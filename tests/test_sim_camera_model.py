"""The camera contract: equidistant fisheye and the five pinhole windows (docs/architecture.md)."""

from __future__ import annotations

import math

import numpy as np

from avsn import camera_model as cm


def test_contract_numbers():
    assert cm.FISHEYE_SIZE_PX == 640 and cm.WINDOW_SIZE_PX == 160
    assert math.isclose(cm.FISHEYE_F_PX, 229.18, abs_tol=0.01)
    assert math.isclose(cm.WINDOW_F_PX, 219.80, abs_tol=0.01)
    assert cm.WINDOW_YAWS_DEG == (-60.0, -30.0, 0.0, 30.0, 60.0)
    # five 40 deg windows at 30 deg spacing span 160 deg
    span = (cm.WINDOW_YAWS_DEG[-1] - cm.WINDOW_YAWS_DEG[0]) + cm.WINDOW_FOV_DEG
    assert span == 160.0


def test_equidistant_radius():
    for theta_deg in (10.0, 45.0, 80.0):
        t = math.radians(theta_deg)
        ray = np.array([math.cos(t), -math.sin(t), 0.0])  # to the right
        u, v = cm.fisheye_project(ray)
        assert math.isclose(u - cm.FISHEYE_C_PX, cm.FISHEYE_F_PX * t, rel_tol=1e-9)
        assert math.isclose(v, cm.FISHEYE_C_PX)
    u, v = cm.fisheye_project(np.array([math.cos(1.0), 0.0, math.sin(1.0)]))  # up: smaller v
    assert v < cm.FISHEYE_C_PX and math.isclose(u, cm.FISHEYE_C_PX)


def test_left_window_looks_left_and_round_trip():
    rays = cm.window_rays(4)  # +60 deg = left
    center = rays[79:81, 79:81].mean(axis=(0, 1))
    assert math.isclose(math.degrees(math.atan2(center[1], center[0])), 60.0, abs_tol=0.5)
    u, v = cm.fisheye_project(rays)
    back, inside = cm.fisheye_rays()
    assert inside[int(v[80, 80]), int(u[80, 80])]
    # fisheye_rays inverts fisheye_project
    iu, iv = np.round(u).astype(int), np.round(v).astype(int)
    recovered = back[iv, iu]
    assert (np.einsum("...d,...d->...", recovered, rays) > math.cos(math.radians(0.5))).all()


def test_window_field_of_view():
    rays = cm.window_rays(2)
    # the outer pixel centers sit half a pixel inside the 20 deg half-angle
    edge = math.degrees(math.atan2(-rays[80, 159, 1], rays[80, 159, 0]))
    assert math.isclose(edge, math.degrees(math.atan(79.5 / cm.WINDOW_F_PX)), abs_tol=1e-6)
    assert 19.8 < edge < 20.0
    mx, my = cm.window_lut(2)
    assert mx.dtype == np.float32 and mx.shape == (160, 160)
    assert abs(mx[80, 80] - cm.FISHEYE_C_PX) < 2 and abs(my[80, 80] - cm.FISHEYE_C_PX) < 2
