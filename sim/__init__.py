"""avsn.sim: the paper's three worlds in pybullet (sections 3.3.1, 3.3.2, 3.4, 4).

Worlds from YAML and a seed, a Leo-Rover-like skid steer, scripted pedestrians
with a social-force model, the equidistant fisheye / pinhole windows / LiDAR,
the reward of equation (5) and the episode timing. Entry point:
:class:`avsn.sim.simulator.Simulator`; the camera contract is the bottom layer's
:mod:`avsn.camera_model`; ``avsn-sim`` is the command line; the ``sim`` role
(:mod:`avsn.sim.role`) publishes it all to the runtime. No torch. It imports the
bottom layer (``avsn.*`` contracts) and ``avsn.runtime`` only, never perception or
the agent; the gymnasium environments that compose them are :mod:`avsn.envs`.
"""
