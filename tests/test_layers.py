"""The layering of docs/ARCHITECTURE.md, checked on the imports of every module (an AST walk).

Layers run one way: ``schemas ← graphs ← perception ← service``. Inside perception,
``image`` and ``dlo`` are shared; the pipelines (``instances``, ``stereo``, ``scene``) import
only those, graphs and schemas, never each other; the synthesizer and the evaluation may import
the pipelines they exercise. Inside service, ``store`` knows nothing of jobs, HTTP or the CLI,
``jobs`` nothing of HTTP or the CLI, ``http`` nothing of the CLI. No import cycle between modules
(imports inside functions count: they run all the same).
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import networkx as nx
import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("schemas", "graphs", "perception", "service")
LAYER = {name: rank for rank, name in enumerate(PACKAGES)}

#: Subpackage → the subpackages of the same package it may import (besides itself).
ALLOWED: Mapping[str, frozenset[str]] = {
    "perception.image": frozenset(),
    "perception.dlo": frozenset({"perception.image"}),
    "perception.instances": frozenset({"perception.image", "perception.dlo"}),
    "perception.stereo": frozenset({"perception.image", "perception.dlo"}),
    "perception.scene": frozenset({"perception.image", "perception.dlo"}),
    "perception.evaluation": frozenset(
        {"perception.image", "perception.dlo", "perception.instances"}
    ),
    "perception.synthetic": frozenset({"perception.image", "perception.dlo", "perception.stereo"}),
    "service.store": frozenset({"service.settings", "service.version"}),
    "service.jobs": frozenset({"service.store", "service.settings", "service.reports"}),
    "service.http": frozenset(
        {"service.store", "service.jobs", "service.settings", "service.version", "service.reports"}
    ),
}


def module_sources(root: Path = REPO) -> dict[str, str]:
    """Dotted module name → source, for every module of the four packages."""
    out: dict[str, str] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path.read_text(encoding="utf-8")
    return out


def imports_of(module: str, source: str, is_package: bool = False) -> set[str]:
    """The project modules ``module`` imports (absolute names, relative ones resolved)."""
    found: set[str] = set()
    base = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base.split(".")[: len(base.split(".")) - node.level + 1]
                name = ".".join([*anchor, node.module] if node.module else anchor)
            else:
                name = node.module or ""
            found.add(name)
            found.update(f"{name}.{alias.name}" for alias in node.names)
    return {name for name in found if name.split(".")[0] in LAYER}


def _owner(name: str) -> str | None:
    """The most specific key of :data:`ALLOWED` that ``name`` lies in."""
    best = None
    for key in ALLOWED:
        if (name == key or name.startswith(key + ".")) and (best is None or len(key) > len(best)):
            best = key
    return best


def _area(name: str) -> str:
    """The subpackage (or top-level module) of a package that ``name`` belongs to."""
    parts = name.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else name


def layer_violations(sources: Mapping[str, str], packages: Iterable[str] = ()) -> list[str]:
    """Every upward import, import of a forbidden sibling, and import cycle, as messages."""
    pkgs = set(packages) | {m for m in sources if _is_package(m, sources)}
    known = set(sources)
    graph: nx.DiGraph = nx.DiGraph()
    problems: list[str] = []
    for module, source in sources.items():
        graph.add_node(module)
        for name in sorted(imports_of(module, source, module in pkgs)):
            target = _resolve(name, known)
            if target is None or target == module:
                continue
            graph.add_edge(module, target)
            top, target_top = module.split(".")[0], target.split(".")[0]
            if LAYER[target_top] > LAYER[top]:
                problems.append(f"upward import: {module} imports {target}")
                continue
            if target_top != top:
                continue
            owner = _owner(module)
            if owner is None:
                continue
            here, there = _area(module), _area(target)
            if there in (here, top):
                continue
            if not any(there == a or there.startswith(a + ".") for a in ALLOWED[owner]):
                problems.append(f"{owner} may not import {there}: {module} imports {target}")
    for cycle in nx.simple_cycles(graph):
        if len(cycle) > 1 and not _package_init_edge(cycle):
            problems.append("import cycle: " + " → ".join([*cycle, cycle[0]]))
    return problems


def _is_package(module: str, sources: Mapping[str, str]) -> bool:
    return any(other.startswith(module + ".") for other in sources)


def _package_init_edge(cycle: list[str]) -> bool:
    """A package's ``__init__`` re-exporting its own submodules is not a cycle of layers."""
    return all(
        any(a.startswith(b + ".") or b.startswith(a + ".") for b in cycle if b != a) for a in cycle
    )


def _resolve(name: str, known: set[str]) -> str | None:
    """The module that an imported dotted name lives in (``pkg.mod.func`` → ``pkg.mod``)."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def test_the_code_keeps_its_layers() -> None:
    problems = layer_violations(module_sources())
    assert problems == [], "\n".join(problems)


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("graphs.topology", "from perception.image.io import read_mask\n", "upward import"),
        ("schemas.graph", "def f():\n    import service.settings\n", "upward import"),
        (
            "perception.stereo.graph",
            "from perception.instances.segment import segment_instances\n",
            "perception.stereo may not import perception.instances",
        ),
        (
            "perception.image.io",
            "from perception.dlo.skeleton import Skeleton\n",
            "perception.image may not import perception.dlo",
        ),
        (
            "service.store.storage",
            "from service.http.problems import problem\n",
            "service.store may not import service.http",
        ),
        ("perception.dlo.pairing", "from perception.dlo.skeleton import Skeleton\n", "cycle"),
    ],
)
def test_a_bad_import_is_caught(module: str, source: str, expected: str) -> None:
    sources = module_sources()
    assert layer_violations(sources) == []
    sources[module] = sources[module] + "\n" + source
    if expected == "cycle":  # make skeleton import pairing back
        sources["perception.dlo.skeleton"] += "\nfrom perception.dlo.pairing import pair_ends\n"
    problems = layer_violations(sources)
    assert any(expected in p for p in problems), problems


def test_relative_imports_are_resolved() -> None:
    assert imports_of("graphs.formats.kbl", "from ._xmltools import x\n") >= {
        "graphs.formats._xmltools"
    }
    assert imports_of("graphs.formats", "from . import kbl\n", is_package=True) >= {
        "graphs.formats.kbl"
    }
