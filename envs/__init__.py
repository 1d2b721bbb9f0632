"""avsn.envs: the layer that composes the parts (docs/architecture.md, "Layers").

The gymnasium environments (:mod:`avsn.envs.env`: simulator + perception + the action codec and
``Command`` of the bottom layer) and everything else that drives the simulator through the
perception: the evaluation's episode sources (:mod:`~avsn.envs.sources`), the attention dataset's
recording (:mod:`~avsn.envs.attention_generate`, :mod:`~avsn.envs.watch_policy`,
``avsn-dataset attention``), the detector dataset's renders (:mod:`~avsn.envs.detector_data`,
``avsn-dataset detector``) and evaluation (:mod:`~avsn.envs.detector_evaluate`), the fusion
statistics (``python -m avsn.envs.fusion_stats``) and the perception benchmark (``python -m
avsn.envs.perception_bench``).

``import avsn.envs`` registers ``avsn/Inspection-v0``, ``avsn/Island-v0`` and
``avsn/Construction-v0``. Registration only names the entry point, so the import stays cheap:
the simulator and the perception are imported when an environment is made.
"""

from gymnasium.envs.registration import register as _register
from gymnasium.envs.registration import registry as _registry

for _id, _world in (
    ("avsn/Inspection-v0", "inspection"),
    ("avsn/Island-v0", "island"),
    ("avsn/Construction-v0", "construction"),
):
    if _id not in _registry:
        _register(id=_id, entry_point="avsn.envs.env:AVSNEnv", kwargs={"world": _world})
