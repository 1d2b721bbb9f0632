"""The benchmark's output: a table, markdown, and the summary against the targets."""

from __future__ import annotations


def _fmt(d: dict, key: str) -> str:
    v = d.get(key)
    return f"{v:.1f}" if isinstance(v, float) else "-"


# (header, width, align) of the pair table's columns; :func:`_cells` gives a row's values in this order
COLUMNS = [
    ("TRANSPORT", 10, "<"), ("PAYLOAD", 15, "<"), ("BYTES", 10, ">"), (" SCHEDULE", 14, "<"),
    ("WAIT", 9, "<"), ("SCHED", 9, "<"), ("N", 6, ">"), ("1W_P50", 9, ">"), ("1W_P99", 9, ">"),
    ("1W_P999", 9, ">"), ("1W_MAX", 9, ">"), ("RTT_P50", 9, ">"), ("RTT_P99", 9, ">"),
    ("RTT_MAX", 9, ">"), ("CPU_B", 7, ">"),
]  # fmt: skip
MD_HEADERS = [
    "transport", "payload", "bytes", "schedule", "wait", "scheduling", "n", "1-way p50", "p99",
    "p99.9", "max", "RTT p50", "p99", "max", "receiver CPU",
]  # fmt: skip


def _cells(r: dict, rate_unit: str = "") -> list[str]:
    """One pair's row, as strings in the order of :data:`COLUMNS`."""
    sched = r["schedule"] + (f"@{r['rate_hz']:g}{rate_unit}" if r["rate_hz"] else "")
    ow, rt = r["one_way_us"], r["rtt_us"]
    cpu = f"{100 * r['receiver_cpu']:.0f}%" if r["receiver_cpu"] is not None else "-"
    stats = [_fmt(ow, k) for k in ("p50", "p99", "p99.9", "max")] + [
        _fmt(rt, k) for k in ("p50", "p99", "max")
    ]
    return [
        r["transport"],
        r["payload"],
        str(r["bytes"]),
        sched,
        r["wait"],
        _policy(r),
        str(r["n"]),
        *stats,
        cpu,
    ]


def render(results: dict) -> str:
    lines = [f"avsn-bench-latency  {results['machine']}", ""]
    lines.append("".join(f"{h:{a}{w}}" for h, w, a in COLUMNS))
    for r in results["pairs"]:
        cells = _cells(r)
        cells[3] = " " + cells[3]  # a space between the right-aligned bytes and the schedule
        lines.append("".join(f"{c:{a}{w}}" for c, (_, w, a) in zip(cells, COLUMNS, strict=True)))
    lines.append(
        "(microseconds; 1W = one-way capture -> receiver's copy done; CPU_B = receiver CPU / wall; "
        "SCHED = how the receiver was scheduled, runtime/sched.py)"
    )
    for name, why in results["skipped"].items():
        lines.append(f"skipped {name}: {why}")
    if "copy" in results:
        c = results["copy"]
        lines += [
            "",
            f"copy cost, fisheye_frame ({c['bytes']} B): write + read(out=) {c['write_read_us']:.0f} us, "
            f"write + read (fresh buffer) {c['write_read_fresh_buffer_us']:.0f} us, "
            f"two np.copyto {c['two_copyto_us']:.0f} us -> ratio {c['ratio']:.2f} "
            f"({c['ratio_fresh_buffer']:.2f} with a fresh buffer)",
        ]
    if "detect" in results:
        d = results["detect"]
        lines += [
            "",
            f"supervisor detection (heartbeat {d['heartbeat_s'] * 1e3:.0f} ms): "
            f"dead role max {d['dead_max_ms']:.1f} ms "
            f"({', '.join(f'{x:.1f}' for x in d['dead_ms'])}); hung role max {d['hung_max_ms']:.0f} ms = "
            f"{d['hung_max_periods']:.2f} heartbeat periods ({', '.join(f'{x:.0f}' for x in d['hung_ms'])})",
        ]
    if "pipeline" in results:
        lines += [
            "",
            f"{'BLOCK':<26}{'SAMPLES':>8}{'RATE_HZ':>8}{'P50_US':>10}{'P99_US':>10}{'MAX_US':>10}"
            "  (valid publications; capture_ns -> publish_ns)",
        ]
        for n, s in results["pipeline"].items():
            lines.append(
                f"{n:<26}{s['samples']:>8}{_fmt(s, 'rate_hz'):>8}{_fmt(s, 'p50'):>10}{_fmt(s, 'p99'):>10}"
                f"{_fmt(s, 'max'):>10}"
            )
    if results.get("targets"):
        lines += ["", "summary (what was measured, under which load, against which target):"]
        lines += [f"  {t}" for t in results["targets"]]
    return "\n".join(lines)


def markdown(results: dict) -> str:
    """The same figures as :func:`render`, as markdown tables (for docs/benchmarks.md)."""
    lines = [
        f"Machine: {results['machine']}. Command: `{results['command']}`",
        "",
        "| " + " | ".join(MD_HEADERS) + " |",
        "|---|---|---:|---|---|---|" + "---:|" * 9,
    ]
    for r in results["pairs"]:
        lines.append("| " + " | ".join(_cells(r, rate_unit=" Hz")) + " |")
    lines.append("")
    lines.append("Times in microseconds.")
    for name, why in results["skipped"].items():
        lines.append(f"Skipped {name}: {why}.")
    text = render(results).split("\n")
    extra = [ln for ln in text if ln.startswith(("copy cost", "supervisor detection"))]
    if extra:
        lines += ["", *[f"- {ln}" for ln in extra]]
    if "pipeline" in results:
        lines += [
            "",
            "| block | valid samples | rate Hz | capture->publish p50 | p99 | max |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for n, st in results["pipeline"].items():
            lines.append(
                f"| {n} | {st['samples']} | {_fmt(st, 'rate_hz')} | {_fmt(st, 'p50')} | {_fmt(st, 'p99')} "
                f"| {_fmt(st, 'max')} |"
            )
    if results.get("targets"):
        lines += ["", "Summary (computed by the tool from the rows above, with the load it ran under):", ""]
        lines += [f"- {t}" for t in results["targets"]]
    return "\n".join(lines)


def _policy(r: dict) -> str:
    return r.get("scheduling", "fair")  # results written before --scheds existed ran fair


def _pair(
    results: dict,
    transport: str,
    payload: str,
    wait: str | None = None,
    schedule: str = "paced",
    policy: str = "fair",
):
    for r in results["pairs"]:
        if (r["transport"], r["payload"], r["schedule"], _policy(r)) == (
            transport,
            payload,
            schedule,
            policy,
        ) and (wait is None or r["wait"] == wait):
            return r
    return None


def load_summary(results: dict) -> str:
    """What the machine was doing: load average before and after, the busy processes we added."""
    load = results.get("load")
    if not load:
        return "load: not recorded"
    cpus, before, after, busy = load["cpus"], load["before"], load["after"], load["busy_processes"]
    quiet = before <= 0.5 * cpus
    verdict = (
        "quiet before the run: absolute figures are the transports' own cost"
        if quiet
        else f"BUSY before the run ({before:.1f} > {0.5 * cpus:.1f}): latencies include waiting for a "
        "core; only ratios between rows of this run are comparable, absolute figures are not"
    )
    added = f"; {busy} busy process(es) added by --load" if busy else ""
    return f"load: average {before:.1f} at start, {after:.1f} at end, on {cpus} cpus{added}; {verdict}"


def targets(results: dict) -> list[str]:
    """The summary: what was measured, under which load, and each figure against its target."""
    out = [load_summary(results)]
    load = results.get("load") or {}
    loaded = bool(load.get("busy_processes")) or load.get("before", 0) > 0.5 * load.get("cpus", 1)
    blocks = [r for r in results["pairs"] if r["transport"] == "blocks"]
    for wait, policy in sorted({(r["wait"], _policy(r)) for r in blocks}):
        ours = _pair(results, "blocks", "r1_observation", wait, policy=policy)
        iox = _pair(results, "iceoryx2", "r1_observation", wait, policy=policy)
        # Queue under the same policy when it was measured, else under the fair default
        queue = _pair(results, "queue", "r1_observation", policy=policy) or _pair(
            results, "queue", "r1_observation"
        )
        q50 = queue["one_way_us"].get("p50") if queue else None
        if not ours:
            continue
        b50, b99 = ours["one_way_us"].get("p50"), ours["one_way_us"].get("p99")
        what = f"r1_observation paced one-way [{wait}, {policy}]"
        if q50:
            ratio = q50 / b50
            if loaded:
                out.append(
                    f"{what}: blocks p50 {b50:.0f} us vs Queue [{_policy(queue)}] {q50:.0f} us "
                    "(under load, target: below "
                    f"Queue's): {'met' if b50 < q50 else 'NOT met'}; blocks p99 {b99:.0f} us "
                    f"(target < 2000 us): {'met' if b99 < 2000 else 'NOT met'}"
                )
            else:
                out.append(
                    f"{what}: Queue / blocks p50 = {q50:.0f} / {b50:.0f} us = {ratio:.1f}x "
                    f"(quiet-machine target >= 10x): {'met' if ratio >= 10 else 'NOT met'}"
                )
        if iox:
            i50 = iox["one_way_us"].get("p50")
            out.append(
                f"{what}: blocks / iceoryx2 [{iox['wait']}] p50 = {b50 / i50:.2f}x (target <= 3x): "
                f"{'met' if b50 / i50 <= 3 else 'NOT met'}"
            )
        cpu = ours.get("receiver_cpu")
        if cpu is not None:
            out.append(f"{what}: receiver CPU {100 * cpu:.0f} % of wall time while waiting at the paced rate")
    if "copy" in results:
        ratio = results["copy"]["ratio"]
        out.append(
            f"fisheye_frame write+read / two np.copyto = {ratio:.2f} (target <= 1.5): "
            f"{'met' if ratio <= 1.5 else 'NOT met'}"
        )
    if "idle_cpu" in results:
        shares = ", ".join(f"{w} {100 * c:.1f} %" for w, c in results["idle_cpu"].items())
        out.append(
            f"an idle reader (nothing written, 20 ms wait slices) uses CPU: {shares} (target: ~0 with futex)"
        )
    if "detect" in results:
        d = results["detect"]
        out.append(f"dead role noticed within {d['dead_max_ms']:.1f} ms (target <= 100 ms)")
        out.append(f"hung role noticed within {d['hung_max_periods']:.2f} heartbeat periods (target <= 3)")
    return out
