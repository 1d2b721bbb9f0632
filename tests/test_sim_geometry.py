"""Planar footprint geometry against brute-force references (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from avsn.sim import geometry2d as g2

coord = st.floats(-3, 3)
half = st.floats(0.05, 1.5)
angle = st.floats(-math.pi, math.pi)


def _rect_points(rect, n=40):
    """Dense samples of a rectangle's boundary and interior."""
    x, y, hx, hy, yaw = rect
    u, v = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    local = np.stack([u.ravel() * hx, v.ravel() * hy], 1)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _inside(points, rect):
    x, y, hx, hy, yaw = rect
    d = points - np.array([x, y])
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    return (np.abs(lx) <= hx) & (np.abs(ly) <= hy)


@settings(max_examples=150, deadline=None)
@given(coord, coord, half, half, angle, coord, coord, half, half, angle)
def test_rect_overlap_matches_sampling(x1, y1, a1, b1, t1, x2, y2, a2, b2, t2):
    r1, r2 = np.array([x1, y1, a1, b1, t1]), np.array([x2, y2, a2, b2, t2])
    sat = bool(g2.rect_overlaps(r1, r2[None])[0])
    sampled = _inside(_rect_points(r1), r2).any() or _inside(_rect_points(r2), r1).any()
    if sampled:
        assert sat  # sampling found a shared point: they overlap
    elif sat:
        # SAT says overlap but sampling missed it: only possible for a sliver thinner than the sample spacing
        d, _ = g2.point_distances(_rect_points(r1, 80), np.zeros((0, 3)), r2[None])
        assert d.min() < 0.08


@settings(max_examples=150, deadline=None)
@given(coord, coord, half, half, angle, coord, coord)
def test_point_distance_to_rect_matches_sampling(x, y, hx, hy, yaw, px, py):
    rect = np.array([x, y, hx, hy, yaw])
    d, n = g2.point_distances(np.array([[px, py]]), np.zeros((0, 3)), rect[None])
    boundary = _rect_points(rect, 400)
    boundary = boundary[~_inside(boundary, np.array([x, y, hx * 0.999, hy * 0.999, yaw]))]
    ref = np.linalg.norm(boundary - [px, py], axis=1).min()
    inside = _inside(np.array([[px, py]]), rect)[0]
    assert abs(abs(d[0, 0]) - ref) < 0.02
    assert (d[0, 0] <= 1e-9) == inside or abs(d[0, 0]) < 1e-6
    assert abs(np.linalg.norm(n[0, 0]) - 1) < 1e-6
