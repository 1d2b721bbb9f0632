"""What a TinyRenderer image costs, and why: ``python -m avsn.sim.render_cost [--world W]``.

The fast path's speed is bounded by pybullet's CPU renderer. This measures its cost
model on this machine, in CPU time of this process, so the figures in
docs/benchmarks.md can be reproduced:

- a shaded fragment (a front-facing quad filling a 96 px image),
- a fragment rejected by the depth test (ten stacked quads drawn near-first vs
  far-first; TinyRenderer tests depth before it shades),
- an on-screen triangle (the same quad as a 30 x 30 grid of 1800 triangles),
- back-face culling (the quad wound the other way),
- one world's 96 px window split by body group, and the same camera turned to
  the sky (every triangle transformed, no pixel drawn).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from avsn import camera_model as cm
from avsn.quiet_pybullet import import_pybullet

p = import_pybullet()  # without its "pybullet build time" banner on stdout

SIZE_PX = 96


def _cpu_ms(client: int, view, proj, n: int) -> float:
    t0 = time.process_time()
    for _ in range(n):
        p.getCameraImage(
            SIZE_PX, SIZE_PX, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0, physicsClientId=client
        )
    return (time.process_time() - t0) / n * 1e3


def _quad(client: int, x: float, flip: bool = False, cells: int = 1) -> int:
    """A square facing the camera at the origin (looking +x), filling the view at distance ``x``."""
    ys = np.linspace(-1.0, 1.0, cells + 1) * x
    zs = np.linspace(-1.0, 1.0, cells + 1) * x
    verts = [[x, y, z] for z in zs for y in ys]
    idx = []
    for i in range(cells):
        for j in range(cells):
            a = i * (cells + 1) + j
            b, c, d = a + 1, a + cells + 2, a + cells + 1
            idx += [a, b, c, a, c, d] if flip else [a, c, b, a, d, c]
    vis = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, physicsClientId=client)
    return p.createMultiBody(0, -1, vis, physicsClientId=client)


def fragment_costs(n: int = 200) -> dict[str, float]:
    """ns per shaded / depth-rejected fragment, ns per on-screen triangle, culled quad in ms."""
    c = p.connect(p.DIRECT)
    try:
        view = p.computeViewMatrix([0, 0, 0], [1, 0, 0], [0, 0, 1])
        proj = p.computeProjectionMatrixFOV(60.0, 1.0, 0.05, 100.0)
        px = SIZE_PX * SIZE_PX
        empty = _cpu_ms(c, view, proj, n)
        q = _quad(c, 3.0)
        one = _cpu_ms(c, view, proj, n)
        p.removeBody(q, physicsClientId=c)
        q = _quad(c, 3.0, flip=True)
        culled = _cpu_ms(c, view, proj, n)
        p.removeBody(q, physicsClientId=c)
        q = _quad(c, 3.0, cells=30)
        grid = _cpu_ms(c, view, proj, n)
        p.removeBody(q, physicsClientId=c)
        stacked = {}
        for order in ("near_first", "far_first"):
            xs = [3.0 + k for k in range(10)]
            ids = [_quad(c, x) for x in (xs if order == "near_first" else xs[::-1])]
            stacked[order] = _cpu_ms(c, view, proj, n // 4)
            for b in ids:
                p.removeBody(b, physicsClientId=c)
        shaded_ns = (one - empty) * 1e6 / px
        rejected_ns = (stacked["near_first"] - one) * 1e6 / (9 * px)
        return {
            "empty_ms": empty,
            "shaded_fragment_ns": shaded_ns,
            "depth_rejected_fragment_ns": rejected_ns,
            "far_first_over_near_first": stacked["far_first"] / stacked["near_first"],
            "onscreen_triangle_ns": (grid - one) * 1e6 / (2 * 30 * 30 - 2),
            "culled_quad_ms": culled,
        }
    finally:
        p.disconnect(c)


def scene_costs(world: str, n_poses: int = 20, seed: int = 0) -> dict[str, float]:
    """ms per 96 px window in ``world`` along a drive: whole scene, sky view, each group alone."""
    from avsn.sim.simulator import Simulator

    with Simulator(world, windows=(), window_size_px=SIZE_PX) as sim:
        sim.reset(seed)
        rng = np.random.default_rng(seed)
        views = []
        for k in range(n_poses * 5):
            sim.step(0.35, float(rng.uniform(-1, 1)), windows=())
            if k % 5 == 0:
                eye, rot = sim.camera_pose()
                axis = rot @ cm.yaw_rotation(cm.window_yaw_rad(int(rng.integers(5)))) @ np.eye(3)[0]
                views.append(p.computeViewMatrix(list(eye), list(eye + axis), list(rot[:, 2])))
        sky = [p.computeViewMatrix([0, 0, 50], [0, 0, 60], [1, 0, 0])]
        proj = sim.cameras.window_proj
        c = sim.client

        def per_view(vs) -> float:
            return float(np.mean([_cpu_ms(c, v, proj, 5) for v in vs]))

        s = sim.scene
        groups = {
            "terrain": [s.terrain_id],
            "walls": s.wall_ids,
            "obstacles": s.obstacle_ids,
            "pedestrians": s.pedestrian_ids,
            "rover": [s.rover_id],
        }
        out = {"scene_ms": per_view(views), "sky_view_ms": per_view(sky)}
        poses = {
            b: p.getBasePositionAndOrientation(b, physicsClientId=c) for ids in groups.values() for b in ids
        }
        for name in groups:
            others = [b for g, bs in groups.items() if g != name for b in bs]
            for b in others:  # far below the world: still transformed, never on screen
                p.resetBasePositionAndOrientation(b, [0, 0, -500], [0, 0, 0, 1], physicsClientId=c)
            out[f"{name}_alone_ms"] = per_view(views)
            for b in others:
                p.resetBasePositionAndOrientation(b, *poses[b], physicsClientId=c)
        return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", default="inspection")
    a = parser.parse_args(argv)
    f = fragment_costs()
    print(
        f"TinyRenderer, {SIZE_PX} px, CPU time of this process\n"
        f"  empty image                  {f['empty_ms']:.3f} ms\n"
        f"  shaded fragment              {f['shaded_fragment_ns']:.0f} ns\n"
        f"  depth-rejected fragment      {f['depth_rejected_fragment_ns']:.0f} ns "
        f"(ten layers far-first cost {f['far_first_over_near_first']:.2f}x near-first)\n"
        f"  on-screen triangle           {f['onscreen_triangle_ns']:.0f} ns\n"
        f"  back-facing quad (culled)    {f['culled_quad_ms']:.3f} ms"
    )
    s = scene_costs(a.world)
    print(f"{a.world}: one {SIZE_PX} px window along a drive")
    for key, ms in s.items():
        print(f"  {key:24s} {ms:.3f} ms")


if __name__ == "__main__":
    main()
