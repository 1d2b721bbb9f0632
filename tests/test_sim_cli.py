"""The avsn-sim command line: view writes a PNG, list names the worlds, bad input is a clear error."""

from __future__ import annotations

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
