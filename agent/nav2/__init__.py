"""The Nav2-like geometric baseline (paper section 3.6): costmap, Smac-2D-like A*, RPP, recoveries.

Load it by name like every policy: ``load_policy("nav2")`` (forward only) or
``load_policy("nav2_reverse")``. docs/nav2.md describes the design and the measured figures.
"""
