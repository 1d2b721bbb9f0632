"""Sizes more than one part must agree on (docs/architecture.md, "Contracts").

- ``MAX_PEDESTRIANS``: how many pedestrians a world may have. The ``world_truth`` block's
  ``ped_xy`` [3,2], ``ped_vel`` [3,2] and ``closest_dist_m`` [3] are padded to it, the ``sim``
  role fills them, and the evaluation's records pad their per-pedestrian distances to it; a world
  with more is refused when it is loaded (:class:`avsn.errors.TooManyPedestrians`).
- ``FUSED_SIZE_PX``, ``HEAT_VECTOR_DIM``: the observation's fused image (96 x 96 x 3) and heat
  vector (96 column sums + 96 row sums), made by the perception, read by the agent.
- ``LIDAR_BEAMS``: the 306-beam scan the simulator casts and the Nav2-like baseline reads.

``shm_layout.yaml`` is a data file and spells the numbers out; ``tests/test_sim_worlds.py``
checks that the layout's fields have exactly these sizes.
"""

from __future__ import annotations

MAX_PEDESTRIANS = 3
FUSED_SIZE_PX = 96
HEAT_VECTOR_DIM = 2 * FUSED_SIZE_PX
LIDAR_BEAMS = 306
