"""The status table: per role (state, pid, loop rate, step time p50/p99, heartbeat age, restarts)
and per block (update rate, data age, frame, read retries), read from the run's blocks.

Used by the supervisor's live display and by ``avsn-supervisor status`` in another process; both
only read blocks (the supervisor's own view of each child comes from the control block).
"""

from __future__ import annotations

import contextlib
import time

from .block import Block, BlockError
from .layout import Layout
from .states import ChildState, RoleState, name_of

SLOW_FRACTION = 0.9  # a role whose output rate is below this fraction of expected_hz is flagged
LEGEND = (
    "STALE: steps that found a required input stale, missing or invalid (skipped, or rl stopped "
    "the robot); '<' after RATE_HZ: output below 90 % of the role's expected_hz; "
    "'!' after AGE_MS: the latest data is marked invalid. (avsn-supervisor status --help)"
)


def role_label(role: dict) -> str:
    """The role's name, with the policy it runs when it has one (``rl (policy goal_seek_scan)``)."""
    policy = role.get("policy")
    return f"{role['name']} (policy {policy})" if policy else role["name"]


class StatusView:
    """Attached read handles on every block of a run, and the rates between two samples."""

    def __init__(self, run_id: str, layout: Layout, roles: list[dict]):
        self.run_id = run_id
        self.layout = layout
        self.roles = roles
        self.blocks: dict[str, Block] = {}
        for name, spec in layout.blocks.items():
            with contextlib.suppress(BlockError):
                self.blocks[name] = Block.attach(spec, run_id)
        self._prev: dict[str, tuple[float, int]] = {}
        self._have_rates = False

    def close(self) -> None:
        for b in self.blocks.values():
            b.close()
        self.blocks = {}

    def render(self, header: str = "", events: list[str] | None = None) -> str:
        now_s = time.monotonic()
        now_ns = time.monotonic_ns()
        control = self.blocks.get("control")
        csnap = control.read() if control else None
        lines = [header] if header else []
        rates = self._block_rates(now_s)
        lines.append(
            f"{'ROLE':<30}{'STATE':<10}{'PID':>8}{'RATE_HZ':>9}{'P50_MS':>8}{'P99_MS':>8}"
            f"{'HB_AGE_MS':>10}{'RESTARTS':>9}{'STALE':>7}{'ERR':>5}"
        )
        for r in self.roles:
            i, name, label = r["index"], r["name"], role_label(r)
            sup_state = name_of(ChildState, csnap.data["role_state"][i]) if csnap else "?"
            restarts = int(csnap.data["role_restarts"][i]) if csnap else 0
            st = self.blocks.get(f"status_{name}")
            snap = st.read() if st else None
            if not snap:
                lines.append(f"{label:<30}{sup_state:<10}{'-':>8}")
                continue
            d = snap.data
            state = name_of(RoleState, d["state"])
            if sup_state in ("backoff", "failed", "pending"):
                state = sup_state
            hb_ms = (now_ns - int(d["heartbeat_ns"])) * 1e-6
            rate = f"{float(d['loop_rate_hz']):.1f}" + ("<" if self._slow(r, rates) else " ")
            lines.append(
                f"{label:<30}{state:<10}{int(d['pid']):>8}{rate:>9}"
                f"{float(d['loop_p50_ms']):>8.2f}{float(d['loop_p99_ms']):>8.2f}{hb_ms:>10.0f}"
                f"{restarts:>9}{int(d['stale_inputs']):>7}{int(d['errors']):>5}"
            )
        lines.append("")
        lines.append(
            f"{'BLOCK':<26}{'WRITER':<20}{'RATE_HZ':>9}{'AGE_MS':>10}{'FRAME':>9}{'RETRIES':>9}{'FAILS':>7}"
        )
        for name, b in self.blocks.items():
            if name.startswith("status_") or name == "control":
                continue
            count = b.publish_count
            rate = rates.get(name, 0.0)
            if count:
                _, capture_ns, frame, valid = b.latest_meta()
                age = f"{(now_ns - capture_ns) * 1e-6:.1f}" + (" " if valid else "!")
                frame_s = str(frame)
            else:
                age, frame_s = "-", "-"
            retries, fails = b.shared_retries
            lines.append(
                f"{name:<26}{b.spec.writer:<20}{rate:>9.1f}{age:>10}{frame_s:>9}{retries:>9}{fails:>7}"
            )
        if events:
            lines.append("")
            lines.extend(events[-6:])
        lines.append("")
        lines.append(LEGEND)
        return "\n".join(lines)

    def _block_rates(self, now_s: float) -> dict[str, float]:
        """Writes per second of every block since the previous render (0 at the first)."""
        rates = {}
        for name, b in self.blocks.items():
            count = b.publish_count
            prev = self._prev.get(name)
            rates[name] = (count - prev[1]) / (now_s - prev[0]) if prev and now_s > prev[0] else 0.0
            self._prev[name] = (now_s, count)
        self._have_rates = self._have_rates or bool(self._prev and any(rates.values()))
        return rates

    def _slow(self, role: dict, rates: dict[str, float]) -> bool:
        """Whether the role's first output block is written below SLOW_FRACTION of expected_hz."""
        expected = role.get("expected_hz")
        out = next(
            (
                n
                for n, s in self.layout.blocks.items()
                if s.writer == role["name"] and not n.startswith("status_")
            ),
            None,
        )
        if not expected or out is None or not self._have_rates:
            return False
        return rates.get(out, 0.0) < SLOW_FRACTION * expected
