"""The optional lighting of the simulator's window renders (used by the detector dataset):
without it every render is unchanged; with it only the colors change."""

from __future__ import annotations

import numpy as np
import pytest

from avsn.sim.sensors import Light
from avsn.sim.simulator import Simulator


@pytest.fixture(scope="module")
def sim():
    s = Simulator("construction", world_seed=5, windows=())
    s.reset(5)
    yield s
    s.close()


def test_no_light_leaves_the_render_unchanged(sim):
    before = sim.render_windows([1, 2], size_px=64)
    again = sim.render_windows([1, 2], size_px=64, light=None)
    for k in (1, 2):
        np.testing.assert_array_equal(before[k].rgb, again[k].rgb)
        np.testing.assert_array_equal(before[k].depth_m, again[k].depth_m)
        np.testing.assert_array_equal(before[k].person_id, again[k].person_id)


def test_a_light_changes_colors_but_not_geometry(sim):
    plain = sim.render_windows([2], size_px=64)[2]
    dim = sim.render_windows([2], size_px=64, light=Light((-1.0, 0.5, 0.3), ambient=0.2, diffuse=0.3))[2]
    lit = sim.render_windows([2], size_px=64, light=Light((0.0, 0.0, 1.0), ambient=0.9, diffuse=0.5))[2]
    np.testing.assert_array_equal(plain.depth_m, dim.depth_m)
    np.testing.assert_array_equal(plain.person_id, dim.person_id)
    ground = plain.depth_m < 30  # pixels that show geometry rather than sky
    assert ground.any()
    assert dim.rgb[ground].mean() < plain.rgb[ground].mean() < lit.rgb[ground].mean()


def test_light_render_arguments():
    kw = Light((1, 2, 3), 0.5, 0.4, 0.1).render_kwargs()
    assert kw == {
        "lightDirection": [1.0, 2.0, 3.0],
        "lightAmbientCoeff": 0.5,
        "lightDiffuseCoeff": 0.4,
        "lightSpecularCoeff": 0.1,
    }


def test_fisheye_without_light_is_unchanged_and_a_light_recolors_it(sim):
    plain = sim.render_fisheye()
    again = sim.render_fisheye(light=None)
    np.testing.assert_array_equal(plain.rgb, again.rgb)
    dim = sim.render_fisheye(light=Light((-1.0, 0.5, 0.3), ambient=0.2, diffuse=0.3))
    np.testing.assert_array_equal(plain.person_id, dim.person_id)
    assert dim.rgb.mean() < plain.rgb.mean()
