"""Running the project's work on a Ray cluster: the Ray session helper and ``avsn-sweep``.

A composing layer: it imports the bottom layer (``avsn.config``) only. Ray is an optional extra
(``pip install -e '.[ray]'``); importing this package does not import Ray.
"""
