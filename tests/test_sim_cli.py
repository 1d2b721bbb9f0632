"""The avsn-sim command line: view writes a PNG, list names the worlds, bad input is a clear error."""

from __future__ import annotations

import itertools

import matplotlib.image as mpimg

from avsn.sim.cli import main


def test_view_writes_png(tmp_path):
    out = tmp_path / "v.png"
    assert main(["view", "--world", "island", "--seed", "1", "--steps", "3", "--out", str(out)]) == 0
    img = mpimg.imread(out)
    assert img.shape[0] > 500 and img.shape[1] > 1000
    assert img[..., :3].std() > 0.05  # not a blank canvas


def test_list(capsys):
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    assert all(w in text for w in ("inspection", "construction", "island"))


def test_bad_world_is_a_clear_error(tmp_path, caplog):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\npedestrians: {count: 3, routes: 1}\n")
    assert main(["view", "--world", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    assert "exceeds the number of patrol routes" in caplog.text
    assert main(["view", "--world", "nowhere", "--out", str(tmp_path / "y.png")]) == 2
    assert "no world named 'nowhere'" in caplog.text


def test_view_draws_the_five_windows_in_one_row_of_equal_panels():
    import matplotlib.pyplot as plt

    from avsn.sim.simulator import Simulator
    from avsn.sim.view import view_figure

    with Simulator("island", windows=()) as sim:
        sim.reset(1)
        fig = view_figure(sim)
    fig.canvas.draw()
    boxes = [ax.get_window_extent() for ax in fig.axes if ax.get_title().startswith("window ")]
    plt.close(fig)
    assert len(boxes) == 5
    assert max(b.width for b in boxes) - min(b.width for b in boxes) < 1.0  # pixels
    assert max(b.height for b in boxes) - min(b.height for b in boxes) < 1.0
    assert max(b.y0 for b in boxes) - min(b.y0 for b in boxes) < 1.0  # in line
    xs = sorted(b.x0 for b in boxes)
    gaps = [b - a for a, b in itertools.pairwise(xs)]
    assert max(gaps) - min(gaps) < 1.0  # evenly spaced
