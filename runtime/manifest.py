"""The run manifest: what a run is made of, on disk, for the roles and the commands to find.

``<run dir>/<run_id>/manifest.json`` holds the run id, the supervisor's pid, the full run config,
the merged layout (so every role attaches with exactly the supervisor's declaration), the roles in
start order and the segment names. The run dir is ``$AVSN_RUN_DIR`` or ``/tmp/avsn-<uid>/runs``;
role logs go next to the manifest. JSON, not pickle: nothing is unpickled from another process.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from .shm import check_run_id, pid_alive


def runs_root() -> Path:
    env = os.environ.get("AVSN_RUN_DIR")
    return Path(env) if env else Path(tempfile.gettempdir()) / f"avsn-{os.getuid()}" / "runs"


def run_dir(run_id: str) -> Path:
    return runs_root() / check_run_id(run_id)


def manifest_path(run_id: str) -> Path:
    return run_dir(run_id) / "manifest.json"


class ManifestError(RuntimeError):
    """No manifest for a run id, or an unreadable one."""


def write_manifest(run_id: str, manifest: dict[str, Any]) -> Path:
    path = manifest_path(run_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(manifest, indent=1))  # no sort_keys: field order is layout
    os.replace(tmp, path)  # readers never see half a file
    return path


def read_manifest(run_id: str) -> dict[str, Any]:
    path = manifest_path(run_id)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as e:
        raise ManifestError(f"no run '{run_id}' (no manifest at {path})") from e
    except (OSError, ValueError) as e:
        raise ManifestError(f"run '{run_id}': unreadable manifest {path}: {e}") from e


def remove_manifest(run_id: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        manifest_path(run_id).unlink()


def remove_run_dir(run_id: str) -> None:
    shutil.rmtree(run_dir(run_id), ignore_errors=True)


def live_runs() -> list[dict[str, Any]]:
    """Manifests of runs whose supervisor is alive."""
    root = runs_root()
    out = []
    if not root.is_dir():
        return out
    for d in sorted(root.iterdir()):
        try:
            m = json.loads((d / "manifest.json").read_text())
        except (OSError, ValueError):
            continue
        if pid_alive(int(m.get("supervisor_pid", 0))):
            out.append(m)
    return out
