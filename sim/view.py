"""Top-down map of a world beside its fisheye frame, as a PNG (for people to check a world)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patches, transforms

from avsn import camera_model as cm
from avsn.sim.simulator import Simulator

PED_COLORS = ("tab:red", "tab:purple", "tab:cyan")


def _draw_map(ax, sim: Simulator) -> None:
    lay = sim.layout
    t = lay.terrain
    ny, nx = t.shape
    extent = (t.x0_m, t.x0_m + (nx - 1) * t.res_m, t.y0_m, t.y0_m + (ny - 1) * t.res_m)
    im = ax.imshow(t.heights_m, origin="lower", extent=extent, cmap="gist_earth", alpha=0.55)
    plt.colorbar(im, ax=ax, fraction=0.035, pad=0.02, label="terrain height (m)")
    for ob in lay.obstacles:
        color = ob.parts[0].rgba[:3]
        if ob.is_circle:
            ax.add_patch(patches.Circle(ob.footprint[:2], ob.footprint[2], fc=color, ec="k", lw=0.6))
        else:
            x, y, hx, hy, yaw = ob.footprint
            rect = patches.Rectangle((-hx, -hy), 2 * hx, 2 * hy, fc=color, ec="k", lw=0.6)
            rect.set_transform(transforms.Affine2D().rotate(yaw).translate(x, y) + ax.transData)
            ax.add_patch(rect)
    for x, y, hx, hy, _ in lay.rects[:4]:
        ax.add_patch(patches.Rectangle((x - hx, y - hy), 2 * hx, 2 * hy, fc="0.35", ec="none"))
    gx0, gx1, gy0, gy1 = lay.goal_area_bounds
    ax.add_patch(
        patches.Rectangle(
            (gx0, gy0), gx1 - gx0, gy1 - gy0, fill=False, ls="--", ec="tab:green", lw=1.5, label="goal area"
        )
    )
    for k, route in enumerate(sim.peds.routes):
        col = PED_COLORS[k % len(PED_COLORS)]
        loop = np.vstack([route, route[:1]])
        ax.plot(loop[:, 0], loop[:, 1], "-", color=col, lw=1.2, alpha=0.8)
        ax.plot(route[:, 0], route[:, 1], "o", color=col, ms=3)
        px, py = sim.peds.pos[k]
        ax.add_patch(patches.Circle((px, py), sim.world_cfg.pedestrians.radius_m, fc=col, ec="k", zorder=5))
        vx, vy = sim.peds.vel[k]
        ax.arrow(px, py, vx, vy, color=col, width=0.05, zorder=5)
        ax.text(px + 0.35, py + 0.35, f"P{k + 1}", color=col, fontsize=8, weight="bold", zorder=6)
    s, rc = sim.rover.state, sim.cfg.rover
    body = patches.Rectangle(
        (-rc.length_m / 2, -rc.width_m / 2), rc.length_m, rc.width_m, fc="gold", ec="k", zorder=6
    )
    body.set_transform(transforms.Affine2D().rotate(s.yaw).translate(s.x, s.y) + ax.transData)
    ax.add_patch(body)
    ax.arrow(s.x, s.y, 0.9 * math.cos(s.yaw), 0.9 * math.sin(s.yaw), color="k", width=0.06, zorder=7)
    for k, yaw_deg in enumerate(cm.WINDOW_YAWS_DEG):  # the five window directions
        a = s.yaw + math.radians(yaw_deg)
        ax.plot(
            [s.x, s.x + 3 * math.cos(a)],
            [s.y, s.y + 3 * math.sin(a)],
            ":",
            color="k",
            lw=0.8 if k != 2 else 1.4,
        )
    ax.plot(*sim.goal_xy, marker="*", ms=16, color="tab:green", mec="k", zorder=7, label="goal")
    ax.set_xlim(extent[0] - 0.5, extent[1] + 0.5)
    ax.set_ylim(extent[2] - 0.5, extent[3] + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8)
    counts = f"{len(lay.obstacles)} obstacles, {sim.peds.count} pedestrians"
    ax.set_title(f"{sim.world_cfg.name}: {counts} (seed {lay.seed})")


def view_figure(sim: Simulator):
    """The figure of :func:`render_view`: map, fisheye, person mask and range on top, the five
    fast-path windows below, in one row of equal panels."""
    fe = sim.render_fisheye()
    windows = sim.render_windows(range(len(cm.WINDOW_YAWS_DEG)))
    fig = plt.figure(figsize=(17, 11.5), layout="constrained")
    rows = fig.add_gridspec(2, 1, height_ratios=(2, 0.62))
    # the top and bottom rows have grids of their own: sharing the top's column widths made the
    # first window (under the wide map) larger than the other four and out of line with them
    top = rows[0].subgridspec(2, 5, width_ratios=(1.35, 0.5, 0.5, 0.5, 0.5))
    bottom = rows[1].subgridspec(1, len(cm.WINDOW_YAWS_DEG))
    _draw_map(fig.add_subplot(top[0:2, 0]), sim)
    ax = fig.add_subplot(top[0:2, 1:4])
    ax.imshow(fe.rgb)
    ax.set_title("fisheye 640 x 640, equidistant, 160 deg")
    ax.axis("off")
    ax = fig.add_subplot(top[0, 4])
    ax.imshow(fe.person_id, cmap="tab10", vmin=0, vmax=9, interpolation="nearest")
    ax.set_title("person id (0 = nobody)")
    ax.axis("off")
    ax = fig.add_subplot(top[1, 4])
    ax.imshow(np.where(fe.depth_m > 0, np.minimum(fe.depth_m, 10.0), np.nan), cmap="viridis")
    ax.set_title("range along ray (0-10 m)")
    ax.axis("off")
    # windows left to right as the rover sees them: +60 (index 4) ... -60 (index 0)
    for col, k in enumerate(reversed(range(len(cm.WINDOW_YAWS_DEG)))):
        ax = fig.add_subplot(bottom[0, col])
        ax.imshow(windows[k].rgb)
        ax.set_title(f"window {k} ({cm.WINDOW_YAWS_DEG[k]:+.0f} deg), direct", fontsize=9)
        ax.axis("off")
    return fig


def render_view(sim: Simulator, out: str | Path) -> Path:
    """Write the map, the fisheye frame, its person mask and range image, and the five
    fast-path windows rendered directly, to ``out`` (PNG)."""
    fig = view_figure(sim)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def face_nearest_pedestrian(sim: Simulator) -> None:
    """Turn the rover toward its nearest pedestrian (so the frame shows a person)."""
    if sim.peds.count == 0:
        return
    s = sim.rover.state
    k = int(np.argmin(np.linalg.norm(sim.peds.pos - [s.x, s.y], axis=1)))
    dx, dy = sim.peds.pos[k] - [s.x, s.y]
    yaw = math.atan2(dy, dx)
    if not sim.rover.collides(s.x, s.y, yaw):
        sim.place_robot(s.x, s.y, yaw)
