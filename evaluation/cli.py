"""``avsn-eval``: run the evaluation (resumable) and write its tables and figures.

    avsn-eval run --out runs/eval --conditions "Nav2 (forward)" "Nav2 (w/reverse)" --minutes 30
    avsn-eval report --out runs/eval          # tables + figures from whatever units exist
    avsn-eval run --out runs/eval --backend ray --ray-address auto   # the units as Ray tasks
    avsn-eval training-figure --point "1e5=runs/tp1" --point "2e5=runs/tp2" --out fig5.png

``run`` ends with ``report``. Conditions are the paper's names; one without a policy is listed as
missing in every table. ``--checkpoint "Active Vision=path.pt"`` makes a learned condition runnable.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
from pathlib import Path

import numpy as np

from avsn.cli_help import HelpParser
from avsn.registry import EPISODE_SOURCES

from .backends import BACKENDS, UnitBackend
from .conditions import CONDITIONS, WORLDS
from .paper import paper_comparison
from .report import collect, comparisons
from .runner import EvalSettings, run
from .tables import COLLISION_NOTE, superset_table, table1, table2, write_csv

log = logging.getLogger("avsn.evaluation")


class EvaluationStopped(Exception):
    """SIGINT or SIGTERM arrived while units were running (the signal's name is the message)."""


@contextlib.contextmanager
def _stop_on_signals():
    """SIGINT and SIGTERM raise :class:`EvaluationStopped` in the parent, so that the backend's
    ``with`` blocks run: the local pool terminates its workers instead of leaving them orphaned."""

    def handle(signum, _frame):
        raise EvaluationStopped(signal.Signals(signum).name)

    old = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def write_report(out_dir: Path, goals_per_window: int = 10) -> Path:
    out_dir = Path(out_dir)
    manifest, cells = collect(out_dir, goals_per_window)
    missing = manifest["missing_conditions"]
    conds = list(manifest["settings"]["conditions"])
    conds += [c for c in CONDITIONS if c not in conds]  # the paper's six always appear
    worlds = [w for w in WORLDS if w in manifest["settings"]["worlds"]]
    for name, c in CONDITIONS.items():
        if name not in manifest["settings"]["conditions"] and name not in missing:
            missing[name] = f"no policy yet: needs {c.needs}" if c.policy is None else "not part of this run"
    t1, rows1 = table1(cells, missing, tuple(CONDITIONS), worlds)
    comps = comparisons(cells, worlds)
    t2, rows2 = table2(comps, worlds)
    ts, rows_s = superset_table(cells, worlds)
    (out_dir / "paper_comparison.md").write_text(
        paper_comparison(manifest, cells, comps, goals_per_window, out_dir.name)
    )
    write_csv(out_dir / "table1.csv", rows1)
    write_csv(out_dir / "table2.csv", rows2)
    write_csv(out_dir / "metrics.csv", rows_s)
    (out_dir / "table1.md").write_text(t1 + "\n")
    (out_dir / "table2.md").write_text(t2 + "\n")
    (out_dir / "metrics.md").write_text(ts + "\n")
    from .plots import all_figures

    figs = all_figures(cells, out_dir, goals_per_window)
    collisions = sum(int(r.metrics["pedestrian_collisions"]) for r in cells.values() if r.metrics)
    overlapping = [
        f"{w}, {c} ({r.metrics['min_ped_dist_m']:.2f} m)"
        for (c, w), r in sorted(cells.items())
        if r.metrics and r.metrics["min_ped_dist_m"] < 0
    ]
    few_goals = [
        f"{w}, {c} ({r.metrics['goals']} goals)"
        for (c, w), r in sorted(cells.items())
        if r.metrics and len(r.windows) == 0
    ]
    thr = [
        f"| {w} | {c} | {r.units_done}/{r.units_planned} | {np.mean(r.throughput):.1f} "
        f"| {np.mean(r.policy_ms):.2f} |"
        for (c, w), r in sorted(cells.items())
        if r.units_done
    ]
    s = manifest["settings"]
    summary = [
        "# Evaluation report",
        "",
        f"Settings: conditions {s['conditions']}, worlds {s['worlds']}, {s['minutes']} sim min per run, "
        f"seeds {s['seeds']}, segments of {s['segment_minutes']} min, source `{s['source']}`, "
        f"world_seed {s['world_seed']}, pedestrians {s['num_pedestrians'] or 'world default'}, "
        f"commit {manifest.get('git_commit', '')[:10]}.",
        "",
        "## Table 1",
        "",
        "Counts of 1 Hz samples of the closest robot-pedestrian distance in the exclusive bands "
        "d < 0.5, 0.5 <= d < 0.8, 0.8 <= d < 1.2 m; Goals per all <0.8m = Goals / (<0.5 + <0.8).",
        "",
        t1,
        "",
        "## Table 2",
        "",
        f"Risk seconds per goal over windows of G = {goals_per_window} goals; Mann-Whitney U (two-sided), "
        "Cohen's d (pooled SD), Welch-Satterthwaite 95% CI; Holm-Bonferroni at 0.05 within each family.",
        "",
        t2,
        "",
        *(
            [
                f"Fewer than G = {goals_per_window} goals reached, so no risk window and no test: "
                + "; ".join(few_goals)
                + ".",
                "",
            ]
            if few_goals
            else []
        ),
        "## Collisions",
        "",
        f"{collisions} pedestrian collision{'s' * (collisions != 1)} in all. {COLLISION_NOTE} "
        + (
            "Negative `min_ped_dist_m` (bodies overlapping), below, and the part of the distance "
            "histogram below 0 m are such collisions: " + "; ".join(overlapping) + "."
            if overlapping
            else "No run has a negative distance (no overlap)."
        ),
        "",
        "## All metrics",
        "",
        ts,
        "",
        "## Missing conditions",
        "",
        *[f"- {c}: {why}" for c, why in missing.items()],
        "",
        "## Throughput (per worker)",
        "",
        "| World | Condition | units | sim min per wall min | policy ms/step |",
        "|---|---|---|---|---|",
        *thr,
        "",
        "## Figures",
        "",
        *[f"![{p.stem}]({p.name})" for p in figs],
        "",
    ]
    path = out_dir / "report.md"
    path.write_text("\n".join(summary))
    return path


def _parse_checkpoints(items: list[str]) -> tuple[tuple[str, str], ...]:
    out = []
    for item in items:
        if "=" not in item:
            raise SystemExit(f"--checkpoint expects CONDITION=PATH, got {item!r}")
        name, path = item.split("=", 1)
        out.append((name, path))
    return tuple(out)


def _make_backend(ap: argparse.ArgumentParser, args: argparse.Namespace) -> UnitBackend:
    if args.backend != "ray":
        if args.ray_address is not None:
            ap.error("--ray-address needs --backend ray")
        return BACKENDS.load(args.backend)(max(1, args.workers))
    from avsn.cluster.session import RayMissing

    try:
        return BACKENDS.load("ray")(
            address=args.ray_address,
            num_cpus=max(1, args.workers),
            cpus_per_unit=args.cpus_per_unit,
            max_retries=args.max_retries,
        )
    except (RayMissing, ValueError) as err:
        ap.error(str(err))


def _training_figure(ap: argparse.ArgumentParser, args) -> int:
    from .training_figure import TrainingPointError, load_point, parse_point, training_figure

    try:  # every point is read before the figure is written
        points = [load_point(*parse_point(t), args.condition, tuple(args.worlds)) for t in args.point]
    except TrainingPointError as err:
        ap.error(str(err))
    title = args.title or f"{args.condition}: window usage and goal alignment ({', '.join(args.worlds)})"
    path = training_figure(points, title, Path(args.out))
    print(json.dumps({"figure": str(path), "points": {p.label: p.units for p in points}}))
    return 0


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [eval] %(levelname)s %(message)s")
    ap = HelpParser(prog="avsn-eval", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run (or resume) an evaluation, then write the report")
    r.add_argument("--out", required=True, help="output folder (units/, manifest.json, tables, figures)")
    r.add_argument("--conditions", nargs="+", default=list(CONDITIONS), help="the paper's condition names")
    r.add_argument("--worlds", nargs="+", default=list(WORLDS), choices=WORLDS)
    r.add_argument("--minutes", type=float, default=90.0, help="sim minutes per run (paper: 90)")
    r.add_argument("--seeds", nargs="+", type=int, default=[0])
    r.add_argument("--segment-minutes", type=float, default=10.0, help="sim minutes per resumable unit")
    r.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local worker processes (with --backend ray: a local Ray's CPUs)",
    )
    r.add_argument(
        "--source",
        choices=EPISODE_SOURCES.names(),
        default="env",
        help="env: AVSNEnv.step_command (default); sim: the simulator without camera (sensor-only policies)",
    )
    r.add_argument("--world-seed", type=int, default=0, help="the fixed world layout of every run")
    r.add_argument("--num-pedestrians", type=int, default=None, help="override the worlds' pedestrian count")
    r.add_argument("--density-scale", type=float, default=None)
    r.add_argument(
        "--checkpoint", action="append", default=[], help='CONDITION=PATH, e.g. "Active Vision=ckpt.pt"'
    )
    r.add_argument("--goals-per-window", type=int, default=10)
    r.add_argument("--no-progress", action="store_true")
    r.add_argument(
        "--backend",
        choices=BACKENDS.names(),
        default="local",
        help="local: --workers processes here; ray: one Ray task per unit (pip install -e '.[ray]')",
    )
    r.add_argument(
        "--ray-address",
        default=None,
        help="the Ray cluster to use (e.g. auto, HOST:6379, ray://HOST:10001); "
        "default: start a local Ray with --workers CPUs",
    )
    r.add_argument("--cpus-per-unit", type=float, default=1.0, help="CPUs each Ray task declares")
    r.add_argument(
        "--max-retries", type=int, default=3, help="Ray: reruns of a unit whose worker or node died"
    )
    p = sub.add_parser("report", help="write tables and figures from the stored units")
    p.add_argument("--out", required=True)
    p.add_argument("--goals-per-window", type=int, default=10)
    f = sub.add_parser("training-figure", help="Figures 5/6: a condition's gaze at points of its training")
    f.add_argument("--point", action="append", required=True, metavar="LABEL=FOLDER",
                   help="a training point and its policy's evaluation folder (repeat)")  # fmt: skip
    f.add_argument("--condition", default="Active Vision", choices=list(CONDITIONS))
    f.add_argument("--worlds", nargs="+", default=list(WORLDS), choices=WORLDS, help="summed per point")
    f.add_argument("--title", default=None)
    f.add_argument("--out", required=True, help="the PNG to write")
    args = ap.parse_args(argv)
    if args.cmd == "training-figure":
        return _training_figure(ap, args)
    if args.cmd == "run":
        unknown = [c for c in args.conditions if c not in CONDITIONS]
        if unknown:
            ap.error(f"unknown condition(s) {unknown}; the paper's are: {list(CONDITIONS)}")
        settings = EvalSettings(
            out_dir=args.out, conditions=tuple(args.conditions), worlds=tuple(args.worlds),
            minutes=args.minutes,
            seeds=tuple(args.seeds), segment_minutes=args.segment_minutes, workers=args.workers,
            source=args.source, world_seed=args.world_seed, num_pedestrians=args.num_pedestrians,
            density_scale=args.density_scale, checkpoints=_parse_checkpoints(args.checkpoint),
        )  # fmt: skip
        backend = _make_backend(ap, args)
        try:
            with _stop_on_signals():
                results = run(settings, progress=not args.no_progress, backend=backend)
        except EvaluationStopped as stop:
            stored = len(list((Path(args.out) / "units").glob("*.npz")))
            log.info(
                "stopped by %s: %d units are stored in %s (those in flight are lost); "
                "rerun the same command to resume",
                stop,
                stored,
                args.out,
            )
            return 0
        if results:
            thr = [s["sim_min_per_wall_min"] for s in results]
            log.info(
                "ran %d units: %.1f sim min per wall min per worker (mean)", len(results), float(np.mean(thr))
            )
    path = write_report(Path(args.out), args.goals_per_window)
    log.info("report: %s", path)
    print(json.dumps({"report": str(path)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
