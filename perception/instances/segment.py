"""One image and its cable mask → DLO routes: the entry point, choosing the method by name.

:func:`segment_instances` checks the input, cleans the mask and hands it to the method named in
:data:`METHODS` — ``"faithful"`` ([CVF-DLO]_ §III-A, §III-C as published,
:mod:`perception.instances.faithful`) or ``"loom"`` (Loom's method,
:mod:`perception.instances.loom`) — with that method's own options dataclass
(:mod:`perception.instances.options`). A new method is one more row of the table.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import NDArray

from perception.instances.faithful import segment_faithful
from perception.instances.loom import segment_loom
from perception.instances.options import FaithfulOptions, LoomOptions, Method
from perception.instances.prepare import checked_inputs, clean_in_box
from perception.instances.result import Instances

__all__ = ["METHODS", "segment_instances"]

#: ``method=`` of :func:`segment_instances` → (its options dataclass, the function that runs it).
_METHOD_TABLE: Final[Mapping[str, tuple[type[Any], Callable[..., Instances]]]] = {
    "faithful": (FaithfulOptions, segment_faithful),
    "loom": (LoomOptions, segment_loom),
}
#: ``method=`` choices of :func:`segment_instances`.
METHODS: Final = tuple(_METHOD_TABLE)


def segment_instances(
    image_bgr: NDArray[np.uint8],
    mask: NDArray[np.generic],
    *,
    branched: bool | Literal["auto"] = "auto",
    window: int = 10,
    method: Method = "loom",
    options: FaithfulOptions | LoomOptions | None = None,
) -> Instances:
    """DLO instances (routes) of one image from its cable mask ([CVF-DLO]_ §III-A, §III-C).

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray of uint8
        The source image, BGR.
    mask : (H, W) array_like
        The cable mask (non-zero = cable).
    branched : bool or "auto", optional
        ``"auto"`` (default): the method judges each junction from the image — two cables
        crossing (their ends pair into straight continuations) or a harness branching (a Y or
        T, a trunk splitting) — and treats it as such
        (:mod:`perception.instances.junctions`); :attr:`Instances.junctions` says what was
        decided. ``True`` overrides it: every junction is a bifurcation and every candidate
        route is kept, as the paper does on BWH. ``False``: every junction is a crossing and
        the most consistent route of each endpoint by C_R (Eq. 11) is kept, as the paper does
        on EWD and SBHC. ``method="faithful"`` applies the decision to the whole image (the
        paper's pipeline has one switch): branched where any junction is a bifurcation.
    window : int, optional
        Half-size, px, of the end window of §III-A (:func:`~perception.dlo.features.end_features`).
    method : {"faithful", "loom"}, optional
        ``"loom"`` (default, measured better on every set: ``docs/BENCHMARKS.md``): spurs
        dropped and false junctions resolved, gaps bridged, End Pairs by minimum-cost
        matching with width-scaled directions, chains of paths on no route kept as routes
        (loops and knots), and route masks from the mask itself
        (:mod:`perception.instances.loom`). ``"faithful"``: the paper's pipeline
        (:mod:`perception.instances.faithful`).
    options : FaithfulOptions or LoomOptions, optional
        The options of ``method`` (:mod:`perception.instances.options`); ``None``: its
        defaults (:data:`~perception.instances.options.LOOM_OPTIONS` for ``"loom"``).

    Returns
    -------
    Instances
        An empty mask or one with no skeleton gives no route and a ``reason``, never an error.

    Raises
    ------
    ValueError
        An unknown ``method``, or ``branched`` neither a bool nor ``"auto"``.
    TypeError
        ``options`` of another method's type (e.g. :class:`FaithfulOptions` with
        ``method="loom"``).
    InvalidImage
        ``image_bgr`` is not ``(H, W, 3)`` uint8 or ``mask`` is not 2-D of the image's size
        (the message names both sizes).

    Notes
    -----
    Where the route search exceeds ``limit`` routes or ``max_steps`` steps, a greedy subset
    stands in (:func:`~perception.instances.routes.candidate_routes`). Closed loops are
    routes of their own either way.

    Examples
    --------
    Two bands crossing at right angles on a grey image: two cables, two routes.

    >>> image = np.full((80, 80, 3), 60, np.uint8)
    >>> mask = np.zeros((80, 80), bool)
    >>> mask[37:43, 5:75] = True  # a horizontal band, 6 px wide
    >>> mask[5:75, 37:43] = True  # a vertical one across it
    >>> found = segment_instances(image, mask, branched=False)
    >>> len(found.routes), found.reason
    (2, None)
    >>> found = segment_instances(image, mask, branched=False, method="faithful")
    >>> len(found.routes)
    2

    Left to decide, the method takes the junction for a crossing:

    >>> found = segment_instances(image, mask)
    >>> found.junctions, found.branched, len(found.routes)
    (('crossing',), False, 2)
    """
    if method not in _METHOD_TABLE:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if isinstance(branched, bool | np.bool_):
        branched = bool(branched)
    elif branched != "auto":
        raise ValueError(f"branched must be True, False or 'auto', got {branched!r}")
    kind, run = _METHOD_TABLE[method]
    chosen = kind() if options is None else options
    if not isinstance(chosen, kind):
        raise TypeError(f"method={method!r} takes {kind.__name__}, got {type(chosen).__name__}")
    img, fg = checked_inputs(image_bgr, mask)
    cleaned = clean_in_box(fg) if chosen.clean else fg.astype(bool)
    return run(img, cleaned, branched=branched, window=window, options=chosen)
