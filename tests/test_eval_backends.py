"""The backend choice of ``avsn-eval run``, without Ray: the default needs no Ray, and asking for
Ray where it is not installed is a clear error before anything is written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from avsn.evaluation.cli import main


def test_importing_the_evaluation_and_its_local_backend_does_not_import_ray():
    code = (
        "import sys, avsn.evaluation, avsn.evaluation.cli, avsn.evaluation.runner, "
        "avsn.evaluation.backends.local, avsn.cluster.sweep_cli; print('ray' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_the_ray_backend_without_ray_installed_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` sees when it is not installed
    with pytest.raises(SystemExit):
        main(["run", "--out", str(tmp_path / "eval"), "--conditions", "Nav2 (forward)", "--backend", "ray"])
    assert "pip install -e '.[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "eval").exists()


def test_a_ray_address_needs_the_ray_backend(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(
            [
                "run",
                "--out",
                str(tmp_path / "eval"),
                "--conditions",
                "Nav2 (forward)",
                "--ray-address",
                "auto",
            ]
        )
    assert "--ray-address needs --backend ray" in capsys.readouterr().err
    assert not (tmp_path / "eval").exists()


def test_a_unit_larger_than_the_local_ray_is_refused(tmp_path, capsys):
    pytest.importorskip("ray")
    with pytest.raises(SystemExit):
        main(["run", "--out", str(tmp_path / "eval"), "--conditions", "Nav2 (forward)", "--backend", "ray",
              "--workers", "2", "--cpus-per-unit", "3"])  # fmt: skip
    assert "exceeds the local Ray's 2 CPUs" in capsys.readouterr().err
    assert not (tmp_path / "eval").exists()
