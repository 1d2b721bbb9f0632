"""avsn.perception.persondet: a small pure-torch person detector trained on our own renders
(issue 7 item 5; paper 3.3.3 and 3.4 use a pretrained YOLOv11n, which cannot be downloaded here).

- :mod:`.data`: ``avsn-dataset detector``, rendered windows with boxes from the person mask;
- :mod:`.net`: the CenterNet-style network (center heatmap, size and offset heads, stride 4);
- :mod:`.targets`, :mod:`.losses`, :mod:`.decode`: training targets, losses, peak decoding;
- :mod:`.train`: ``avsn-train detector``;
- :mod:`.evaluate`: precision / recall at IoU 0.5 against the ``sim`` oracle and ``hog``;
- :mod:`.detector`: :class:`LearnedDetector`, the ``learned`` detector of
  :mod:`avsn.perception.detectors`.
"""
