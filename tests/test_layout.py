"""The house's rules, read from the source: imports run one way between the layers and between the
four rooms of ``envs``, no two modules import each other (directly or round a circle), and the
packages below the env load no gymnasium."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cellio", "scenes", "envs", "planners", "learning", "trajopt", "cellplan")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for package in PACKAGES for p in (ROOT / package).rglob("*.py")}


MODULES = _modules()


def _resolve(target: str) -> str | None:
    """The project module an import of ``target`` runs (its longest prefix that is a module)."""
    parts = target.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        if name in MODULES:
            return name
    return None


def _imports(path: Path) -> set[str]:
    """Project modules imported by ``path`` anywhere (module level or inside functions), except under
    ``if TYPE_CHECKING:`` (never run). ``from pkg import sub`` counts the submodule, not ``pkg``."""
    tree = ast.parse(path.read_text())
    typing_only = {id(n) for node in ast.walk(tree)
                   if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"
                   for n in ast.walk(node)}
    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            subs = [f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in MODULES]
            targets = subs + ([node.module] if len(subs) < len(node.names) else [])
        else:
            continue
        out |= {r for r in map(_resolve, targets) if r is not None}
    return out


GRAPH = {name: _imports(path) - {name} for name, path in MODULES.items()}


def _circles() -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            visit(v)
    return found


def test_no_import_circles():
    assert _circles() == []


def _room(module: str) -> str:
    parts = module.split(".")
    if parts[0] == "envs" and len(parts) > 1 and parts[1] in ("robot", "collision", "gym", "show"):
        return f"envs.{parts[1]}"
    return parts[0]


#: What each layer and room may import (itself always): the design's one-way arrows.
ALLOWED = {
    "cellio": set(),
    "scenes": {"cellio"},
    "trajopt": {"cellio"},
    "envs.robot": {"scenes", "cellio"},
    "envs.collision": {"envs.robot", "scenes", "cellio"},
    "envs.show": {"envs.collision", "envs.robot", "scenes", "cellio"},
    # the env's pictures go through the show room (lazily); the show room never imports the env
    "envs.gym": {"envs.show", "envs.collision", "envs.robot", "scenes", "cellio"},
    "envs": {"envs.robot", "envs.collision", "envs.gym", "envs.show", "scenes", "cellio"},
    "planners": {"envs", "envs.robot", "envs.collision", "envs.show", "trajopt", "scenes", "cellio"},
    "learning": {"planners", "envs", "envs.robot", "envs.collision", "envs.gym", "envs.show", "trajopt", "scenes",
                 "cellio"},
    # the command line (the scripts' layer) is the top: it may import every layer, and nothing imports it
    "cellplan": {"learning", "planners", "envs", "envs.robot", "envs.collision", "envs.gym", "envs.show", "trajopt",
                 "scenes", "cellio"},
}


def test_imports_run_one_way_between_layers_and_rooms():
    wrong = sorted(
        f"{module} imports {target}"
        for module, targets in GRAPH.items()
        for target in targets
        if _room(target) != _room(module) and _room(target) not in ALLOWED[_room(module)]
    )
    assert wrong == []


def test_no_script_edits_sys_path():
    """The scripts are thin wrappers of the installed ``cellplan`` package (issue 19)."""
    edits = sorted(p.name for p in (ROOT / "scripts").glob("*.py") if "sys.path" in p.read_text())
    assert edits == []


def _loaded(statement: str) -> list[str]:
    code = (f"import sys\n{statement}\n"
            "print(' '.join(m for m in ('gymnasium', 'pybullet', 'torch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    return out.stdout.split()


@pytest.mark.parametrize("package", ["planners", "trajopt", "envs", "envs.collision", "envs.robot"])
def test_packages_below_the_env_load_no_gymnasium(package):
    assert _loaded(f"import {package}") == []


def test_import_envs_then_gymnasium_registers_the_ids():
    code = ("import envs\nimport gymnasium as gym\n"
            "print(sorted(k for k in gym.registry if k.startswith('cellplan/'))[0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "cellplan/IRB140Reach-v0"
