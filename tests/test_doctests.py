"""The examples in the docstrings of graphs/ and perception/ run, and print what they say.

Every module of the two pure layers is imported and its doctests run (``doctest``'s own finder:
module, classes, functions). A module without examples passes trivially; the main entry points
carry one each, and :data:`ENTRY_POINTS` checks that they still do.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = ("graphs", "perception")

#: Functions whose docstring must hold a runnable example (the first thing a newcomer calls).
ENTRY_POINTS = (
    "graphs.formats.read_topology",
    "graphs.uniqueness.uniqueness",
    "graphs.optimal.match",
    "perception.instances.segment_instances",
    "perception.stereo.graph.stereo_graph",
    "perception.scene.pipeline.run_scene",
)


def _modules() -> list[str]:
    names = []
    for package in PACKAGES:
        root = importlib.import_module(package)
        names.append(package)
        names += [m.name for m in pkgutil.walk_packages(root.__path__, package + ".")]
    return sorted(names)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"


@pytest.mark.parametrize("dotted", ENTRY_POINTS)
def test_entry_points_have_examples(dotted: str) -> None:
    module_name, _, attr = dotted.rpartition(".")
    function = getattr(importlib.import_module(module_name), attr)
    examples = doctest.DocTestParser().get_examples(function.__doc__ or "")
    assert examples, f"{dotted} has no runnable example in its docstring"
