"""Pure graph algorithms of Loom: topology, uniqueness, matching, route networks.

Nothing here imports OpenCV, open3d, onnxruntime or FastAPI, and nothing does I/O but
the importers reading the XSD files of a folder the caller names (``xsd_dir``).

Which module does what
----------------------
:mod:`graphs.formats`
    :func:`~graphs.formats.read_topology`: a design from uploaded bytes (Loom JSON,
    trackDLO, KBL, VEC), format told from the content, always in metres.
:mod:`graphs.topology`
    :func:`~graphs.topology.build_topology`: the directed harness tree T of [Topo23]_.
:mod:`graphs.observed`
    :func:`~graphs.observed.build_observed`: the observed graph G, checked, in matcher units.
:mod:`graphs.uniqueness`
    :func:`~graphs.uniqueness.uniqueness`: ζ (Eq. 3 of [Topo23]_), automorphisms, orbits,
    and the feature-aware ζ.
:mod:`graphs.enumerate`
    the solution space of [Topo23]_ Algorithms 1–2: iterate, find, test, count.
:mod:`graphs.cost`
    the feature cost f(X) of Eqs. 1 and 4 of [Topo23]_, block by block.
:mod:`graphs.optimal`
    :func:`~graphs.optimal.match`: the optimum of that cost and the k best, without
    enumerating (full and partial views); its parts are the private modules
    ``_match_views``, ``_match_programme`` and ``_match_alternatives``.
:mod:`graphs.routes`, :mod:`graphs.route_swaps`
    the route search of [CVF-DLO]_ §III-C (Algorithm 1, Eqs. 2–4 and 11) and the
    dropping of routes that swap between cables running together.
:mod:`graphs.structure`, :mod:`graphs.json_input`, :mod:`graphs.recursion`
    structural checks, JSON decoding and the recursion limit shared by the above.
:mod:`graphs.examples`
    the harness of [Topo23]_, random trees and synthetic observations (tests, benchmarks).

The public names live in those modules (``from graphs.optimal import match``); this
package imports none of them, so that importing one module stays cheap.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

__all__: list[str] = []
