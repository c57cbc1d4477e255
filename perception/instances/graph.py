"""The 2-D observed graph of one image: the one place instance results become schema models.

The routes of an image need no graph, but the matching against a design does
(:mod:`graphs`): the skeleton's paths become segments between its free ends and intersections,
in pixels, as an :class:`~schemas.graph.ObservedGraphSpec` — the contract the service and the
matching read. :class:`~perception.instances.result.Instances` builds it on first access.
"""

from __future__ import annotations

import numpy as np

from perception.dlo.skeleton import PathEnd, Skeleton
from schemas.graph import ObservedGraphSpec, ObservedNode, ObservedSegment

__all__ = ["observed_graph"]


def observed_graph(skeleton: Skeleton) -> ObservedGraphSpec:
    """The observed 2-D graph of a skeleton, in pixels.

    Nodes are the free ends (``e{path}_{side}``), the intersections (``i{k}``) and one node per
    closed loop (``l{path}``, a segment from it to itself), positions ``(x, y) = (col, row)``;
    segments (``p{path}``) are the skeleton paths with their pixel length, polyline (``(x, y)``
    per pixel, a loop closed on its first pixel), diameter (twice the median half-width) and
    ``truncated`` where a free end touches the image border.

    Parameters
    ----------
    skeleton : Skeleton
        From :func:`~perception.dlo.skeleton.skeletonize_mask` (and Loom's clean-up).

    Returns
    -------
    ObservedGraphSpec
        ``units="px"``, ``frame="image"``.

    Notes
    -----
    Built with pydantic's ``model_construct``: every value is made here and meets the schema
    (non-empty ids, lengths ≥ 1, diameters > 0 or None), and validating the polylines of a
    large skeleton cost up to 5 ms an image; ``tests/perception/test_loom.py`` checks that
    validating the result changes nothing.

    Examples
    --------
    >>> from perception.dlo.skeleton import skeletonize_mask
    >>> m = np.zeros((9, 30), bool); m[3:6, 2:28] = True
    >>> graph = observed_graph(skeletonize_mask(m))
    >>> [n.id for n in graph.nodes], [s.id for s in graph.segments]
    (['e0_0', 'e0_1'], ['p0'])
    """
    h, w = skeleton.shape
    nodes = [
        ObservedNode.model_construct(
            id=f"i{x.index}", position=[float(x.center[1]), float(x.center[0])]
        )
        for x in skeleton.intersections
    ]
    segments = []

    def node_of(end: PathEnd) -> str:
        if end.intersection is not None:
            return f"i{end.intersection}"
        name = f"e{end.path}_{end.side}"
        nodes.append(
            ObservedNode.model_construct(
                id=name, position=[float(end.pixel[1]), float(end.pixel[0])]
            )
        )
        return name

    for p in skeleton.paths:
        px = p.pixels
        if p.closed:
            a = b = f"l{p.index}"
            nodes.append(
                ObservedNode.model_construct(id=a, position=[float(px[0, 1]), float(px[0, 0])])
            )
            ring = np.concatenate([px, px[:1]])
        else:
            a, b = node_of(p.ends[0]), node_of(p.ends[1])
            ring = px
        steps = np.diff(ring.astype(np.float64), axis=0)
        length = float(np.hypot(steps[:, 0], steps[:, 1]).sum()) if len(steps) else 0.0
        half = float(np.median(skeleton.distance[px[:, 0], px[:, 1]]))
        truncated = any(
            e.intersection is None and (e.pixel[0] in (0, h - 1) or e.pixel[1] in (0, w - 1))
            for e in p.ends
        )
        segments.append(
            ObservedSegment.model_construct(
                id=f"p{p.index}",
                from_=a,
                to=b,
                length=max(length, 1.0),
                polyline=ring[:, ::-1].astype(np.float64).tolist(),
                diameter=2.0 * half if half > 0 else None,
                color=None,
                truncated=truncated,
                features={},
            )
        )
    return ObservedGraphSpec.model_construct(
        units="px", frame="image", nodes=nodes, segments=segments
    )
