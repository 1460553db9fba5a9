"""The package's layers: a scene flows scene -> plan -> model -> env / CLI / validation, and no module
imports one above it (function-level imports included)."""
from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "wavegym"


def _unit(module: str) -> str:
    """A module's layer unit: its subpackage (sph, models, env, validation) or its top-level module."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def import_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(PKG.parent).with_suffix("")
        module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        package = module if rel.name == "__init__" else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    name = ".".join(base + ([node.module] if node.module else []))
                else:
                    name = node.module or ""
                targets = [name] + [f"{name}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                if t.startswith("wavegym.") and t != "wavegym":
                    unit = _unit(t)
                    if (PKG / unit).is_dir() or (PKG / f"{unit}.py").is_file():
                        graph.setdefault(_unit(module), set()).add(unit)
    for k in graph:
        graph[k].discard(k)
    return graph


def test_no_two_layers_import_each_other():
    graph = import_graph()
    # every unit that reaches another through the graph must not be reached back from it
    def reach(a):
        seen, todo = set(), [a]
        while todo:
            for b in graph.get(todo.pop(), ()):
                if b not in seen:
                    seen.add(b)
                    todo.append(b)
        return seen

    cycles = sorted((a, b) for a in graph for b in reach(a) if a < b and a in reach(b))
    assert cycles == [], f"layers importing each other: {cycles}"


def test_the_solver_and_the_tiers_know_nothing_of_the_env_the_cli_or_the_validation():
    graph = import_graph()
    above = {"env", "cli", "validation", "plan", "run", "calibration", "replay", "bench"}
    assert graph["sph"] & above == set()
    assert graph["models"] & above == set()
    assert "models" not in graph["sph"]  # the contract both keep lives below them, in wavemodel.py
    assert graph["wavemodel"] <= {"probes"}
