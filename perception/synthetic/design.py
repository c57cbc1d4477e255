"""The design and the knobs of a synthetic scene: what is laid out, and how realistic it looks.

:class:`SynthKnobs` holds every realism knob with its default (issue #5's) and checks them on
construction, so a bad knob fails before any drawing. :class:`Design` is the harness tree as index
arrays, with what the layout needs precomputed once: distances along the harness between nodes,
the centre node the layout grows from, each segment's reach, and the clearance rule (step 3 of
:mod:`perception.synthetic`). Two centreline points further apart *along the harness* than ``G``
must be at least ``r₁ + r₂ + c`` apart in the plane (``c`` = ``clearance_diameters`` × the largest
diameter, at least ``min_clearance_m``); ``G = (c + 2·r_max) / sin(θ/2)`` with θ the smallest
branch angle, so points closer along the harness are near each other only at a junction.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from graphs.topology import Topology, build_topology
from schemas.errors import LoomError
from schemas.topology import HarnessTopology

__all__ = [
    "BRANCH_ANGLE",
    "STEP_M",
    "Design",
    "SynthKnobs",
    "SynthesisError",
    "built_design",
    "design_of",
]

#: Plane step of the layout march (metres).
STEP_M: Final = 0.0025
#: Smallest angle between two branches leaving a node (radians).
BRANCH_ANGLE: Final = math.radians(40.0)
#: The angles a shallow branch (``shallow_branches``) leaves at from a branch placed before it.
SHALLOW_ANGLE: Final = (math.radians(24.0), math.radians(35.0))


class SynthesisError(LoomError):
    """A scene the synthesizer cannot make: bad knobs, or a design that does not fit the view."""

    status = 422
    title = "Cannot synthesize the scene"


@dataclass(frozen=True, slots=True)
class SynthKnobs:
    """Realism knobs of :func:`synthesize`; the defaults are issue #5's.

    Lengths in metres, angles in degrees, image quantities in pixels or 8-bit levels.
    """

    #: σ of the Gaussian disparity noise (px).
    disparity_noise_px: float = 0.25
    #: Share of harness pixels whose disparity is invalid (NaN), in blobs.
    invalid_fraction: float = 0.03
    #: Wobble of the harness boundary (px; at most this, σ = 0.6 of it), drawn independently
    #: in the image and in the disparity.
    mask_jitter_px: float = 1.0
    #: Lighting gradient across the image: gain within 1 ± ``lighting``.
    lighting: float = 0.2
    #: Attached components (connectors, clips) per sample.
    attachments: int = 2
    #: Their size range.
    attachment_size_m: tuple[float, float] = (0.005, 0.015)
    #: Largest tilt of the work surface against the image plane.
    max_tilt_deg: float = 15.0
    #: Let part of the harness leave the frame.
    partial: bool = False
    #: Share of the harness length outside the frame when ``partial``.
    partial_fraction: tuple[float, float] = (0.1, 0.4)
    #: Distance of the surface along the optical axis.
    distance_m: tuple[float, float] = (0.8, 1.5)
    width: int = 1216
    height: int = 1024
    #: Focal length (fx = fy, px); the principal point is the image centre.
    fx: float = 1400.0
    baseline_m: float = 0.25
    #: Diameter of segments whose design gives none.
    default_diameter_m: float = 0.010
    #: Clearance between cables, in multiples of the largest diameter …
    clearance_diameters: float = 2.0
    #: … and at least this.
    min_clearance_m: float = 0.015
    #: Largest curvature of the random bends (1/m); steering may bend tighter.
    bend_curvature_per_m: float = 6.0
    #: Smallest bend radius, also at least 4 diameters.
    min_bend_radius_m: float = 0.03
    #: Frame margin the layout keeps free when not ``partial`` (px).
    margin_px: int = 12
    #: σ of the sensor noise, independent in image and background (8-bit levels).
    sensor_noise: float = 2.0
    #: Share of surface pixels with invalid disparity (textureless spots), in blobs.
    surface_invalid_fraction: float = 0.01
    #: Marks on the surface (in image and background alike).
    clutter: int = 3
    # The table's realism (issue 16 item 4). Each is off by default, and a knob left at its
    # default draws nothing, so the samples of every earlier seed stay bit for bit the same.
    #: Relative σ of each built length around its design length (normal, within ±3σ).
    length_deviation_rel: float = 0.0
    #: Every cable one dark tape colour, whatever the design says.
    mono_colour: bool = False
    #: Places (0–3) where a leaf lies across another cable, lifted by the lower one's diameter.
    crossings: int = 0
    #: Places (0–3) where a leaf's tip lies on another cable (a T), lifted by its diameter.
    tees: int = 0
    #: Share of the leaves that end in a connector housing (part of the leaf's length).
    connectors: float = 0.0
    #: Darkness of the shadows the harness casts on the table (image only; 0 = none).
    shadows: float = 0.0
    #: Share of the silhouette's edge band (±2 px) with invalid disparity, in blobs.
    edge_dropout: float = 0.0
    #: Share of a junction's branches (after its trunk) that leave 24–35° from one placed
    #: before them, as thin branches taped into a bundle part from it.
    shallow_branches: float = 0.0

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> SynthesisError:
            return SynthesisError(
                f"{name} {why}, got {getattr(self, name)!r}", field=f"knobs.{name}"
            )

        for name in (
            "disparity_noise_px",
            "invalid_fraction",
            "mask_jitter_px",
            "lighting",
            "max_tilt_deg",
            "sensor_noise",
            "surface_invalid_fraction",
            "clearance_diameters",
            "min_clearance_m",
            "bend_curvature_per_m",
            "length_deviation_rel",
            "connectors",
            "shadows",
            "edge_dropout",
            "shallow_branches",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise bad(name, "must be a finite number ≥ 0")
        for name in ("invalid_fraction", "surface_invalid_fraction", "lighting"):
            if getattr(self, name) >= 0.5:
                raise bad(name, "must be below 0.5")
        if not isinstance(self.partial, bool):
            raise bad("partial", "must be true or false")
        if not isinstance(self.mono_colour, bool):
            raise bad("mono_colour", "must be true or false")
        if self.length_deviation_rel > 0.1:
            raise bad("length_deviation_rel", "must be at most 0.1")
        for name in ("connectors", "edge_dropout", "shallow_branches"):
            if getattr(self, name) > 1:
                raise bad(name, "must be at most 1")
        if self.shadows >= 0.9:
            raise bad("shadows", "must be below 0.9")
        for name in ("crossings", "tees"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 3):
                raise bad(name, "must be an integer within 0..3")
        if self.max_tilt_deg >= 60:
            raise bad("max_tilt_deg", "must be below 60")
        for name in ("fx", "baseline_m", "default_diameter_m", "min_bend_radius_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise bad(name, "must be a finite number > 0")
        for name in ("width", "height"):
            if not (isinstance(getattr(self, name), int) and 16 <= getattr(self, name) <= 20000):
                raise bad(name, "must be an integer within 16..20000")
        for name in ("attachments", "clutter", "margin_px"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise bad(name, "must be an integer ≥ 0")
        for name, lo_bound, hi_bound in (
            ("attachment_size_m", 0.0, 0.1),
            ("partial_fraction", 0.0, 0.95),
            ("distance_m", 0.05, 100.0),
        ):
            pair = getattr(self, name)
            if not (
                isinstance(pair, tuple)
                and len(pair) == 2
                and all(isinstance(x, int | float) and math.isfinite(x) for x in pair)
                and lo_bound < pair[0] <= pair[1] <= hi_bound
            ):
                raise bad(name, f"must be a pair (lo, hi) with {lo_bound} < lo ≤ hi ≤ {hi_bound}")

    def to_json(self) -> dict[str, Any]:
        """The knobs as JSON values (tuples as lists), as ``truth.json`` records them.

        The table knobs (issue 16) are left out at their defaults, so the ``truth.json`` of a
        default sample stays byte for byte what it was; the knobs (pairs as tuples) remake it.

        Returns
        -------
        dict of str to JSON value
            One entry per field, by its name.
        """
        result: dict[str, Any] = json.loads(json.dumps(asdict(self)))
        for name, default in _TABLE_DEFAULTS.items():
            if result[name] == default:
                del result[name]
        return result


#: The table knobs and their defaults: recorded in ``truth.json`` only when set.
_TABLE_DEFAULTS: Final = {
    "length_deviation_rel": 0.0,
    "mono_colour": False,
    "crossings": 0,
    "tees": 0,
    "connectors": 0.0,
    "shadows": 0.0,
    "edge_dropout": 0.0,
    "shallow_branches": 0.0,
}


@dataclass(frozen=True, slots=True)
class Design:
    """The tree as index arrays; ``ends[k]`` are the node indices of segment k (design order).

    Lengths are metres; node and segment indices follow the design document's order.
    """

    spec: HarnessTopology  # the wire document, in metres, as ``truth.json`` records it
    name: str
    node_ids: tuple[str, ...]
    segment_ids: tuple[str, ...]
    ends: NDArray[np.int64]  # (S, 2)
    lengths: NDArray[np.float64]  # (S,)
    radii: NDArray[np.float64]  # (S,)
    colours: tuple[str | None, ...]
    incident: tuple[tuple[int, ...], ...]  # node -> segments
    geodesic: NDArray[np.float64]  # (N, N) distance along the harness between nodes
    centre: int
    depth: NDArray[np.float64]  # (S,) reach from a segment's centre-side node to its last leaf
    clearance: float
    exempt: float  # G: points closer than this along the harness need no clearance
    branch_angle: float

    @property
    def total_length(self) -> float:
        """The summed length of every segment.

        Returns
        -------
        float
            Metres.
        """
        return float(self.lengths.sum())

    def longest_path(self) -> float:
        """The longest leaf-to-leaf distance along the harness (its span when stretched).

        Returns
        -------
        float
            Metres.
        """
        return float(self.geodesic.max())


def design_of(topology: Topology | HarnessTopology, knobs: SynthKnobs) -> Design:
    """The design of :func:`perception.synthetic.synthesize`, checked and as arrays.

    Parameters
    ----------
    topology : Topology or HarnessTopology
        The design (a tree; every segment needs a length).
    knobs : SynthKnobs
        For the default diameter and the clearance.

    Returns
    -------
    Design

    Raises
    ------
    SynthesisError
        A segment without length.
    InvalidTopology, NotATree
        A design that is not a valid tree.
    """
    spec, tree = _as_design(topology)
    return _build(spec, tree, knobs)


def _build(spec: HarnessTopology, tree: Topology, knobs: SynthKnobs) -> Design:
    """The arrays of a design checked as a tree (:func:`design_of`)."""
    node_ids = tuple(n.id for n in spec.nodes)
    index = {n: i for i, n in enumerate(node_ids)}
    lengths, radii, ends = [], [], []
    for i, s in enumerate(spec.segments):
        if s.length is None:
            raise SynthesisError(
                f"segment {s.id!r} has no length; synthesis needs every length",
                field=f"segments[{i}].length",
            )
        lengths.append(s.length)
        radii.append((s.diameter or knobs.default_diameter_m) / 2)
        ends.append((index[s.from_], index[s.to]))
    incident: list[list[int]] = [[] for _ in node_ids]
    for k, (a, b) in enumerate(ends):
        incident[a].append(k)
        incident[b].append(k)
    geodesic, centre, depth = _reach(ends, lengths, incident)
    r_max = max(radii)
    clearance = max(knobs.clearance_diameters * 2 * r_max, knobs.min_clearance_m)
    max_degree = max(len(x) for x in incident)
    # Branches at a node keep ≥ 40° apart, less only where a node has more than 8.
    angle = min(BRANCH_ANGLE, 0.9 * 2 * math.pi / max_degree)
    # near a node cables are exempt from the clearance as far as two branches at the
    # smallest angle take to part by it
    closest = min(angle, SHALLOW_ANGLE[0]) if knobs.shallow_branches > 0 else angle
    exempt = (clearance + 2 * r_max) / math.sin(closest / 2) + 2 * STEP_M
    return Design(
        spec=spec,
        name=spec.name,
        node_ids=node_ids,
        segment_ids=tuple(s.id for s in spec.segments),
        ends=np.asarray(ends, np.int64),
        lengths=np.asarray(lengths, np.float64),
        radii=np.asarray(radii, np.float64),
        colours=tuple(s.color for s in spec.segments),
        incident=tuple(tuple(x) for x in incident),
        geodesic=geodesic,
        centre=centre,
        depth=depth,
        clearance=clearance,
        exempt=exempt,
        branch_angle=angle,
    )


def built_design(design: Design, knobs: SynthKnobs, rng: np.random.Generator) -> Design:
    """The design as built: each length drawn around its design length (``length_deviation_rel``).

    A real harness is made to tolerances; the layout then lays out these lengths, so the
    truth's ``segments[].length_m`` is the built length while ``topology`` keeps the design's.

    Parameters
    ----------
    design : Design
    knobs : SynthKnobs
        ``length_deviation_rel``: the relative σ (normal, cut at ±3σ); 0 draws nothing.
    rng : numpy.random.Generator
        One normal draw per segment, in design order.

    Returns
    -------
    Design
        ``design`` itself when the knob is 0, else a copy with the built lengths (and the
        distances along the harness that follow from them).
    """
    sigma = knobs.length_deviation_rel
    if sigma == 0:
        return design
    factor = 1.0 + sigma * np.clip(rng.standard_normal(len(design.lengths)), -3.0, 3.0)
    lengths = design.lengths * factor
    ends = [(int(a), int(b)) for a, b in design.ends]
    incident = [list(x) for x in design.incident]
    geodesic, centre, depth = _reach(ends, [float(x) for x in lengths], incident)
    return replace(design, lengths=lengths, geodesic=geodesic, centre=centre, depth=depth)


def _reach(
    ends: list[tuple[int, int]], lengths: list[float], incident: list[list[int]]
) -> tuple[NDArray[np.float64], int, NDArray[np.float64]]:
    """Distances along the harness, its centre node and each segment's reach from it."""
    geodesic = _tree_distances(len(incident), ends, lengths, incident)
    centre = int(np.argmin(geodesic.max(axis=1)))
    depth = np.zeros(len(ends))
    for k, (a, b) in enumerate(ends):
        far = b if geodesic[centre, b] > geodesic[centre, a] else a
        beyond = np.isclose(geodesic[centre], geodesic[centre, far] + geodesic[far])
        depth[k] = lengths[k] + float(geodesic[far, beyond].max())
    return geodesic, centre, depth


def _as_design(topology: Topology | HarnessTopology) -> tuple[HarnessTopology, Topology]:
    """The design both as the wire document (for ``truth.json``) and as a checked tree."""
    if isinstance(topology, HarnessTopology):
        spec = topology.in_metres()
        return spec, build_topology(spec)
    if not isinstance(topology, Topology):
        raise TypeError(
            f"topology must be a Topology or HarnessTopology, got {type(topology).__name__}"
        )
    nodes = []
    for n in topology.nodes:
        label = topology.node_labels.get(n)
        nodes.append({"id": n} | ({"label": label} if label is not None else {}))
    segments = []
    for s in topology.segments:
        a, b = (s.child, s.parent) if s.reversed_in_design else (s.parent, s.child)
        doc: dict[str, Any] = {"id": s.id, "from": a, "to": b, "length": s.length}
        if s.diameter is not None:
            doc["diameter"] = s.diameter
        if s.color is not None:
            doc["color"] = s.color
        if s.labels:
            doc["labels"] = list(s.labels)
        if s.features:
            doc["features"] = dict(s.features)
        segments.append(doc)
    spec = HarnessTopology.model_validate_json(
        json.dumps(
            {
                "name": topology.name,
                "units": "m",
                "nodes": nodes,
                "segments": segments,
                "root": topology.root,
            }
        )
    )
    return spec, topology


def _tree_distances(
    n: int,
    ends: list[tuple[int, int]],
    lengths: list[float],
    incident: list[list[int]],
) -> NDArray[np.float64]:
    """All-pairs distances along a tree: one traversal per node, O(N²)."""
    dist = np.zeros((n, n), np.float64)
    for source in range(n):
        row = dist[source]
        seen = np.zeros(n, bool)
        seen[source] = True
        stack = [source]
        while stack:
            node = stack.pop()
            for k in incident[node]:
                a, b = ends[k]
                other = b if a == node else a
                if not seen[other]:
                    seen[other] = True
                    row[other] = row[node] + lengths[k]
                    stack.append(other)
    return dist
