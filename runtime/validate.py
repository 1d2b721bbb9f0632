"""Up-front validation of a run: everything that can be checked before anything is created.

The run id, ``--except`` names, the layout with the run's extra blocks and a status block per
role, every role kind, its typed params, and each role class's own ``validate_params`` (policy,
world, detector and depth names, files that must exist), and that this process may give each
role the scheduling policy it asks for (runtime/sched.py). Any mistake is a :class:`UsageError`
naming the input (``roles.rl.params.policy: unknown policy 'nav3' (known: ...)``); the command
exits 2 with nothing in /dev/shm and no run directory.
"""

from __future__ import annotations

from typing import Any

from avsn.config import ConfigError, from_dict

from . import manifest as mf
from . import memtrace, sched
from .layout import MAX_ROLES, Layout, LayoutError, load_layout
from .params_check import RoleParamsError
from .registry import RoleKindError, resolve_role_class
from .run_config import RunConfig
from .shm import pid_alive


class UsageError(ValueError):
    """Bad input on the command line or in a config: exit code 2, nothing created."""


def validate_run(
    config: RunConfig, run_id: str, except_roles: tuple[str, ...] = ()
) -> tuple[Layout, dict[str, Any]]:
    """The run's layout and each role's typed params; :class:`UsageError` on any bad input."""
    try:
        mf.run_dir(run_id)
    except ValueError as e:
        raise UsageError(str(e)) from e
    try:  # every role inherits the variable: a bad value would fail each of them after setup
        memtrace.settings_from_env()
    except memtrace.MemTraceError as e:
        raise UsageError(str(e)) from e
    names = [r.name for r in config.roles]
    for name in except_roles:
        if name not in names:
            raise UsageError(f"--except {name}: no such role in the run (roles: {', '.join(names)})")
    if len(names) > MAX_ROLES:
        raise UsageError(f"at most {MAX_ROLES} roles per run, got {len(names)}")
    try:
        base = load_layout(config.layout)
        # blocks whose writer is not part of this run are not created (a benchmark-graph run
        # has no camera_raw); every block a role of the run writes, and control, are
        layout = base.extended(config.blocks, roles=names).restricted({*names, "supervisor"})
    except LayoutError as e:
        raise UsageError(str(e)) from e
    role_params = {}
    for r in config.roles:
        try:
            cls = resolve_role_class(r.kind)
        except RoleKindError as e:
            raise UsageError(f"role '{r.name}': {e}") from e
        try:
            role_params[r.name] = from_dict(cls.Params, r.params, source=f"roles.{r.name}.params")
        except ConfigError as e:
            raise UsageError(str(e)) from e
        except TypeError as e:
            raise UsageError(f"role '{r.name}': bad params: {e}") from e
        try:
            cls.validate_params(role_params[r.name])
        except RoleParamsError as e:
            raise UsageError(f"roles.{r.name}.params.{e.key}: {e.message}") from e
        problem = sched.permission_problem(r.scheduling)
        if problem:
            raise UsageError(f"roles.{r.name}.scheduling.policy: {problem}")
        for key in ("input", "output", "answer", "feedback"):
            block = getattr(role_params[r.name], key, None)
            if isinstance(block, str) and block not in layout.blocks:
                raise UsageError(f"role '{r.name}': params.{key} names unknown block '{block}'")
    if mf.manifest_path(run_id).exists():
        try:
            m = mf.read_manifest(run_id)
            if pid_alive(int(m.get("supervisor_pid", 0))):
                raise UsageError(f"run id '{run_id}' is in use by live supervisor {m['supervisor_pid']}")
        except mf.ManifestError:
            pass
    return layout, role_params
