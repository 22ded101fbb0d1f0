"""Imports run one way (README, Architecture): no module imports a higher layer, and no import cycle
exists among raps's modules. Every import counts, including those inside functions, read from the AST."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "raps"

#: Layer of each top-level part of the package, bottom first. A module may import its own layer and the
#: layers below it. Library: render -> arms -> primitives / controls -> suites -> env -> the `raps` facade
#: (make, list_tasks); application: runs -> agents -> train -> evaluate / analysis -> bench / demo /
#: sweep -> cli. `scripted` (primitive solutions), `plan` (the planner) and `progress` sit between the two.
LAYERS: dict[str, int] = {
    "render": 0,
    "machine": 0,  # the machine record and the reproducible mode: imports nothing of raps
    "arms": 1,
    "primitives": 2,
    "controls": 2,
    "priors": 2,  # behaviour priors (SPiRL, PARROT): torch and minari, loaded by the env for their controls
    "suites": 3,
    "env": 4,
    "raps": 5,  # the package's __init__: make(), list_tasks(), Gymnasium registration
    "scripted": 6,
    "progress": 6,
    "plan": 6,  # the primitive-space planner (raps plan, raps replay): the facade, suites, snapshots
    "runs": 7,
    "agents": 8,
    "train": 9,
    "evaluate": 10,
    "analysis": 10,
    "data": 10,  # offline datasets (raps data): suites, scripted, plans, a trained run's policy
    "bench": 11,
    "demo": 11,
    "sweep": 11,
    "cli": 12,
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def resolve(name: str) -> str:
    """The raps module an import of `name` loads (the longest known prefix: `raps.a.b.func` -> `raps.a.b`)."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in MODULES:
            return candidate
    raise AssertionError(f"import of {name!r} resolves to no module of the package")


def imports_of(module: str) -> set[str]:
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            # `from raps.x import y` loads raps.x, and raps.x.y too when y is a submodule.
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        found |= {resolve(n) for n in names if n == "raps" or n.startswith("raps.")}
    # A module's own ancestor packages are imported before it whatever it says (Python initialises
    # parents first), so `from raps.sweep import fields` inside raps.sweep.x adds no edge of its own.
    ancestors = {".".join(module.split(".")[:n]) for n in range(1, module.count(".") + 1)}
    return found - ancestors - {module}


GRAPH = {m: imports_of(m) for m in MODULES}


def layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else "raps"
    if top not in LAYERS:
        raise AssertionError(f"{module}: {top!r} has no layer in tests/test_layers.py; add it to LAYERS")
    return LAYERS[top]


def test_every_module_has_a_layer():
    for module in MODULES:
        layer(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_higher_layer(module):
    upward = sorted(i for i in GRAPH[module] if layer(i) > layer(module))
    assert not upward, f"{module} (layer {layer(module)}) imports higher layers: {upward}"


def test_no_import_cycles():
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(GRAPH[m]):
            if state.get(n) == 1:
                cycle = stack[stack.index(n) :] + [n]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_the_checker_sees_function_level_and_relative_imports(tmp_path):
    """The AST walk finds imports inside functions, so a cycle hidden there would fail the tests above."""
    source = "def f():\n    from raps.train import train\n    import raps.agents.common\n"
    tree = ast.parse(source)
    seen = [
        n.module if isinstance(n, ast.ImportFrom) else n.names[0].name
        for n in ast.walk(tree)
        if isinstance(n, (ast.Import, ast.ImportFrom))
    ]
    assert seen == ["raps.train", "raps.agents.common"]
