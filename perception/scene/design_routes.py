"""Designed cable routes: LABD's ``W0x_y.json`` tube meshes → centrelines.

The LABD scene of [CVF-DLO]_ §IV-D comes with its design: six harnesses, 14 cables. LABD ships
each designed cable as the **vertices of its tube mesh** (radius ≈ 3 mm, many
duplicates, in strips that do not follow the cable's order), with its two terminals. The
route identification and the design ribbons need the centreline, ordered from
``Terminal_1`` to ``Terminal_2``. :func:`tube_centreline` recovers it:

1. vertices are de-duplicated on a 0.5 mm grid (seams and caps repeat them);
2. every vertex is replaced by the centroid of the vertices within ``radius`` (8 mm, more
   than the tube's diameter): around a ring the offsets cancel, so the centroids lie on the
   axis; along the cable they only slide, which the ordering does not mind;
3. centroids are thinned on a 2 mm grid and joined by a minimum spanning tree of their
   k nearest neighbours (components, where sparse straight stretches leave gaps, are joined
   by their closest pair); the tree path between the centroids nearest to the two terminals
   is the centreline.

The result is within about 1 mm of the axis (the thinning grid) and reaches the terminals
to within their distance from the tube's ends (≈ 2 mm on LABD).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from schemas.errors import LoomError
from schemas.scene import DesignedRoute

__all__ = [
    "InvalidDesignRoute",
    "read_design_dir",
    "read_labd_cable",
    "route_arrays",
    "tube_centreline",
]

#: Neighbourhood radius of the ring centroids (m): above the LABD tube's 6 mm diameter.
RING_RADIUS: Final = 0.008
#: De-duplication grid of the raw vertices and thinning grid of the centroids (m).
_VERTEX_GRID: Final = 0.0005
_CENTROID_GRID: Final = 0.002
_NEIGHBOURS: Final = 8


class InvalidDesignRoute(LoomError):
    """A designed route (or a LABD cable file) that cannot be read or has no centreline."""

    status = 422
    title = "Invalid designed route"


def tube_centreline(
    vertices: ArrayLike,
    *,
    start: ArrayLike | None = None,
    stop: ArrayLike | None = None,
    radius: float = RING_RADIUS,
) -> NDArray[np.float64]:
    """The ordered centreline of a tube mesh given by its vertices (see the module notes).

    Parameters
    ----------
    vertices : (N, 3) array_like
        Tube vertices, any order, duplicates allowed.
    start, stop : (3,) array_like, optional
        Where the centreline should start and stop (the terminals). By default the two ends
        of the tree's longest path.
    radius : float
        Ring-centroid neighbourhood (m); must exceed the tube's diameter.

    Returns
    -------
    (M, 3) ndarray of float64
        From ``start`` to ``stop``.

    Raises
    ------
    InvalidDesignRoute
        Fewer than two distinct vertices, or not finite.
    """
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(v)):
        raise InvalidDesignRoute("tube vertices must be finite numbers", field="Cable")
    v = _unique(v, _VERTEX_GRID)
    if len(v) < 2:
        raise InvalidDesignRoute("a tube needs at least two distinct vertices", field="Cable")
    # strategy: every pair within ``radius`` adds each vertex to the other's sum
    pairs = cKDTree(v).query_pairs(radius, output_type="ndarray")
    n = len(v)
    src = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    counts = np.bincount(src, minlength=n).astype(np.float64)
    sums = np.stack([np.bincount(src, weights=v[dst, k], minlength=n) for k in range(3)], 1)
    c = _unique(sums / counts[:, None], _CENTROID_GRID)
    if len(c) < 2:
        return np.array([c[0], c[0]]) if len(c) else v[:2]
    mst = _spanning_tree(c)
    a = _nearest(c, start) if start is not None else None
    b = _nearest(c, stop) if stop is not None else None
    if a is None:
        a = _farthest(mst, b if b is not None else 0)
    if b is None:
        b = _farthest(mst, a)
    return c[_tree_path(mst, a, b)]


def read_labd_cable(
    source: str | os.PathLike[str] | bytes, *, id: str | None = None
) -> DesignedRoute:
    """Read one LABD ``W0x_y.json`` (UTF-8 with a BOM) into a :class:`DesignedRoute`.

    The centreline runs from ``Terminal_1`` to ``Terminal_2``; the id defaults to the file
    stem (``W01_1``).

    Parameters
    ----------
    source : str, path-like or bytes
        The file, or its content.
    id : str, optional
        The route's id (default: the file stem; ``"cable"`` for bytes).

    Returns
    -------
    DesignedRoute
        The centreline (:func:`tube_centreline`) and the terminals the file gives.

    Raises
    ------
    InvalidDesignRoute
        Unreadable, not JSON, or without ``Cable`` vertices / terminals of 3 numbers.
    """
    name = id
    if isinstance(source, bytes):
        raw = source
    else:
        path = Path(source)
        name = name or path.stem
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise InvalidDesignRoute(
                f"cannot read {path}: {exc.strerror}", field="design"
            ) from None
    try:
        doc = json.loads(raw.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidDesignRoute(f"{name or 'cable'}: not JSON ({exc})", field="design") from None
    if not isinstance(doc, dict) or "Cable" not in doc:
        raise InvalidDesignRoute(f"{name or 'cable'}: no 'Cable' vertices", field="design.Cable")
    terminals = []
    for key in ("Terminal_1", "Terminal_2"):
        t = doc.get(key)
        if t is not None:
            arr = np.asarray(t, dtype=np.float64)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InvalidDesignRoute(f"{name}: {key} must be 3 numbers", field=f"design.{key}")
            terminals.append(arr)
    try:
        verts = np.asarray(doc["Cable"], dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidDesignRoute(
            f"{name}: Cable must be [[x, y, z], …]", field="design.Cable"
        ) from None
    if verts.ndim != 2 or verts.shape[1] != 3:
        raise InvalidDesignRoute(f"{name}: Cable must be [[x, y, z], …]", field="design.Cable")
    line = tube_centreline(
        verts,
        start=terminals[0] if terminals else None,
        stop=terminals[1] if len(terminals) > 1 else None,
    )
    return DesignedRoute(
        id=name or "cable",
        polyline=line.tolist(),
        terminals=[t.tolist() for t in terminals],
    )


def read_design_dir(
    folder: str | os.PathLike[str], *, pattern: str = "W*.json"
) -> list[DesignedRoute]:
    """Every LABD cable file of a folder, in name order.

    Parameters
    ----------
    folder : str or path-like
        LABD's ``LABD_design_cables`` or a folder like it.
    pattern : str
        Glob of the cable files.

    Returns
    -------
    list of DesignedRoute
        One per file (:func:`read_labd_cable`).

    Raises
    ------
    InvalidDesignRoute
        The folder is missing or holds no cable file.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InvalidDesignRoute(f"no such folder: {root}", field="design")
    files = sorted(root.glob(pattern))
    if not files:
        raise InvalidDesignRoute(f"no {pattern} cable files in {root}", field="design")
    return [read_labd_cable(f) for f in files]


def route_arrays(
    routes: Sequence[DesignedRoute],
) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
    """Each designed route's centreline and terminals as arrays.

    Parameters
    ----------
    routes : sequence of DesignedRoute
        The designed routes.

    Returns
    -------
    list of (str, (M, 3) ndarray, (T, 3) ndarray)
        ``(id, polyline, terminals)`` of each, in metres.
    """
    return [
        (
            r.id,
            np.asarray(r.polyline, dtype=np.float64),
            np.asarray(r.terminals, dtype=np.float64).reshape(-1, 3),
        )
        for r in routes
    ]


# ---------------------------------------------------------------------------------------------


def _unique(points: NDArray[np.float64], grid: float) -> NDArray[np.float64]:
    key = np.round(points / grid).astype(np.int64)
    key -= key.min(axis=0)
    span = key.max(axis=0) + 1
    flat = (key[:, 0] * span[1] + key[:, 1]) * span[2] + key[:, 2]  # one integer per cell
    _, first = np.unique(flat, return_index=True)
    return points[np.sort(first)]


def _nearest(points: NDArray[np.float64], target: ArrayLike) -> int:
    t = np.asarray(target, dtype=np.float64).reshape(3)
    return int(np.argmin(np.linalg.norm(points - t, axis=1)))


def _spanning_tree(points: NDArray[np.float64]):  # type: ignore[no-untyped-def]
    """MST of the k-nearest-neighbour graph, components joined by their closest pairs."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, minimum_spanning_tree
    from scipy.spatial import cKDTree

    n = len(points)
    k = min(_NEIGHBOURS, n - 1)
    tree = cKDTree(points)
    dist, nn = tree.query(points, k + 1)
    rows = [np.repeat(np.arange(n), k)]
    cols = [nn[:, 1:].ravel()]
    weights = [np.maximum(dist[:, 1:].ravel(), 1e-12)]
    graph = coo_matrix((weights[0], (rows[0], cols[0])), shape=(n, n)).tocsr()
    count, labels = connected_components(graph, directed=False)
    while count > 1:
        # join the first component to its nearest other component, then recount
        inside = np.flatnonzero(labels == labels[0])
        outside = np.flatnonzero(labels != labels[0])
        d, j = cKDTree(points[outside]).query(points[inside])
        i = int(np.argmin(d))
        rows.append(np.array([inside[i]]))
        cols.append(np.array([outside[j[i]]]))
        weights.append(np.array([max(float(d[i]), 1e-12)]))
        graph = coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        ).tocsr()
        count, labels = connected_components(graph, directed=False)
    return minimum_spanning_tree(graph)


def _farthest(mst, source: int) -> int:  # type: ignore[no-untyped-def]
    from scipy.sparse.csgraph import shortest_path

    d = shortest_path(mst, directed=False, indices=source)
    return int(np.argmax(np.where(np.isfinite(d), d, -1)))


def _tree_path(mst, a: int, b: int) -> list[int]:  # type: ignore[no-untyped-def]
    from scipy.sparse.csgraph import shortest_path

    _, pred = shortest_path(mst, directed=False, indices=a, return_predecessors=True)
    path = [b]
    while path[-1] != a:
        path.append(int(pred[path[-1]]))
    return path[::-1]
