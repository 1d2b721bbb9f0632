"""Sizes more than one part must agree on (docs/architecture.md, "Contracts").

``MAX_PEDESTRIANS`` is how many pedestrians a world may have: the ``robot_state``-side blocks of
``shm_layout.yaml`` (``world_truth.ped_xy`` [3,2], ``ped_vel`` [3,2], ``closest_dist_m`` [3]) are
padded to it, the simulator's ``sim`` role fills them, and the evaluation's records pad their
per-pedestrian distances to it. ``shm_layout.yaml`` is a data file and spells the number out; a
test checks that every pedestrian-sized field there equals this constant.
"""

from __future__ import annotations

MAX_PEDESTRIANS = 3
