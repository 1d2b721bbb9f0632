"""avsn.sim: the paper's three worlds in pybullet (sections 3.3.1, 3.3.2, 3.4, 4).

Worlds from YAML and a seed, a Leo-Rover-like skid steer, scripted pedestrians
with a social-force model, the equidistant fisheye / pinhole windows / LiDAR,
the reward of equation (5) and the episode timing. Entry point:
:class:`avsn.sim.simulator.Simulator`; the camera contract is
:mod:`avsn.sim.camera_model`; ``avsn-sim`` is the command line. No torch, no
runtime imports.
"""

from gymnasium.envs.registration import register as _register
from gymnasium.envs.registration import registry as _registry

# the gymnasium environments (sim/env.py); registration only names the entry point, so importing
# avsn.sim stays cheap and perception is imported when an environment is made
for _id, _world in (
    ("avsn/Inspection-v0", "inspection"),
    ("avsn/Island-v0", "island"),
    ("avsn/Construction-v0", "construction"),
):
    if _id not in _registry:
        _register(id=_id, entry_point="avsn.sim.env:AVSNEnv", kwargs={"world": _world})
