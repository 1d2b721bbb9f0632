"""avsn-bench-soak: run the pipeline for a long time and watch every role's memory, fds and segments.

Starts ``avsn-supervisor start`` (the default run unless ``--config``) for ``--minutes``, samples
every ``--interval-s`` each role process's RSS (``/proc/PID/status`` VmRSS), its open file
descriptors (``/proc/PID/fd``) and the run's segments in /dev/shm, and reports for each role the
slope of a line through the samples after ``--warmup-minutes``, in MB per hour and
in percent of the role's RSS per hour (target: no role above 1 %/h). The slope is Theil-Sen's
(the median of the slopes between every two samples), so a sample that catches a model run's
temporaries does not tilt it; the RSS range is reported beside it. The samples are written to
``--json`` after every sample, so a soak cut short still has its data; ``--from-json`` re-renders.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from avsn.cli_help import HelpParser
from avsn.runtime.block import Block
from avsn.runtime.layout import layout_from_dict
from avsn.runtime.manifest import ManifestError, read_manifest
from avsn.runtime.memory import rss_parts_mb
from avsn.runtime.shm import list_segments

TARGET_PCT_PER_H = 1.0
BASELINE_WINDOW_MIN = 5.0  # the windows of the resting-level slope (baseline_slope)


def proc_sample(pid: int) -> dict | None:
    """RSS (MB), its anonymous / file / shared-memory parts and the open fds of a live process,
    or None when it is gone."""
    try:
        parts = rss_parts_mb(pid)
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, ValueError):
        return None
    if "VmRSS" not in parts:  # a zombie has no memory lines
        return None
    return {
        "rss_mb": parts["VmRSS"],
        "anon_mb": parts.get("RssAnon", 0.0),
        "file_mb": parts.get("RssFile", 0.0),
        "shmem_mb": parts.get("RssShmem", 0.0),
        "fds": fds,
    }


def theil_sen(t: np.ndarray, y: np.ndarray) -> float:
    """The median of the slopes between every two samples: a line fit that a few samples taken
    in the middle of a model run (its temporaries mapped, tens of MB for a moment) do not tilt."""
    i, j = np.triu_indices(len(t), k=1)
    dt = t[j] - t[i]
    ok = dt > 0
    return float(np.median((y[j] - y[i])[ok] / dt[ok])) if ok.any() else 0.0


def baseline_slope(t_h: np.ndarray, y: np.ndarray, window_h: float) -> float | None:
    """Theil-Sen slope (per hour) through the 10th percentile of each ``window_h`` window: the
    role's resting level, which the samples caught in a model run (tens of MB of temporaries for a
    moment, more of them when the load falls and the model runs more often) do not lift. None with
    fewer than three windows."""
    k = np.floor((t_h - t_h[0]) / window_h).astype(int)
    # each window's 10th percentile of the times too: on a steady ramp both give one point of it
    pts = [(float(np.percentile(t_h[k == w], 10)), float(np.percentile(y[k == w], 10))) for w in np.unique(k)]
    if len(pts) < 3:
        return None
    return theil_sen(np.array([t for t, _ in pts]), np.array([v for _, v in pts]))


def _fit_samples(pts: list[tuple[float, dict]], warmup_s: float) -> list[tuple[float, dict]]:
    """The longest stretch of one process (a restart starts a new one), each after its warm-up."""
    runs: list[list[tuple[float, dict]]] = []
    for t, p in pts:
        if not runs or runs[-1][0][1]["pid"] != p["pid"]:
            runs.append([])
        runs[-1].append((t, p))
    kept = [
        [(t, p) for t, p in r if t >= max(warmup_s, r[0][0] + (warmup_s if i else 0))]
        for i, r in enumerate(runs)
    ]
    return max(kept, key=len) if kept else []


def slopes(samples: list[dict], warmup_s: float) -> dict[str, dict]:
    """Per role: the slope (Theil-Sen, per hour) of RSS and fds after the warm-up, over the longest
    stretch of one process (a restarted role's new process gets its own warm-up)."""
    out: dict[str, dict] = {}
    names = sorted({n for s in samples for n in s["roles"]})
    for name in names:
        allpts = [(s["t_s"], s["roles"][name]) for s in samples if name in s["roles"]]
        pids = {p["pid"] for _, p in allpts}
        pts = _fit_samples(allpts, warmup_s)
        if len(pts) < 3:
            out[name] = {"samples": len(pts), "restarted": len(pids) > 1}
            continue
        t_h = np.array([t for t, _ in pts]) / 3600.0
        rss = np.array([p["rss_mb"] for _, p in pts])
        fds = np.array([p["fds"] for _, p in pts], np.float64)
        rss_slope = theil_sen(t_h, rss)
        base = baseline_slope(t_h, rss, BASELINE_WINDOW_MIN / 60.0)
        parts = {
            f"{part}_mb_per_h": theil_sen(t_h, np.array([p[f"{part}_mb"] for _, p in pts]))
            for part in ("anon", "file", "shmem")
            if all(f"{part}_mb" in p for _, p in pts)  # soaks before the parts were sampled lack them
        }
        parts.update({f"{part}_last_mb": float(pts[-1][1][f"{part}_mb"]) for part in ("anon", "file", "shmem")
                      if f"{part}_mb_per_h" in parts})  # fmt: skip
        out[name] = {
            "samples": len(pts),
            "span_min": float((t_h[-1] - t_h[0]) * 60),
            "rss_first_mb": float(rss[0]),
            "rss_last_mb": float(rss[-1]),
            "rss_mb_per_h": rss_slope,
            "rss_pct_per_h": 100.0 * rss_slope / float(rss[0]),
            "fds_per_h": theil_sen(t_h, fds),
            "rss_min_mb": float(rss.min()),
            "rss_max_mb": float(rss.max()),
            "fds_first": int(fds[0]),
            "fds_last": int(fds[-1]),
            "restarted": len(pids) > 1,
            "base_mb_per_h": base,
            "base_pct_per_h": None if base is None else 100.0 * base / float(rss[0]),
            **parts,
        }
    segs = [(s["t_s"], s["segments"]) for s in samples if s["t_s"] >= warmup_s]
    if segs:
        out["_segments"] = {"first": segs[0][1], "last": segs[-1][1], "max": max(n for _, n in segs)}
    return out


def render(data: dict) -> str:
    s = data["slopes"]
    lines = [
        f"avsn-bench-soak: {data['command']}",
        f"ran {data['elapsed_min']:.1f} of {data['minutes']:g} min; slopes after a "
        f"{data['warmup_minutes']:g} min warm-up; load average {data['load_start']:.1f} at start, "
        f"{data['load_end']:.1f} at end on {os.cpu_count()} cpus",
        f"{'ROLE':<22}{'N':>5}{'SPAN_MIN':>9}{'RSS_MB':>16}{'MB/H':>8}{'%/H':>7}{'FDS':>10}{'FDS/H':>7}"
        "  VERDICT",
    ]
    for name, r in s.items():
        if name.startswith("_"):
            continue
        if "rss_mb_per_h" not in r:
            lines.append(f"{name:<22}{r['samples']:>5}  too few samples after the warm-up of one process")
            continue
        ok = r["rss_pct_per_h"] <= TARGET_PCT_PER_H and r["fds_last"] <= r["fds_first"] + 2
        verdict = ("ok" if ok else "GROWS") + (" (restarted)" if r["restarted"] else "")
        lines.append(
            f"{name:<22}{r['samples']:>5}{r['span_min']:>9.1f}"
            f"{r['rss_first_mb']:>8.1f}->{r['rss_last_mb']:<6.1f}{r['rss_mb_per_h']:>8.2f}"
            f"{r['rss_pct_per_h']:>7.2f}{r['fds_first']:>5}->{r['fds_last']:<4}{r['fds_per_h']:>7.1f}"
            f"  {verdict}; range {r['rss_min_mb']:.1f}-{r['rss_max_mb']:.1f} MB"
        )
    lines += _render_parts(s)
    if "_segments" in s:
        g = s["_segments"]
        lines.append(
            f"segments of the run: {g['first']} after the warm-up, {g['last']} at the end (max {g['max']})"
        )
    if data.get("ended_early"):
        lines.append(f"the run ended before its time: {data['ended_early']}")
    lines.append(f"target: no role grows by more than {TARGET_PCT_PER_H:g} %/h of its RSS after the warm-up")
    return "\n".join(lines)


def _render_parts(s: dict) -> list[str]:
    """Where the RSS is and what moves: anonymous (heap, model temporaries), file (library code
    paged in), shared memory (segments touched); and the resting-level slope beside the verdict's."""
    rows = {n: r for n, r in s.items() if not n.startswith("_") and "rss_mb_per_h" in r}
    if not rows:
        return []
    out = [
        f"RSS parts at the end and their slopes (MB/h); BASE: the slope of each {BASELINE_WINDOW_MIN:g} min "
        "window's 10th percentile (not the verdict's)",
        f"{'ROLE':<22}{'ANON':>8}{'/H':>7}{'FILE':>8}{'/H':>7}{'SHMEM':>8}{'/H':>7}"
        f"{'BASE MB/H':>11}{'BASE %/H':>10}",
    ]
    for name, r in rows.items():
        cells = "".join(
            f"{r[f'{part}_last_mb']:>8.1f}{r[f'{part}_mb_per_h']:>7.2f}"
            if f"{part}_mb_per_h" in r
            else f"{'-':>8}{'-':>7}"
            for part in ("anon", "file", "shmem")
        )
        base = r.get("base_mb_per_h")
        base_txt = f"{base:>11.2f}{r['base_pct_per_h']:>10.2f}" if base is not None else f"{'-':>11}{'-':>10}"
        out.append(f"{name:<22}{cells}{base_txt}")
    return out


def _attach_control(run_id: str, deadline: float) -> tuple[Block, dict]:
    while time.monotonic() < deadline:
        try:
            m = read_manifest(run_id)
            return Block.attach(layout_from_dict(m["layout"]).blocks["control"], run_id), m
        except (ManifestError, OSError, ValueError):
            time.sleep(0.2)
    raise RuntimeError(f"run {run_id} did not come up")


def main(argv: list[str] | None = None) -> int:
    p = HelpParser(
        prog="avsn-bench-soak",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--minutes", type=float, default=60.0, help="how long the run lasts")
    p.add_argument("--warmup-minutes", type=float, default=5.0, help="samples before this are not fitted")
    p.add_argument("--interval-s", type=float, default=30.0, help="seconds between samples")
    p.add_argument("--config", help="run config (None: the default AVSN pipeline)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--json", help="write the samples and slopes here (after every sample)")
    p.add_argument("--from-json", help="do not run: render an earlier --json file")
    args = p.parse_args(argv)
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        data["slopes"] = slopes(data["samples"], data["warmup_minutes"] * 60)
        print(render(data))
        return 0
    run_id = f"soak-{os.getpid()}"
    cmd = [sys.executable, "-m", "avsn.runtime.cli", "supervisor", "start", "--no-live", "--run-id", run_id,
           "--duration", str(args.minutes * 60 + 5)]  # fmt: skip
    if args.config:
        cmd += ["--config", args.config]
    for o in args.overrides:
        cmd += ["--set", o]
    data = {"command": " ".join(["avsn-bench-soak", *(argv if argv is not None else sys.argv[1:])]),
            "minutes": args.minutes, "warmup_minutes": args.warmup_minutes, "load_start": os.getloadavg()[0],
            "samples": []}  # fmt: skip

    def _terminate(signum, frame):  # stop the run we started (its own session) before we go
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, _terminate)
    # a file, not a pipe: an hour of log lines must not block the run
    err = tempfile.TemporaryFile()  # noqa: SIM115 (read and closed with the run)
    sup = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    control = None
    try:
        control, manifest = _attach_control(run_id, time.monotonic() + 120)
        roles = {r["index"]: r["name"] for r in manifest["roles"]}
        t0 = time.monotonic()
        n = int(args.minutes * 60 / args.interval_s)
        for k in tqdm(range(n + 1), desc="soak samples", unit="sample"):
            time.sleep(max(0.0, t0 + k * args.interval_s - time.monotonic()))
            if sup.poll() is not None:
                break
            snap = control.read()
            sample = {"t_s": time.monotonic() - t0, "roles": {}, "segments": len(list_segments(run_id))}
            for i, name in roles.items():
                pid = int(snap.data["role_pid"][i]) if snap else 0
                got = proc_sample(pid) if pid else None
                if got:
                    sample["roles"][name] = {"pid": pid, **got}
            sup_s = proc_sample(sup.pid)
            if sup_s:
                sample["roles"]["supervisor"] = {"pid": sup.pid, **sup_s}
            data["samples"].append(sample)
            data["elapsed_min"] = sample["t_s"] / 60
            data["load_end"] = os.getloadavg()[0]
            data["slopes"] = slopes(data["samples"], args.warmup_minutes * 60)
            if args.json:
                Path(args.json).write_text(json.dumps(data, indent=1))
    finally:
        if control is not None:
            control.close()
        if sup.poll() is None:
            os.kill(sup.pid, signal.SIGTERM)
        try:
            sup.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(sup.pid, signal.SIGKILL)
            sup.wait()
    if sup.returncode not in (0, -signal.SIGTERM) and data.get("elapsed_min", 0) < args.minutes - 1:
        err.seek(0)
        tail = err.read().decode(errors="replace").strip().splitlines()[-3:]
        data["ended_early"] = f"supervisor exit {sup.returncode}: " + " / ".join(tail)
        if args.json:
            Path(args.json).write_text(json.dumps(data, indent=1))
    if "slopes" not in data:
        err.seek(0)
        print(f"avsn-bench-soak: error: no samples; supervisor said: {err.read().decode()[-2000:]}",
              file=sys.stderr)  # fmt: skip
        return 1
    print(render(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
