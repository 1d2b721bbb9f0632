"""Commands: ``avsn-supervisor start|status|stop|clean`` and ``avsn-proc ROLE --run RUN_ID``.

Bad input (malformed YAML, unknown role, bad parameter, unknown run) exits with code 2 and a
message naming it, before anything is created in /dev/shm. ``python -m avsn.runtime.cli proc ...``
is the entry point the supervisor starts its children with, the same code as ``avsn-proc``.
Exit codes: :data:`EXIT_CODES` (shown by ``--help``).
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import logging
import os
import signal
import sys
import time

from avsn.config import ConfigError, from_dict, override

from . import manifest as mf
from . import sched
from .layout import LayoutError, layout_from_dict
from .registry import RoleKindError, resolve_role_class
from .run_config import RoleConfig, RunConfig, default_run_config_path, load_run_config
from .shm import check_run_id, pid_alive

USAGE_ERROR = 2
EXIT_CODES = """exit codes:
  0  done: the run stopped cleanly / the command did what it says
  1  failed: a role failed during the run (even if restarted, whatever --duration), or a stop
     timed out
  2  bad input, found before anything was created: a malformed config or parameter, an unknown
     run or role, no live run, or several live runs and no --run-id
  3  avsn-proc only: the run's supervisor is gone (killed), the role stopped without being asked"""
STATUS_HELP = """status table: STATE is the role's own state (or the supervisor's: backoff, failed); RATE_HZ
its loop rate, with '<' when its first output block is written below 90 % of the role's
expected_hz (run config); STALE counts steps that found a required input stale, missing or invalid (the
role then skipped the step or, like rl, stopped the robot). AGE_MS is the age of a block's latest
data; '!' after it: that data is marked invalid (valid=0, "no meaningful data")."""


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in every option's help, and epilogs kept as written."""


def _fail(prog: str, message: str, code: int = USAGE_ERROR) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return code


def _setup_logging(tag: str, level: int) -> None:
    logging.basicConfig(
        level=level, format=f"%(asctime)s [{tag}] %(levelname)s %(message)s", stream=sys.stderr, force=True
    )


# ---------------------------------------------------------------------- avsn-supervisor
def _supervisor_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="avsn-supervisor",
        description="Run and inspect AVSN runs.",
        epilog=EXIT_CODES + "\n\n" + STATUS_HELP,
        formatter_class=_Formatter,
    )
    sub = p.add_subparsers(dest="command", required=True)
    kw = dict(formatter_class=_Formatter, epilog=EXIT_CODES)
    s = sub.add_parser("start", help="start a run (default: the AVSN pipeline) and supervise it", **kw)
    s.add_argument("--config", help=f"run config YAML (None: {default_run_config_path().name}, packaged)")
    s.add_argument("--run-id", help="run id (None: date-time-pid)")
    s.add_argument("--duration", type=float, help="stop cleanly after this many seconds (None: at Ctrl-C)")
    s.add_argument("--except", dest="except_roles", action="append", default=[], metavar="ROLE",
                   help="do not start ROLE (run it yourself with avsn-proc ROLE --run RUN_ID)")  # fmt: skip
    s.add_argument(
        "--clock", choices=["realtime", "lockstep"], help="override the config's clock (None: the config's)"
    )
    s.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a run-config key, e.g. --set lockstep_tick_limit=100")  # fmt: skip
    s.add_argument("--no-live", action="store_true", help="plain snapshots instead of the live table")
    s.add_argument("--record", metavar="PATH.mcap", help="record the run to an MCAP file (docs/record.md)")
    s.add_argument("--record-blocks", metavar="B1,B2", help="blocks to record (default: what a replay needs)")
    s.add_argument("--web", metavar="HOST:PORT", help="serve the live web view, e.g. 127.0.0.1:8080")
    s.add_argument("-v", "--verbose", action="store_true")
    st = sub.add_parser("status", help="print the status table of a live run",
                        formatter_class=_Formatter, epilog=EXIT_CODES + "\n\n" + STATUS_HELP)  # fmt: skip
    st.add_argument("--run-id", help="the run (None: the one live run)")
    sp = sub.add_parser("stop", help="stop a live run cleanly", **kw)
    sp.add_argument("--run-id", help="the run (None: the one live run)")
    sp.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the supervisor")
    sub.add_parser(
        "clean",
        help="remove what dead runs of ours left: segments, semaphores, dirs of runs that ended clean "
        "(dirs of failed or killed runs keep their logs)",
        **kw,
    )
    return p


def _pick_run(run_id: str | None) -> tuple[dict | None, str | None]:
    if run_id is not None:
        try:
            check_run_id(run_id)
            m = mf.read_manifest(run_id)
        except (ValueError, mf.ManifestError) as e:
            return None, str(e)
        if not pid_alive(int(m.get("supervisor_pid", 0))):
            return None, f"run '{run_id}' is not live (its supervisor {m.get('supervisor_pid')} is gone)"
        return m, None
    runs = mf.live_runs()
    if not runs:
        return None, "no live run"
    if len(runs) > 1:
        ids = ", ".join(r["run_id"] for r in runs)
        return None, f"several live runs ({ids}); pick one with --run-id"
    return runs[0], None


def _cmd_start(args) -> int:
    from .supervisor import Supervisor, UsageError

    if args.duration is not None and not args.duration > 0:
        return _fail("avsn-supervisor", f"--duration must be > 0, got {args.duration}")
    try:
        config = load_run_config(args.config)
        if args.clock:
            config = override(config, [f"clock={args.clock}"])
        if args.overrides:
            config = override(config, args.overrides)
    except ConfigError as e:
        return _fail("avsn-supervisor", f"bad run config: {e}")
    try:
        config = with_watch_roles(config, args.record, args.record_blocks, args.web)
    except ValueError as e:
        return _fail("avsn-supervisor", str(e))
    _setup_logging(
        "supervisor",
        logging.DEBUG
        if args.verbose
        else logging.WARNING
        if not args.no_live and sys.stdout.isatty()
        else logging.INFO,
    )
    sup = Supervisor(
        config,
        args.config or str(default_run_config_path()),
        run_id=args.run_id,
        except_roles=tuple(args.except_roles),
        duration_s=args.duration,
        live=False if args.no_live else None,
    )
    try:
        sup.prepare()
    except UsageError as e:
        return _fail("avsn-supervisor", str(e))
    return sup.run()


# roles of the composing layer avsn.record / avsn.web, named by import path (runtime never imports them)
RECORDER_KIND = "avsn.record.recorder:RecorderRole"
WEB_KIND = "avsn.web.role:WebRole"


def with_watch_roles(config: RunConfig, record: str | None, record_blocks: str | None, web: str | None):
    """The run config plus a recorder and/or a web-view role (``--record``, ``--web``)."""
    extra = []
    if record_blocks and not record:
        raise ValueError("--record-blocks needs --record PATH")
    if record:
        blocks = [b.strip() for b in record_blocks.split(",") if b.strip()] if record_blocks else []
        extra.append(RoleConfig("recorder", RECORDER_KIND, rate_hz=200, heartbeat_s=0.5, stop_timeout_s=10,
                                params={"path": record, "blocks": blocks}))  # fmt: skip
    if web:
        host, sep, port = web.rpartition(":")
        if not sep or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--web: expected HOST:PORT (e.g. 127.0.0.1:8080), got {web!r}")
        extra.append(RoleConfig("web", WEB_KIND, rate_hz=10, heartbeat_s=0.5,
                                params={"host": host or "127.0.0.1", "port": int(port)}))  # fmt: skip
    return dataclasses.replace(config, roles=[*config.roles, *extra]) if extra else config


def _cmd_status(args) -> int:
    from .status_view import StatusView

    m, err = _pick_run(args.run_id)
    if m is None:
        return _fail("avsn-supervisor", err)
    layout = layout_from_dict(m["layout"])
    view = StatusView(m["run_id"], layout, m["roles"])
    try:
        view.render()
        time.sleep(0.5)  # two samples: update rates
        print(view.render(f"run {m['run_id']}  supervisor pid {m['supervisor_pid']}  clock {m['clock']}  "
                          f"started {m['started_utc']}"))  # fmt: skip
    finally:
        view.close()
    return 0


def _cmd_stop(args) -> int:
    m, err = _pick_run(args.run_id)
    if m is None:
        return _fail("avsn-supervisor", err)
    pid = int(m["supervisor_pid"])
    os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + args.timeout
    while pid_alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if pid_alive(pid):
        return _fail(
            "avsn-supervisor",
            f"supervisor {pid} of run {m['run_id']} did not stop within {args.timeout:g} s",
            1,
        )
    print(f"run {m['run_id']} stopped")
    return 0


def _cmd_clean(args) -> int:
    from . import semaphores
    from .cleanup import clean_runs

    report = clean_runs()
    sems = semaphores.sweep()
    for name in report.segments:
        print(f"removed segment /dev/shm/{name}")
    for name in sems:
        print(f"removed semaphore /dev/shm/sem.{name.lstrip('/')}")
    for d in report.removed_dirs:
        print(f"removed run dir {d}")
    for d in report.kept_failed:
        print(f"kept run dir {d} (the run failed or was killed: its logs are there)")
    if report.not_ours:
        print(f"left {len(report.not_ours)} dir(s) under {mf.runs_root()} not made by a run of ours")
    print(
        f"clean: {len(report.segments)} segment(s), {len(sems)} semaphore(s) and "
        f"{len(report.removed_dirs)} run dir(s) removed; {len(report.kept_failed)} failed run dir(s) kept"
    )
    return 0


def supervisor_main(argv: list[str] | None = None) -> int:
    args = _supervisor_parser().parse_args(argv)
    handler = {"start": _cmd_start, "status": _cmd_status, "stop": _cmd_stop, "clean": _cmd_clean}[
        args.command
    ]
    code = handler(args)
    if argv is None:
        sys.exit(code)
    return code


# ---------------------------------------------------------------------- avsn-proc
def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGTERM us when the supervisor dies (PR_SET_PDEATHSIG), then close the race."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the loop's parent-pid check still stops us within ~20 ms
    if os.getppid() != parent_pid:
        sys.exit(0)


def proc_main(argv: list[str] | None = None) -> int:
    from .role import EXIT_SUPERVISOR_GONE, RoleContext, RoleLoop

    p = argparse.ArgumentParser(
        prog="avsn-proc",
        description="Run one role of a live run in the foreground.",
        epilog=EXIT_CODES,
        formatter_class=_Formatter,
    )
    p.add_argument("role", help="the role's name in the run")
    p.add_argument("--run", required=True, metavar="RUN_ID", help="the live run")
    p.add_argument("--supervised", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)

    def done(code: int) -> int:
        if argv is None:
            sys.exit(code)
        return code

    supervisor_pid = int(os.environ.get("AVSN_SUPERVISOR_PID", "0")) if args.supervised else None
    if args.supervised:
        _die_with_parent(supervisor_pid)
    try:
        check_run_id(args.run)
        m = mf.read_manifest(args.run)
    except (ValueError, mf.ManifestError) as e:
        return done(_fail("avsn-proc", str(e)))
    if not args.supervised and not pid_alive(int(m.get("supervisor_pid", 0))):
        return done(
            _fail(
                "avsn-proc",
                f"run '{args.run}' is not live (its supervisor {m.get('supervisor_pid')} is gone)",
            )
        )
    roles = {r["name"]: r for r in m["roles"]}
    if args.role not in roles:
        return done(
            _fail("avsn-proc", f"unknown role '{args.role}' in run {args.run} (roles: {', '.join(roles)})")
        )
    entry = roles[args.role]
    if not args.supervised and not entry["external"]:
        return done(
            _fail(
                "avsn-proc",
                f"role '{args.role}' is run by the supervisor of {args.run}; "
                f"start the run with --except {args.role}",
            )
        )
    try:
        config = from_dict(RunConfig, m["config"], source="manifest")
        layout = layout_from_dict(m["layout"], source="manifest")
        role_cfg = next(r for r in config.roles if r.name == args.role)
        cls = resolve_role_class(role_cfg.kind)
        params = from_dict(cls.Params, role_cfg.params, source=f"roles.{args.role}.params")
    except (ConfigError, LayoutError, RoleKindError) as e:
        return done(_fail("avsn-proc", str(e)))
    _setup_logging(args.role, logging.DEBUG if args.verbose else logging.INFO)
    log = logging.getLogger(f"avsn.role.{args.role}")
    try:  # before the role exists: the threads its setup starts (torch's) inherit the policy
        sched.apply(role_cfg.scheduling)
    except sched.SchedulingError as e:
        return done(_fail("avsn-proc", f"role '{args.role}': {e.strerror}", 1))
    ctx = RoleContext(args.run, role_cfg, entry["index"], layout, config.clock, log)
    role = cls(ctx, params)
    watch_pid = supervisor_pid if args.supervised else int(m["supervisor_pid"])
    loop = RoleLoop(role, supervisor_pid=watch_pid, is_parent=args.supervised)
    log.info(
        "role %s (%s) starting in run %s, pid %d, scheduling %s",
        *(args.role, role_cfg.kind, args.run, os.getpid(), sched.current()),
    )
    code = loop.run()
    if code == EXIT_SUPERVISOR_GONE:
        log.error(
            "role %s stopped: the supervisor of run %s is gone (exit code %d)", args.role, args.run, code
        )
    else:
        log.info("role %s stopped (exit code %d)", args.role, code)
    return done(code)


if __name__ == "__main__":
    command, rest = (sys.argv[1], sys.argv[2:]) if len(sys.argv) > 1 else ("", [])
    if command == "proc":
        sys.exit(proc_main(rest))
    if command == "supervisor":
        sys.exit(supervisor_main(rest))
    sys.exit(_fail("python -m avsn.runtime.cli", "expected 'proc ...' or 'supervisor ...'"))
