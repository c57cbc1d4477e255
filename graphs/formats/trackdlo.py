"""trackDLO laboratory harness models (``model.json``) → :class:`HarnessTopology`.

The upstream format (markuswnuk91/trackDLO) is a JSON object with

* ``topologyModel``: an N×N symmetric adjacency matrix; entry (i, j) > 0 is
  the length in metres of the segment between nodes i and j;
* ``branchSpecifications``: ``{"branch_1": {"radius": 0.01, "color": [1, 0, 0],
  ...}, ...}``, per *branch*, where a branch in trackDLO's ``topologyModel``
  is the path between two nodes that are not pass-through (a leaf or a
  branch point), so one branch may span several matrix edges;
* optionally ``labels`` (marker positions, each with its ``branch`` number
  and that branch's ``branchLength``) and ``name``.

Nodes become ``n0 … n{N-1}`` in matrix order and segments ``s0, s1, …`` for
every i < j with a positive entry, in row-major order.

How radius and colour reach segments (our reading of the upstream code):
trackDLO numbers its branches while walking the tree — it roots the tree at
the first leaf row, builds it breadth-first, then visits the branch points in
row order and, for each, its neighbours (parent first, then children by
index), following pass-through nodes to the next leaf or branch point, and
skipping a branch already made from its other end. A chain without any
branch point is one branch. ``branch_k`` is the k-th branch in that walk;
every segment on it gets diameter = 2 × radius and its colour (``[r, g, b]``
in 0–1, or 0–255, written ``#rrggbb``). Where the file states a branch's
length (``length`` in the specification, or ``branchLength`` in its labels)
it is checked against the summed segment lengths; if the branches cannot be
lined up (different count, a length that disagrees, not a tree) diameters
and colours are left unset and a warning says why. In the five shipped
models every node is a leaf or branch point, so each branch is one segment
and the walk coincides with the row-major edge order.
"""

from __future__ import annotations

import math
import re
from collections import deque
from typing import Any

from schemas.errors import InvalidTopology
from schemas.topology import HarnessTopology
from schemas.validation import validate_as

__all__ = ["is_trackdlo", "read_trackdlo"]

_BRANCH_KEY = re.compile(r"^branch_(\d+)$")
_LENGTH_TOLERANCE = 1e-6  # metres; the files write lengths to the millimetre or finer
_SYMMETRY_TOLERANCE = 1e-8  # as upstream's own check


def is_trackdlo(data: Any) -> bool:
    """Whether a decoded JSON document is a trackDLO model (it has ``topologyModel``).

    Parameters
    ----------
    data : object
        A decoded JSON document.

    Returns
    -------
    bool
        True for an object with a ``topologyModel`` key.
    """
    return isinstance(data, dict) and "topologyModel" in data


def read_trackdlo(
    data: dict[str, Any], *, name: str | None = None
) -> tuple[HarnessTopology, list[str]]:
    """Build the topology of a trackDLO model (lengths already in metres).

    Parameters
    ----------
    data : dict
        The decoded JSON object.
    name : str, optional
        Topology name used when the model has no ``name``.

    Returns
    -------
    topology : HarnessTopology
        Units "m"; not yet checked structurally.
    warnings : list of str
        Asymmetric entries, branch specifications that do not line up.

    Raises
    ------
    InvalidTopology
        If ``topologyModel`` is not a square matrix of finite, non-negative
        numbers (the field names the entry).
    """
    warnings: list[str] = []
    matrix = _matrix(data.get("topologyModel"))
    n = len(matrix)
    edges: list[tuple[int, int, float]] = []
    for i in range(n):
        if matrix[i][i] != 0:
            warnings.append(f"topologyModel[{i}][{i}] is {matrix[i][i]}; the diagonal is ignored")
        for j in range(i + 1, n):
            a, b = matrix[i][j], matrix[j][i]
            if abs(a - b) > _SYMMETRY_TOLERANCE:
                warnings.append(
                    f"topologyModel is not symmetric at [{i}][{j}] ({a} vs {b}); "
                    f"using {a if a > 0 else b}"
                )
            length = a if a > 0 else b
            if length > 0:
                edges.append((i, j, length))

    looks = _branch_looks(data, n, edges, warnings)
    segments = [
        {"id": f"s{k}", "from": f"n{i}", "to": f"n{j}", "length": length, **looks.get(k, {})}
        for k, (i, j, length) in enumerate(edges)
    ]
    title = data.get("name")
    document = {
        "name": title if isinstance(title, str) and title.strip() else (name or "unnamed"),
        "units": "m",
        "nodes": [{"id": f"n{i}"} for i in range(n)],
        "segments": segments,
    }
    return validate_as(HarnessTopology, document, InvalidTopology), warnings


def _matrix(raw: Any) -> list[list[float]]:
    if not isinstance(raw, list) or not raw:
        raise InvalidTopology(
            "topologyModel must be a non-empty square matrix", field="topologyModel"
        )
    n = len(raw)
    out: list[list[float]] = []
    for i, row in enumerate(raw):
        if not isinstance(row, list) or len(row) != n:
            raise InvalidTopology(
                f"topologyModel must be {n}×{n}; row {i} is not a list of {n} numbers",
                field=f"topologyModel[{i}]",
            )
        values = []
        for j, x in enumerate(row):
            ok = isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            if not ok or x < 0:
                raise InvalidTopology(
                    f"expected a finite length ≥ 0 in metres, got {x!r}",
                    field=f"topologyModel[{i}][{j}]",
                )
            values.append(float(x))
        out.append(values)
    return out


def _branch_looks(
    data: dict[str, Any], n: int, edges: list[tuple[int, int, float]], warnings: list[str]
) -> dict[int, dict[str, Any]]:
    """Segment index → ``{"diameter": ..., "color": ..., "labels": [...]}`` from the branches."""
    specs = data.get("branchSpecifications")
    if not isinstance(specs, dict) or not specs:
        return {}
    numbered = sorted(
        (int(m.group(1)), key, spec)
        for key, spec in specs.items()
        if (m := _BRANCH_KEY.match(str(key))) and isinstance(spec, dict)
    )
    if len(numbered) != len(specs):
        warnings.append("branchSpecifications has keys other than branch_<k>; those are ignored")
    branches = _branches(n, edges)
    if branches is None:
        warnings.append("topologyModel is not a tree; branch radii and colours not applied")
        return {}
    if len(numbered) != len(branches):
        warnings.append(
            f"{len(numbered)} branchSpecifications but the matrix has {len(branches)} branches; "
            "radii and colours not applied"
        )
        return {}
    stated = _stated_lengths(data)
    looks: dict[int, dict[str, Any]] = {}
    for (number, key, spec), path in zip(numbered, branches, strict=True):
        total = math.fsum(edges[k][2] for k in path)
        for claimed in stated.get(number, set()) | _spec_length(spec):
            if abs(claimed - total) > _LENGTH_TOLERANCE + 1e-3 * total:
                warnings.append(
                    f"{key} is said to be {claimed} m long but its segments add up to "
                    f"{total:.6g} m; radii and colours not applied"
                )
                return {}
        look: dict[str, Any] = {"labels": [key]}
        radius = spec.get("radius")
        if isinstance(radius, int | float) and not isinstance(radius, bool):
            if math.isfinite(radius) and radius > 0:
                look["diameter"] = 2.0 * float(radius)
            else:
                warnings.append(f"{key}.radius {radius!r} is not a positive length; ignored")
        color = _color(spec.get("color"))
        if color is not None:
            look["color"] = color
        for k in path:
            looks[k] = look
    return looks


def _branches(n: int, edges: list[tuple[int, int, float]]) -> list[list[int]] | None:
    """Edge indices of each branch, in trackDLO's order; ``None`` if not a tree."""
    if len(edges) != n - 1:
        return None
    adjacent: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for k, (i, j, _) in enumerate(edges):
        adjacent[i].append((j, k))
        adjacent[j].append((i, k))
    degree = [len(a) for a in adjacent]
    root = next((i for i in range(n) if degree[i] == 1), None)
    if root is None:
        return None
    # Breadth-first from the root leaf; neighbours in index order, parent first.
    order: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    seen = {root}
    queue = deque([root])
    while queue:
        x = queue.popleft()
        for y, k in sorted(adjacent[x]):
            if y not in seen:
                seen.add(y)
                order[x].append((y, k))
                order[y].insert(0, (x, k))
                queue.append(y)
    if len(seen) != n:
        return None
    hubs = [i for i in range(n) if degree[i] > 2]
    if not hubs:
        return [list(range(len(edges)))] if edges else []
    branches: list[list[int]] = []
    made: set[frozenset[int]] = set()
    for hub in hubs:
        for y, k in order[hub]:
            path, previous, current = [k], hub, y
            while degree[current] == 2:
                nxt, k2 = next((z, kz) for z, kz in adjacent[current] if z != previous)
                path.append(k2)
                previous, current = current, nxt
            key = frozenset(path)
            if key not in made:
                made.add(key)
                branches.append(path)
    return branches


def _stated_lengths(data: dict[str, Any]) -> dict[int, set[float]]:
    stated: dict[int, set[float]] = {}
    labels = data.get("labels")
    if not isinstance(labels, list):
        return stated
    for label in labels:
        if not isinstance(label, dict):
            continue
        branch, length = label.get("branch"), label.get("branchLength")
        if isinstance(branch, int) and isinstance(length, int | float):
            stated.setdefault(branch, set()).add(float(length))
    return stated


def _spec_length(spec: dict[str, Any]) -> set[float]:
    length = spec.get("length")
    if isinstance(length, int | float) and not isinstance(length, bool):
        return {float(length)}
    return set()


def _color(raw: Any) -> str | None:
    if not isinstance(raw, list) or len(raw) != 3:
        return None
    if not all(isinstance(c, int | float) and not isinstance(c, bool) for c in raw):
        return None
    scale = 255.0 if all(0 <= c <= 1 for c in raw) else 1.0
    r, g, b = (max(0, min(255, round(c * scale))) for c in raw)
    return f"#{r:02x}{g:02x}{b:02x}"
