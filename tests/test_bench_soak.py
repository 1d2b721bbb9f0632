"""avsn-bench-soak's arithmetic: slopes robust to transient peaks, restarts fitted per process."""

from __future__ import annotations

from avsn.benchmarks.soak import render, slopes


def _samples(rss_of_t, pid_of_t=lambda t: 7, n=41, step_s=30.0):
    out = []
    for k in range(n):
        t = k * step_s
        out.append(
            {
                "t_s": t,
                "segments": 14,
                "roles": {"r": {"pid": pid_of_t(t), "rss_mb": rss_of_t(t, k), "fds": 9}},
            }
        )
    return out


def test_a_flat_role_with_transient_peaks_does_not_grow():
    s = slopes(_samples(lambda t, k: 300.0 + (25.0 if k % 7 == 3 else 0.0)), warmup_s=300)["r"]
    assert abs(s["rss_pct_per_h"]) < 0.1 and s["rss_max_mb"] == 325.0 and s["rss_min_mb"] == 300.0


def test_a_growing_role_is_measured_per_hour():
    s = slopes(_samples(lambda t, k: 200.0 + 4.0 * t / 3600), warmup_s=300)["r"]  # 4 MB/h = 2 %/h
    assert abs(s["rss_mb_per_h"] - 4.0) < 1e-6 and 1.9 < s["rss_pct_per_h"] < 2.0


def test_a_restarted_role_is_fitted_on_its_longest_process_after_its_own_warmup():
    # pid 1 grows until it is restarted at 600 s; pid 2 then starts small and stays flat
    samples = _samples(
        # pid 2's first 5 minutes (its warm-up) are ignored, whatever they show
        lambda t, k: 100.0 + t if t < 600 else 50.0 + (500.0 if t < 900 else 0.0),
        pid_of_t=lambda t: 1 if t < 600 else 2,
    )
    s = slopes(samples, warmup_s=300)["r"]
    assert s["restarted"] and s["rss_mb_per_h"] == 0.0 and s["rss_first_mb"] == 50.0
    text = render({"command": "x", "elapsed_min": 20, "minutes": 60, "warmup_minutes": 5, "load_start": 1.0,
                   "load_end": 1.0, "slopes": slopes(samples, 300)})  # fmt: skip
    assert "ok (restarted)" in text


def test_the_resting_level_slope_ignores_peaks_that_come_more_often_later():
    # a flat role whose model runs are caught by more and more samples as the load falls: the
    # median slope rises with them, the slope of the windows' 10th percentiles does not
    s = slopes(_samples(lambda t, k: 290.0 + (30.0 if k % max(2, 8 - k // 20) == 0 else 0.0), n=121),
               warmup_s=300)["r"]  # fmt: skip
    assert abs(s["base_mb_per_h"]) < 1e-9 and s["rss_min_mb"] == 290.0 and s["rss_max_mb"] == 320.0


def test_the_rss_parts_are_fitted_each_and_rendered():
    samples = _samples(lambda t, k: 100.0 + 3.0 * t / 3600)  # 3 MB/h, all of it anonymous
    for smp in samples:
        r = smp["roles"]["r"]
        r.update(anon_mb=r["rss_mb"] - 40.0, file_mb=35.0, shmem_mb=5.0)
    s = slopes(samples, warmup_s=300)["r"]
    assert abs(s["anon_mb_per_h"] - 3.0) < 1e-6 and s["file_mb_per_h"] == 0.0 and s["shmem_mb_per_h"] == 0.0
    assert abs(s["base_mb_per_h"] - 3.0) < 1e-6
    text = render({"command": "x", "elapsed_min": 20, "minutes": 20, "warmup_minutes": 5, "load_start": 1.0,
                   "load_end": 1.0, "slopes": slopes(samples, 300)})  # fmt: skip
    lines = text.splitlines()
    parts = lines[next(i for i, line in enumerate(lines) if line.startswith("RSS parts")) :]
    row = next(line for line in parts if line.startswith("r "))  # 3 MB/h of 100.25 MB: 2.99 %/h
    assert row.split()[1:] == [
        "61.0",
        "3.00",
        "35.0",
        "0.00",
        "5.0",
        "0.00",
        "3.00",
        "2.99",
    ]


def test_samples_without_parts_still_render():
    s = slopes(_samples(lambda t, k: 100.0), warmup_s=300)
    assert "anon_mb_per_h" not in s["r"]
    text = render({"command": "x", "elapsed_min": 20, "minutes": 20, "warmup_minutes": 5, "load_start": 1.0,
                   "load_end": 1.0, "slopes": s})  # fmt: skip
    assert "ok; range 100.0-100.0 MB" in text
