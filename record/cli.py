"""``avsn-record info|export`` and ``avsn-replay``.

Exit codes: 0 done, 1 a run failed, 2 bad input (no such file, not a recording, unknown channel).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import threading
import time

from avsn.config import ConfigError, from_dict, override

from .mcap_file import RECORDER_TOPIC, Recording, RecordingError

USAGE_ERROR = 2
REPLAY_KIND = "avsn.record.replay:ReplayRole"


def _fail(prog: str, message: str, code: int = USAGE_ERROR) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return code


# ---------------------------------------------------------------------- avsn-record
def info_text(rec: Recording) -> str:
    rec.scan()
    lines = [f"{rec.path}  ({rec.path.stat().st_size / 1e6:.1f} MB)" + ("  TRUNCATED: read up to the last "
             "complete chunk" if rec.truncated else "")]  # fmt: skip
    run = rec.metadata.get("avsn.run", {})
    if run:
        lines.append(f"run {run.get('run_id')}  clock {run.get('clock')}  started {run.get('started_utc')}")
    timed = [c for c in rec.channels.values() if c.first_ns is not None and c.topic != RECORDER_TOPIC]
    firsts, lasts = [c.first_ns for c in timed], [c.last_ns for c in timed]
    duration = (max(lasts) - min(firsts)) * 1e-9 if firsts else 0.0
    lines.append(f"duration {duration:.2f} s, {sum(c.count for c in rec.channels.values())} messages")
    lines.append(f"{'TOPIC':32} {'ENCODING':9} {'SCHEMA':26} {'COUNT':>7} {'RATE_HZ':>8}")
    for c in sorted(rec.channels.values(), key=lambda c: c.topic):
        span = ((c.last_ns or 0) - (c.first_ns or 0)) * 1e-9
        rate = (c.count - 1) / span if c.count > 1 and span > 0 else 0.0
        lines.append(f"{c.topic:32} {c.message_encoding:9} {c.schema or '-':26} {c.count:>7} {rate:>8.1f}")
    summary = rec.metadata.get("avsn.recording")
    if summary is None:  # cut short: the last periodic status the recorder wrote
        for ch, msg in rec.records():
            if ch.topic == RECORDER_TOPIC:
                summary = json.loads(msg.data)
        source = "last /avsn/recorder status (the recording was not closed)"
    else:
        source = "avsn.recording"
    if summary:
        drops = {k: v for k, v in summary["dropped"].items() if v}
        early = {k: v for k, v in summary.get("before_start", {}).items() if v}
        lines.append(
            f"drops ({source}): {sum(drops.values())} unseen snapshots {drops or ''}, "
            f"{summary['queue_dropped']} dropped by a full writer queue"
            + (f"; published before the recorder started: {early}" if early else "")
        )
    return "\n".join(lines)


def record_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="avsn-record", description="Inspect and export AVSN recordings (MCAP).",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    i = sub.add_parser("info", help="channels, message counts, duration, drops")
    i.add_argument("path")
    e = sub.add_parser("export", help="one image channel to PNG frames (a folder) or a video (.mp4/.avi)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    e.add_argument("path")
    e.add_argument(
        "--channel", required=True, help="a viewer topic (/camera/fisheye) or a block (camera_raw)"
    )
    e.add_argument("--field", help="the block field to export (default: its first image-like field)")
    e.add_argument("--out", required=True, help="a folder for PNGs, or a .mp4 / .avi file")
    e.add_argument("--fps", type=float, default=10.0, help="video frame rate")
    args = p.parse_args(argv)
    try:
        rec = Recording(args.path)
        if args.command == "info":
            print(info_text(rec))
        else:
            from .export import export

            n = export(rec, args.channel, args.out, args.field, args.fps)
            print(f"{n} frame(s) of {args.channel} -> {args.out}")
    except RecordingError as err:
        return _fail("avsn-record", str(err))
    return 0


# ---------------------------------------------------------------------- avsn-replay
def replay_config(rec: Recording, clock: str | None, from_s: float, to_s: float | None, frames: bool):
    """The recorded run config with replay roles in place of sim (and frame_acquisition)."""
    from avsn.runtime.cli import RECORDER_KIND, WEB_KIND
    from avsn.runtime.run_config import RoleConfig, RunConfig

    info = rec.run_info()
    if "config" not in info or "layout" not in info:
        raise RecordingError(f"{rec.path}: its avsn.run metadata has no run config and layout to replay")
    config = from_dict(RunConfig, info["config"], source=f"{rec.path} (avsn.run)")
    replaced = {"sim", "frame_acquisition"} if frames else {"sim"}
    names = {r.name for r in config.roles}
    if "sim" not in names:
        raise RecordingError(f"{rec.path}: the recorded run has no sim role to replay")
    if frames and "frame_acquisition" not in names:
        raise RecordingError(f"{rec.path}: --frames, but the recorded run has no frame_acquisition role")
    recorded = set(info.get("blocks", []))
    writers = {b: spec["writer"] for b, spec in info["layout"].get("blocks", {}).items()}
    needed = sorted(b for b, w in writers.items() if w in replaced and not b.startswith("status_"))
    missing = [b for b in needed if b not in recorded]
    if missing:
        raise RecordingError(
            f"{rec.path}: replaying {', '.join(sorted(replaced))} needs the blocks {', '.join(needed)}; "
            f"the recording lacks {', '.join(missing)} (record them with --record-blocks)"
        )
    roles = []
    for r in config.roles:
        if r.kind in (RECORDER_KIND, WEB_KIND):
            continue  # watchers of the recorded run; avsn-replay adds its own when asked
        if r.name in replaced:
            params = {"path": str(rec.path), "from_s": from_s, "to_s": to_s}
            # realtime: the role polls at 200 Hz and publishes each frame when its recorded time is due
            r = RoleConfig(
                r.name, REPLAY_KIND, rate_hz=200, heartbeat_s=0.5, startup_timeout_s=120, params=params
            )
        roles.append(r)
    # the replay ends with the recording: no tick limit of the recorded run
    config = dataclasses.replace(config, roles=roles, lockstep_tick_limit=-1)
    if clock:
        config = override(config, [f"clock={clock}"])
    return config


def last_frame(rec: Recording, from_s: float, to_s: float | None) -> int:
    """The last recorded robot_state frame id in the range (what the replay's run waits for)."""
    info = rec.run_info()
    first = last = None
    for s in rec.snapshots(["robot_state"]):
        first = s.capture_ns if first is None else first
        t = (s.capture_ns - first) * 1e-9
        if t >= from_s and (to_s is None or t <= to_s):
            last = s.frame_id
    if last is None:
        raise RecordingError(f"{rec.path}: no robot_state frame in the range ({info.get('run_id')})")
    return last


def _stop_when_answered(sup, frame_id: int, grace_s: float, answer_wait_s: float = 3.0) -> None:
    """Stop the run once the replay has published ``frame_id`` and rl has answered it (or, in a
    realtime run where rl may skip a frame, ``answer_wait_s`` after it was published)."""
    from .blocks_io import BlockError, attach, latest_frame_id

    def handle(block):
        while True:
            try:
                return attach(sup.layout.blocks[block], sup.run_id)
            except BlockError:
                time.sleep(0.1)

    def reached(h) -> bool:
        latest = latest_frame_id(h)
        return latest is not None and latest >= frame_id

    state = handle("robot_state")
    answer = handle("r1_action") if "r1_action" in sup.layout.blocks else None
    while not reached(state):
        time.sleep(0.02)
    deadline = time.monotonic() + answer_wait_s
    while answer is not None and not reached(answer) and time.monotonic() < deadline:
        time.sleep(0.02)
    answered = answer is not None and reached(answer)
    time.sleep(grace_s)
    sup.request_stop(f"replay finished (frame {frame_id} {'answered' if answered else 'published'})")
    for h in (state, answer):
        if h is not None:
            h.close()


def replay_main(argv: list[str] | None = None) -> int:
    from avsn.runtime.cli import _setup_logging, with_watch_roles
    from avsn.runtime.supervisor import Supervisor, UsageError

    p = argparse.ArgumentParser(prog="avsn-replay", description="Replay a recording into a live pipeline.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    p.add_argument("path", help="an MCAP file from avsn-supervisor start --record")
    p.add_argument("--clock", choices=["realtime", "lockstep"], help="default: the recording's clock")
    p.add_argument("--from", dest="from_s", type=float, default=0.0, help="start, s after the first frame")
    p.add_argument("--to", dest="to_s", type=float, default=None, help="end, s after the first frame")
    p.add_argument("--frames", action="store_true",
                   help="also replay fisheye_frame in place of frame_acquisition")  # fmt: skip
    p.add_argument("--run-id")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a run-config key, e.g. --set roles.rl.params.policy=nav2")  # fmt: skip
    p.add_argument("--record", metavar="OUT.mcap", help="record the replayed run")
    p.add_argument("--record-blocks", metavar="B1,B2")
    p.add_argument("--web", metavar="HOST:PORT", help="serve the live web view")
    p.add_argument("--no-live", action="store_true", help="plain snapshots instead of the live table")
    args = p.parse_args(argv)
    try:
        rec = Recording(args.path)
        config = replay_config(rec, args.clock, args.from_s, args.to_s, args.frames)
        if args.overrides:
            config = override(config, args.overrides)
        config = with_watch_roles(config, args.record, args.record_blocks, args.web)
        final = last_frame(rec, args.from_s, args.to_s)
    except (RecordingError, ConfigError, ValueError) as e:
        return _fail("avsn-replay", str(e))
    _setup_logging("replay", logging.INFO if args.no_live or not sys.stdout.isatty() else logging.WARNING)
    sup = Supervisor(config, args.path, run_id=args.run_id, live=False if args.no_live else None)
    try:
        sup.prepare()
    except UsageError as e:
        return _fail("avsn-replay", str(e))
    grace = 0.5 if args.record else 0.2  # the recorder's last poll
    answer_wait = 30.0 if config.clock == "lockstep" else 3.0
    threading.Thread(target=_stop_when_answered, args=(sup, final, grace, answer_wait), daemon=True).start()
    return sup.run()
