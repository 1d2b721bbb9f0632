"""The line every run ends with: how many frames each role put out, and at what rate."""

from __future__ import annotations


def frame_summary(blocks: dict, children: list, uptime_s: float) -> str:
    """``frames: sim 150 (10.0/s), fusion 149 (9.9/s) ... over 15.0 s``: the publish count of
    each role's first output block (kept across restarts, unlike the role's own step counter)."""
    parts = []
    for c in children:
        out = next(
            (b for name, b in blocks.items() if b.spec.writer == c.name and not name.startswith("status_")),
            None,
        )
        if out is None:
            continue
        n = out.publish_count
        rate = n / uptime_s if uptime_s > 0 else 0.0
        parts.append(f"{c.name} {n} ({rate:.1f}/s)")
    if not parts:
        return ""
    return f"frames: {', '.join(parts)} over {uptime_s:.1f} s"
