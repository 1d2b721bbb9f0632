"""avsn.perception: from a fisheye frame (or a directly rendered window) to the paper's observation.

Paper sections 3.3.3, 3.3.4 and 3.4. The pieces, each usable on its own:

- :mod:`~avsn.perception.lut_bank`: the equidistant fisheye model and the five-window remap LUT
  bank (cv2 fixed-point maps, cached on disk);
- :mod:`~avsn.perception.detectors`: person detectors behind one interface (``sim``, ``hog``,
  ``onnx-yolo`` in :mod:`~avsn.perception.onnx_yolo`);
- :mod:`~avsn.perception.depth`: depth behind one interface (``sim``, ``none``, ``onnx`` in
  :mod:`~avsn.perception.onnx_depth`);
- :mod:`~avsn.perception.heat`: the heat source (``none``; ``attention`` arrives with issue 7);
- :mod:`~avsn.perception.edges`: the Sobel edge magnitude;
- :mod:`~avsn.perception.fusion`: the fused 96x96x3 image, its normalization statistics, the
  192-D heat vector;
- :mod:`~avsn.perception.pipeline`: the per-frame function the gymnasium environment and the
  ``fusion`` role both call;
- :mod:`~avsn.perception.roles`: the ``frame_acquisition`` and ``fusion`` runtime roles, with the
  video-file and camera sources of :mod:`~avsn.perception.sources`;
- :mod:`~avsn.perception.attention`: the attention model (dataset format, network, training,
  inference, the ``attention_inference`` role); :mod:`~avsn.perception.persondet`: the learned
  person detector (dataset format, network, training, export).

It imports the bottom layer (the camera numbers of the pure-numpy :mod:`avsn.camera_model`) and
``avsn.runtime`` only: never the simulator or the agent, and nothing here imports pybullet.
What drives the simulator through the perception lives in :mod:`avsn.envs`: the gymnasium
environments, the dataset recorders (``avsn-dataset attention``, ``avsn-dataset detector``), the
detector's evaluation, the fusion statistics (``python -m avsn.envs.fusion_stats``) and the
perception benchmark (``python -m avsn.envs.perception_bench``).
"""
