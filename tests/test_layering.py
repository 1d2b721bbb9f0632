"""Imports run one way (docs/architecture.md, "Layers"), and no module import circle exists.

Every module's imports are read with ``ast`` (function-level imports included, since a lazy import
still ties two parts together). A module may import its own part and any layer below it:

    0 bottom       avsn.<module>: config, registry, checkpoint, atomic, timing, camera_model, action_codec,
                   command, limits, errors (imports no part)
    1 runtime      avsn.runtime (no torch, no pybullet)
    2 parts        avsn.sim, avsn.perception, avsn.agent (never each other)
    3 envs         avsn.envs (composes the parts); avsn.record (recording and replay roles);
                   avsn.cluster (the Ray session, avsn-sweep)
    4 evaluation   avsn.evaluation; avsn.web (the live view: draws with record's views)
    5 commands     avsn.train_cli, avsn.dataset_cli, avsn.parts_cli; avsn.benchmarks (measures
                   everything below it, imported by nothing)
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RANKS = {"bottom": 0, "runtime": 1, "sim": 2, "perception": 2, "agent": 2, "envs": 3, "record": 3,
         "cluster": 3, "web": 4, "evaluation": 4, "benchmarks": 5, "commands": 5}  # fmt: skip
COMMANDS = {"avsn.train_cli", "avsn.dataset_cli", "avsn.parts_cli"}
NO_HEAVY_IMPORTS = {"runtime": ("torch", "pybullet")}


def package_dirs() -> dict[str, str]:
    """``avsn.part -> folder`` from pyproject's setuptools mapping."""
    text = (ROOT / "pyproject.toml").read_text()  # tomllib is 3.11+, the project supports 3.10
    table = re.search(r"^package-dir\s*=\s*\{([^}]*)\}", text, re.M).group(1)
    return dict(re.findall(r'"([\w.]+)"\s*=\s*"([\w./-]+)"', table))


def module_files() -> dict[str, Path]:
    """Every project module by its dotted name."""
    out = {}
    for package, folder in package_dirs().items():
        base = ROOT / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = list(rel.parts)
            if any(p.startswith(".") for p in parts):
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
            name = ".".join([package, *parts])
            if name in out:
                continue
            out[name] = path
    return dict(sorted(out.items()))


def part_of(module: str) -> str | None:
    """The layer key of a project module; None for anything outside ``avsn``."""
    bits = module.split(".")
    if bits[0] != "avsn":
        return None
    if len(bits) == 1:
        return "bottom"
    if bits[1] in RANKS and bits[1] not in ("bottom", "commands"):
        return bits[1]
    if ".".join(bits[:2]) in COMMANDS:
        return "commands"
    return "bottom"


def _type_checking_only(tree: ast.AST) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:`` (they never run)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return out


def imports_of(
    source: str, module: str, is_package: bool, known: set[str], run_time_only: bool = False
) -> list[tuple[str, int]]:
    """``(imported module, line)`` for every import in ``source``, relative ones resolved;
    ``run_time_only`` leaves out the imports under ``if TYPE_CHECKING:``.

    ``from X import Y`` names ``X.Y`` when that is a project module, else ``X``."""
    package = module if is_package else module.rpartition(".")[0]
    out = []
    tree = ast.parse(source)
    skip = _type_checking_only(tree) if run_time_only else set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
            out += [(s, node.lineno) for s in subs] or [(target, node.lineno)]
    return out


def violations(module: str, imported: list[tuple[str, int]]) -> list[str]:
    """What is wrong with ``module`` importing ``imported``, one message per import."""
    part = part_of(module)
    found = []
    for target, line in imported:
        top = target.split(".")[0]
        if part in NO_HEAVY_IMPORTS and top in NO_HEAVY_IMPORTS[part]:
            found.append(f"{module} (line {line}) imports {target}: {part} must not import {top}")
            continue
        other = part_of(target)
        if other is None or other == part:
            continue
        if RANKS[other] >= RANKS[part]:
            side = "beside" if RANKS[other] == RANKS[part] else "above"
            found.append(f"{module} (line {line}) imports {target}: {other} is {side} {part}")
    return found


def import_graph() -> dict[str, set[str]]:
    files = module_files()
    known = set(files)
    graph = {}
    for name, path in files.items():
        # a circle matters where it runs: type-only imports (under TYPE_CHECKING) never do
        imported = imports_of(path.read_text(), name, path.name == "__init__.py", known, run_time_only=True)
        graph[name] = {t for t, _ in imported if t in known and t != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle (``[a, b, ..., a]``), or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


# ---------------------------------------------------------------------------- the project


def test_every_module_imports_only_its_own_part_and_the_layers_below():
    files = module_files()
    known = set(files)
    assert {"avsn.config", "avsn.runtime.block", "avsn.sim.simulator", "avsn.envs.env"} <= known
    found = []
    for name, path in files.items():
        found += violations(name, imports_of(path.read_text(), name, path.name == "__init__.py", known))
    assert not found, "imports against the layering:\n" + "\n".join(found)


def test_every_project_import_names_a_module_that_exists():
    """A moved module leaves no import of its old path behind (lazy ones included)."""
    files = module_files()
    known = set(files)
    missing = []
    for name, path in files.items():
        for target, line in imports_of(path.read_text(), name, path.name == "__init__.py", known):
            if target.split(".")[0] == "avsn" and target not in known:
                missing.append(f"{name} (line {line}) imports {target}, which does not exist")
    assert not missing, "\n".join(missing)


def test_no_import_circle_among_the_modules():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


# ---------------------------------------------------------------------------- the checker itself


def check(source: str, module: str, known: set[str] = frozenset()) -> list[str]:
    return violations(module, imports_of(source, module, False, set(known)))


def test_the_checker_catches_a_part_importing_a_part_beside_it_even_inside_a_function():
    source = "import numpy\n\ndef f():\n    from avsn.perception.fusion import FusionConfig\n"
    found = check(source, "avsn.sim.fake", {"avsn.perception.fusion"})
    assert found == ["avsn.sim.fake (line 4) imports avsn.perception.fusion: perception is beside sim"]


def test_the_checker_catches_relative_imports_upwards_and_heavy_runtime_imports():
    known = {"avsn.sim.env_thing", "avsn.envs.env"}
    found = check("from avsn.envs import env\n", "avsn.command", known)
    assert found == ["avsn.command (line 1) imports avsn.envs.env: envs is above bottom"]
    found = check("import torch\nfrom . import block\n", "avsn.runtime.x", known)
    assert found == ["avsn.runtime.x (line 1) imports torch: runtime must not import torch"]
    # a relative import that climbs out of the part: perception/x.py doing "from ..sim import layout"
    found = check("from ..sim import layout\n", "avsn.perception.x", known)
    assert found == ["avsn.perception.x (line 1) imports avsn.sim: sim is beside perception"]


def test_the_checker_allows_the_layers_below_and_the_own_part():
    source = "from avsn import camera_model\nfrom avsn.runtime.role import Role\nfrom .detectors import D\n"
    known = {"avsn.camera_model", "avsn.runtime.role", "avsn.perception.detectors"}
    assert check(source, "avsn.perception.roles", known) == []
    source = "from avsn.envs.env import AVSNEnv\nfrom avsn.agent.policy import load_policy\n"
    assert check(source, "avsn.evaluation.runner") == []


def test_the_cycle_finder_finds_a_lazy_circle():
    graph = {"a.policy": {"a.impl"}, "a.impl": {"a.policy"}, "a.other": {"a.policy"}}
    assert find_cycle(graph) == ["a.impl", "a.policy", "a.impl"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
