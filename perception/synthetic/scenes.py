"""Harness scene synthesizer: a design and a seed → a stereo sample with its ground truth.

The scene is the paper's station (001, §III): a harness lying on a work surface in a random,
non-overlapping configuration, seen by a rectified stereo camera (1216×1024, fx ≈ 1400 px,
baseline 0.25 m) 0.8–1.5 m away. A sample has what a station writes (image, background,
disparity, calibration) plus ``truth`` and the per-pixel ``segments`` label map, so every step
of the stereo pipeline (mask → skeleton → 3D → MST graph → match) can be scored.

Steps
-----
1. **Surface.** A plane at distance ``Z0`` along the optical axis, tilted up to
   ``max_tilt_deg``; the distance is drawn from ``distance_m``, no nearer than the design's
   size needs.
2. **Layout** (plane coordinates, metres). The tree grows breadth-first from its centre node.
   Each segment is marched in steps of ≈2.5 mm with a smooth random curvature (a few
   sinusoids, bend radius ≥ ``min_bend_radius_m``), rate-limited, and steered away from
   obstacles seen ahead (a distance field of the cables placed so far and of the frame). The
   polyline has exactly the design length, and because the cable lies flat on the plane its
   3D centreline (at height r above it) has that length too. Branches leave a node in free
   directions at least 40° apart (the largest subtree first, continuing the trunk) and run
   straight for G/2, so a junction looks like one.
3. **Clearance.** Two centreline points further apart *along the harness* than ``G`` must be
   at least ``r₁ + r₂ + c`` apart in the plane (``c`` = ``clearance_diameters`` × the largest
   diameter, at least ``min_clearance_m``); ``G = (c + 2·r_max) / sin(θ/2)`` with θ the
   smallest branch angle, so points closer along the harness are near each other only at a
   junction. A failed segment is retried with other headings, a crowded junction whole, a
   layout restarted, and after four failed layouts the surface is moved 8 % further away; a
   design that does not fit even at the largest distance is a :class:`SynthesisError`.
4. **Partial view** (``partial=True``): the fitted layout is shifted along a random direction
   until a fraction in ``partial_fraction`` of the harness length is outside the frame.
5. **Rendering.** Centrelines are projected and rasterized; a distance transform gives, per
   pixel, the nearest centreline and the distance to it, so the tube (radius r·fx/Z px) is
   drawn with anti-aliased, jittered edges and shaded by its surface normal. Disparity is
   ``fx·B/Z`` everywhere, with the tube's top surface on the harness, Gaussian noise and
   invalid blobs. Attachments (boxes or discs glued to a cable's side) are drawn last.

Determinism: one ``numpy.random.Generator`` seeded with ``seed`` drives everything.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

import cv2
import numpy as np
from numpy.typing import NDArray

from graphs.topology import Topology, build_topology
from perception.stereo.sample import StereoSample, write_sample
from schemas.errors import LoomError
from schemas.sample import (
    ATTACHMENT_LABEL,
    SampleTruth,
    StereoCalibration,
    TruthAttachment,
    TruthNode,
    TruthSegment,
    TruthSurface,
)
from schemas.topology import HarnessTopology

__all__ = ["SynthKnobs", "SynthesisError", "synthesize", "write_synthetic_set"]

#: Plane step of the layout march (metres).
_STEP: Final = 0.0025
#: Cell of the layout distance fields (metres).
_CELL: Final = 0.0025
#: Smallest angle between two branches leaving a node (radians).
_BRANCH_ANGLE: Final = math.radians(40.0)

#: Plausible cable colours (BGR): tapes, corrugated tubes, single wires.
_CABLE_COLOURS: Final = {
    "black": (34, 34, 36),
    "grey": (85, 85, 88),
    "blue": (150, 85, 35),
    "red": (40, 40, 185),
    "green": (55, 135, 50),
    "yellow": (40, 195, 215),
    "orange": (30, 120, 230),
    "brown": (40, 65, 105),
    "white": (220, 222, 224),
    "violet": (140, 50, 110),
    "pink": (170, 130, 230),
}
_COLOUR_NAMES: Final = {
    **{name: name for name in _CABLE_COLOURS},
    "gray": "grey",
    "purple": "violet",
    **{"bk": "black", "sw": "black", "gy": "grey", "gr": "grey", "bu": "blue", "bl": "blue"},
    **{"rd": "red", "rt": "red", "gn": "green", "ye": "yellow", "ge": "yellow", "og": "orange"},
    **{"or": "orange", "bn": "brown", "br": "brown", "wh": "white", "ws": "white"},
    **{"vt": "violet", "vi": "violet", "pk": "pink", "rs": "pink"},
}
#: Work surfaces (BGR): grey, beige, green cutting mat, blue-grey.
_SURFACES: Final = ((176, 178, 180), (158, 184, 204), (128, 156, 126), (192, 178, 160))
#: Brightest highlight on a cable's top (8-bit levels).
_HIGHLIGHT: Final = 30.0
#: Connector and clip colours (BGR).
_ATTACHMENT_COLOURS: Final = ((235, 235, 235), (60, 60, 60), (40, 110, 225), (150, 90, 30))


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
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise bad(name, "must be a finite number ≥ 0")
        for name in ("invalid_fraction", "surface_invalid_fraction", "lighting"):
            if getattr(self, name) >= 0.5:
                raise bad(name, "must be below 0.5")
        if not isinstance(self.partial, bool):
            raise bad("partial", "must be true or false")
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
        """The knobs as JSON values (tuples as lists), as ``truth.json`` records them."""
        result: dict[str, Any] = json.loads(json.dumps(asdict(self)))
        return result


def synthesize(
    topology: Topology | HarnessTopology,
    *,
    seed: int,
    knobs: SynthKnobs | None = None,
) -> StereoSample:
    """Make one synthetic stereo sample of a design.

    Parameters
    ----------
    topology : Topology or HarnessTopology
        The design (a tree; every segment needs a length).
    seed : int
        ≥ 0; the same seed and knobs give the same sample, bit for bit.
    knobs : SynthKnobs, optional
        Realism knobs; the defaults when omitted.

    Returns
    -------
    StereoSample
        ``image``, ``background``, ``disparity``, ``calibration``, ``truth`` and ``segments``
        (``mask`` is None: derive it from the background, or take ``segments > 0`` as truth).

    Raises
    ------
    SynthesisError
        A negative seed, a segment without length, or a design that does not fit the field
        of view at the largest distance.
    InvalidTopology, NotATree
        A design that is not a valid tree.
    """
    knobs = SynthKnobs() if knobs is None else knobs
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SynthesisError(f"seed must be an integer ≥ 0, got {seed!r}", field="seed")
    spec, tree = _as_design(topology)
    design = _Design.build(spec, tree, knobs)
    rng = np.random.default_rng(seed)
    camera = _Camera.from_knobs(knobs)
    plane, layout = _fit_layout(design, camera, knobs, rng)
    if knobs.partial:
        layout = _shift_partially(design, camera, plane, layout, knobs, rng)
    return _render(design, spec, camera, plane, layout, knobs, rng, seed)


def write_synthetic_set(
    topology: Topology | HarnessTopology,
    out_dir: str | Path,
    *,
    seed: int,
    count: int = 1,
    knobs: SynthKnobs | None = None,
    progress: Callable[[int, int, Path], None] | None = None,
) -> list[Path]:
    """Synthesize ``count`` samples into ``out_dir/sample_{i:04d}/``; return the folders.

    Sample ``i`` uses seed ``seed + i``, so any one sample of a set can be remade alone
    (``--seed S --count N`` sample 3 is ``--seed S+3 --count 1`` sample 0).
    ``progress(i, count, folder)`` is called after each sample is written.
    """
    if not isinstance(count, int) or count < 1:
        raise SynthesisError(f"count must be an integer ≥ 1, got {count!r}", field="count")
    if not isinstance(seed, int) or seed < 0:
        raise SynthesisError(f"seed must be an integer ≥ 0, got {seed!r}", field="seed")
    out = Path(out_dir)
    folders = []
    for i in range(count):
        sample = synthesize(topology, seed=seed + i, knobs=knobs)
        folder = write_sample(out / f"sample_{i:04d}", sample)
        folders.append(folder)
        if progress is not None:
            progress(i, count, folder)
    return folders


# ---------------------------------------------------------------------------------------------
# the design, as arrays


@dataclass(frozen=True, slots=True)
class _Design:
    """The tree as index arrays; ``ends[k]`` are the node indices of segment k (design order)."""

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

    @staticmethod
    def build(spec: HarnessTopology, tree: Topology, knobs: SynthKnobs) -> _Design:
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
        geodesic = _tree_distances(len(node_ids), ends, lengths, incident)
        centre = int(np.argmin(geodesic.max(axis=1)))
        depth = np.zeros(len(ends))
        for k, (a, b) in enumerate(ends):
            far = b if geodesic[centre, b] > geodesic[centre, a] else a
            beyond = np.isclose(geodesic[centre], geodesic[centre, far] + geodesic[far])
            depth[k] = lengths[k] + float(geodesic[far, beyond].max())
        r_max = max(radii)
        clearance = max(knobs.clearance_diameters * 2 * r_max, knobs.min_clearance_m)
        max_degree = max(len(x) for x in incident)
        # Branches at a node keep ≥ 40° apart, less only where a node has more than 8.
        angle = min(_BRANCH_ANGLE, 0.9 * 2 * math.pi / max_degree)
        exempt = (clearance + 2 * r_max) / math.sin(angle / 2) + 2 * _STEP
        return _Design(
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

    @property
    def total_length(self) -> float:
        return float(self.lengths.sum())

    def longest_path(self) -> float:
        """The longest leaf-to-leaf distance along the harness (its span when stretched)."""
        return float(self.geodesic.max())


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


# ---------------------------------------------------------------------------------------------
# camera and surface


@dataclass(frozen=True, slots=True)
class _Camera:
    width: int
    height: int
    fx: float
    cx: float
    cy: float
    baseline: float

    @staticmethod
    def from_knobs(knobs: SynthKnobs) -> _Camera:
        return _Camera(
            width=knobs.width,
            height=knobs.height,
            fx=float(knobs.fx),
            cx=(knobs.width - 1) / 2,
            cy=(knobs.height - 1) / 2,
            baseline=float(knobs.baseline_m),
        )

    def calibration(self) -> StereoCalibration:
        return StereoCalibration(
            width=self.width,
            height=self.height,
            fx=self.fx,
            fy=self.fx,
            cx=self.cx,
            cy=self.cy,
            baseline_m=self.baseline,
        )

    def project(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 3) camera-frame points → (N, 2) pixels ``[u, v]``."""
        z = points[:, 2]
        return np.stack(
            [self.fx * points[:, 0] / z + self.cx, self.fx * points[:, 1] / z + self.cy], axis=1
        )

    def rays(self, uv: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 2) pixels → (N, 3) rays with z = 1."""
        return np.stack(
            [(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fx, np.ones(len(uv))],
            axis=1,
        )

    def in_frame(self, uv: NDArray[np.float64], margin: float = 0.0) -> NDArray[np.bool_]:
        return (
            (uv[:, 0] >= margin)
            & (uv[:, 0] <= self.width - 1 - margin)
            & (uv[:, 1] >= margin)
            & (uv[:, 1] <= self.height - 1 - margin)
        )


@dataclass(frozen=True, slots=True)
class _Plane:
    """The surface ``m · X = offset``; ``m`` points away from the camera, (e1, e2, m) right-handed.

    Plane coordinates ``(a, b)`` run along ``e1`` ≈ image x and ``e2`` ≈ image y.
    """

    origin: NDArray[np.float64]  # where the optical axis meets the plane
    m: NDArray[np.float64]
    e1: NDArray[np.float64]
    e2: NDArray[np.float64]
    tilt_deg: float

    @staticmethod
    def sample(distance: float, max_tilt_deg: float, rng: np.random.Generator) -> _Plane:
        tilt = math.radians(rng.uniform(0.0, max_tilt_deg))
        azimuth = rng.uniform(0.0, 2 * math.pi)
        m = np.array(
            [math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), math.cos(tilt)]
        )
        e1 = np.array([1.0, 0.0, 0.0]) - m[0] * m
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(m, e1)
        return _Plane(np.array([0.0, 0.0, distance]), m, e1, e2, math.degrees(tilt))

    @property
    def offset(self) -> float:
        return float(self.m @ self.origin)

    def to_camera(
        self, ab: NDArray[np.float64], height: float | NDArray[np.float64] = 0.0
    ) -> NDArray[np.float64]:
        """(N, 2) plane points ``height`` metres above the surface → (N, 3) camera frame."""
        h = np.asarray(height, np.float64).reshape(-1, 1)
        return self.origin + ab[:, :1] * self.e1 + ab[:, 1:2] * self.e2 - h * self.m

    def from_rays(self, rays: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 3) rays → (N, 2) plane coordinates where they meet the surface."""
        t = self.offset / (rays @ self.m)
        rel = rays * t[:, None] - self.origin
        return np.stack([rel @ self.e1, rel @ self.e2], axis=1)


# ---------------------------------------------------------------------------------------------
# layout


@dataclass(slots=True)
class _Layout:
    """Centreline polylines in plane coordinates (metres), in design segment order."""

    paths: list[NDArray[np.float64]]
    nodes: NDArray[np.float64]  # (N, 2)

    def shifted(self, offset: NDArray[np.float64]) -> _Layout:
        return _Layout([p + offset for p in self.paths], self.nodes + offset)


@dataclass(slots=True)
class _Region:
    """Distance fields on a grid over the allowed part of the plane."""

    origin: NDArray[np.float64]  # plane coordinates of cell (0, 0)
    shape: tuple[int, int]
    inside: NDArray[np.float32]  # distance to the region's edge (m), 0 outside
    centre: NDArray[np.float64]
    extent: float  # radius of the largest disc inside (m)


def _fit_layout(
    design: _Design, camera: _Camera, knobs: SynthKnobs, rng: np.random.Generator
) -> tuple[_Plane, _Layout]:
    """Draw surfaces and layouts until one fits; move the surface away when it does not."""
    lo, hi = knobs.distance_m
    usable = (
        (camera.width - 2 * knobs.margin_px) * (camera.height - 2 * knobs.margin_px) / camera.fx**2
    )
    footprint = float(np.sum(design.lengths * (2 * design.radii + design.clearance)))
    if footprint > usable * hi * hi:
        raise SynthesisError(
            f"design {design.name!r} (total length {design.total_length:.2f} m) covers "
            f"{footprint:.2f} m² with its clearance, more than the "
            f"{_fov_text(camera, knobs, hi)} field of view at the largest distance {hi} m",
            field="topology",
        )
    # A random layout packs its footprint into about a fifth of the area it spreads over.
    needed = math.sqrt(5.0 * footprint / usable)
    distance = float(rng.uniform(min(max(lo, needed), hi), hi))
    tries = 0
    for round_ in range(16):
        plane = _Plane.sample(distance, knobs.max_tilt_deg, rng)
        region = _region(camera, plane, knobs)
        for _ in range(4):
            tries += 1
            layout = _Grower(design, region, knobs, rng).grow()
            if layout is not None:
                return plane, layout
        if distance >= hi and round_ >= 8:
            break
        distance = min(hi, distance * 1.08 + 0.01)
    raise SynthesisError(
        f"no non-overlapping layout of design {design.name!r} (total length "
        f"{design.total_length:.2f} m, longest path {design.longest_path():.2f} m) fits the "
        f"{_fov_text(camera, knobs, hi)} field of view at the largest distance {hi} m "
        f"({tries} tries); use a larger distance_m or fewer segments",
        field="topology",
    )


def _fov_text(camera: _Camera, knobs: SynthKnobs, distance: float) -> str:
    w = (camera.width - 2 * knobs.margin_px) * distance / camera.fx
    h = (camera.height - 2 * knobs.margin_px) * distance / camera.fx
    return f"{w:.2f}×{h:.2f} m"


def _region(camera: _Camera, plane: _Plane, knobs: SynthKnobs) -> _Region:
    """The frame, less its margin, on the surface: a convex quadrilateral, as a distance field."""
    m = float(knobs.margin_px)
    corners = np.array(
        [
            [m, m],
            [camera.width - 1 - m, m],
            [camera.width - 1 - m, camera.height - 1 - m],
            [m, camera.height - 1 - m],
        ]
    )
    quad = plane.from_rays(camera.rays(corners))
    lo = quad.min(axis=0) - 4 * _CELL
    hi = quad.max(axis=0) + 4 * _CELL
    shape = (
        math.ceil((hi[1] - lo[1]) / _CELL) + 1,
        math.ceil((hi[0] - lo[0]) / _CELL) + 1,
    )
    inside = np.zeros(shape, np.uint8)
    cells = np.round((quad - lo) / _CELL * 16).astype(np.int32)
    cv2.fillConvexPoly(inside, cells, 255, cv2.LINE_8, 4)
    field_ = cv2.distanceTransform(inside, cv2.DIST_L2, 5).astype(np.float32) * _CELL
    row, col = np.unravel_index(int(np.argmax(field_)), shape)
    return _Region(
        origin=lo,
        shape=shape,
        inside=field_,
        centre=lo + np.array([col, row], np.float64) * _CELL,
        extent=float(field_.max()),
    )


@dataclass(slots=True)
class _Placed:
    """Centreline points placed so far, flat, for the pairwise clearance test."""

    xy: NDArray[np.float64]
    radius: NDArray[np.float64]
    s: NDArray[np.float64]  # arc length from the segment's start node
    length: NDArray[np.float64]  # its segment's length
    first: NDArray[np.int64]  # start node of its segment
    last: NDArray[np.int64]  # end node

    @staticmethod
    def empty() -> _Placed:
        z = np.zeros(0)
        zi = np.zeros(0, np.int64)
        return _Placed(np.zeros((0, 2)), z, z, z, zi, zi)

    def add(self, path: NDArray[np.float64], radius: float, first: int, last: int) -> _Placed:
        n = len(path)
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        return _Placed(
            np.concatenate([self.xy, path]),
            np.concatenate([self.radius, np.full(n, radius)]),
            np.concatenate([self.s, s]),
            np.concatenate([self.length, np.full(n, s[-1])]),
            np.concatenate([self.first, np.full(n, first, np.int64)]),
            np.concatenate([self.last, np.full(n, last, np.int64)]),
        )


class _Grower:
    """One attempt at a layout: the tree grown breadth-first from its centre node."""

    def __init__(
        self, design: _Design, region: _Region, knobs: SynthKnobs, rng: np.random.Generator
    ) -> None:
        self.design = design
        self.region = region
        self.knobs = knobs
        self.rng = rng
        self.placed = _Placed.empty()
        self.occupied = np.zeros(region.shape, np.uint8)
        self.free = np.full(region.shape, np.inf, np.float32)  # distance to placed cables
        r_max = float(design.radii.max())
        self.r_max = r_max
        self.kappa_max = 1.0 / max(knobs.min_bend_radius_m, 8 * r_max)
        self.look = max(3.0 * (design.clearance + 2 * r_max), 0.05)

    def grow(self) -> _Layout | None:
        d = self.design
        nodes = np.full((len(d.node_ids), 2), np.nan)
        paths: list[NDArray[np.float64] | None] = [None] * len(d.segment_ids)
        root, region = d.centre, self.region
        towards: float | None = None
        if len(d.incident[root]) == 1:
            # A leaf (a single cable): start off-centre, heading across the frame.
            away = self.rng.uniform(0, 2 * math.pi)
            nodes[root] = region.centre + 0.6 * region.extent * np.array(
                [math.cos(away), math.sin(away)]
            )
            towards = away + math.pi
        else:
            nodes[root] = region.centre + self.rng.uniform(-0.15, 0.15, size=2) * region.extent
        queue: deque[tuple[int, float | None]] = deque([(root, towards)])
        while queue:
            node, arrival = queue.popleft()
            todo = [k for k in d.incident[node] if paths[k] is None]
            if not todo:
                continue
            saved = (self.placed, self.occupied.copy(), self.free)
            for _ in range(3):  # a crowded junction is retried whole before giving up
                grown = self._branch(node, arrival, todo, nodes[node], root)
                if grown is not None:
                    break
                self.placed, occupied, self.free = saved
                self.occupied = occupied.copy()
            if grown is None:
                return None
            for k, other, path, end_heading in grown:
                paths[k] = path
                nodes[other] = path[-1]
                queue.append((other, end_heading))
        return _Layout([p for p in paths if p is not None], nodes)

    def _branch(
        self,
        node: int,
        arrival: float | None,
        todo: list[int],
        origin: NDArray[np.float64],
        root: int,
    ) -> list[tuple[int, int, NDArray[np.float64], float]] | None:
        """Grow the segments ``todo`` out of ``node``; None if one of them finds no room."""
        d = self.design
        used = [] if arrival is None or node == root else [arrival + math.pi]
        # The biggest subtree first: it needs the freest direction, and as the trunk it
        # runs on through the junction (within ±20° at an inliner, ±35° at a branch).
        window = math.radians(20.0 if len(d.incident[node]) == 2 else 35.0)
        grown = []
        for i, k in enumerate(sorted(todo, key=lambda k: -d.depth[k])):
            a, b = d.ends[k]
            other = int(b if a == node else a)
            result: tuple[NDArray[np.float64], float] | None = None
            tried: list[float] = []
            for _ in range(6):
                heading = self._heading(
                    node, k, origin, used, tried, arrival if i == 0 else None, window
                )
                if heading is None:
                    break
                result = self._march(k, node, other, origin, heading)
                if result is not None:
                    used.append(heading)
                    break
                tried.append(heading)
            if result is None:
                return None
            path, end_heading = result
            self._place(path, float(d.radii[k]), node, other)
            grown.append((k, other, path, end_heading))
        return grown

    def _heading(
        self,
        start: int,
        k: int,
        origin: NDArray[np.float64],
        used: list[float],
        tried: list[float],
        prefer: float | None,
        window: float,
    ) -> float | None:
        """A direction to leave node ``start`` by along segment ``k``, or None if none is free.

        Candidates every 5°, at least the branch angle from the node's other branches, along
        which a straight run of length G (or the segment's, if shorter; :meth:`_march` walks
        the first G/2 straight) keeps every clearance rule. Among them one is drawn with
        probability ∝ the room along the ray beyond the
        junction (from 3G/4 as far as the segment's subtree reaches, 0.35 m at most), so
        branches spread into free space; with no room anywhere, the roomiest. ``prefer`` (an
        trunk, or the start leaf) keeps within ``window`` of it when it can.
        """
        d = self.design
        length, r = float(d.lengths[k]), float(d.radii[k])
        a, b = d.ends[k]
        end = int(b if a == start else a)
        angles: NDArray[np.float64] = self.rng.uniform(0, 2 * math.pi) + np.arange(
            72, dtype=np.float64
        ) * (2 * math.pi / 72)
        cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
        ok = np.ones(len(angles), bool)
        for other in used:
            ok &= _angle_between(angles, other) >= d.branch_angle
        for other in tried:
            ok &= _angle_between(angles, other) >= math.radians(7.0)
        # Hard: a straight run (as long as G or the segment) keeps every clearance rule.
        straight = min(d.exempt, length)
        rho = np.linspace(straight / 12, straight, 12)
        xs, ys = origin[0] + cos * rho, origin[1] + sin * rho
        ok &= (self._room_at(xs, ys, r, cables=False) >= 0).all(axis=1)
        q_xy, q_min, from_start, from_end = self._neighbours(k, start, end, origin, straight)
        if len(q_xy) and ok.any():
            dx = xs[:, :, None] - q_xy[None, None, :, 0]
            dy = ys[:, :, None] - q_xy[None, None, :, 1]
            along = np.minimum(
                rho[None, :, None] + from_start[None, None, :],
                length - rho[None, :, None] + from_end[None, None, :],
            )
            clash = (dx * dx + dy * dy < q_min) & (along >= d.exempt)
            ok &= ~clash.any(axis=(1, 2))
        if prefer is not None:
            near = ok & (_angle_between(angles, prefer) <= window)
            if near.any():
                ok = near
        if not ok.any():
            return None
        # Soft: room beyond the junction.
        first = min(0.75 * d.exempt, length)
        last = max(first, min(float(d.depth[k]), 0.35))
        rho = np.linspace(first, last, 12)
        room = self._room_at(origin[0] + cos * rho, origin[1] + sin * rho, r).min(axis=1)
        good = ok & (room > 0)
        if good.any():
            weights = np.where(good, room, 0.0)
            return float(angles[self.rng.choice(len(angles), p=weights / weights.sum())])
        return float(angles[ok][int(np.argmax(room[ok]))])

    def _neighbours(
        self, k: int, start: int, end: int, origin: NDArray[np.float64], reach: float
    ) -> tuple[NDArray[np.float64], ...]:
        """Placed points segment ``k`` could come near within ``reach`` of ``origin``.

        Returns their coordinates, the squared distance each needs from a point of ``k``,
        and their distance along the harness from ``start`` and from ``end``.
        """
        d, placed = self.design, self.placed
        r = float(d.radii[k])
        reach = reach + r + self.r_max + d.clearance
        rel = placed.xy - origin
        near = np.einsum("ij,ij->i", rel, rel) <= reach * reach
        geo = d.geodesic
        s_q, l_q = placed.s[near], placed.length[near]
        f_q, t_q = placed.first[near], placed.last[near]
        return (
            placed.xy[near],
            (r + placed.radius[near] + d.clearance) ** 2,
            np.minimum(geo[start, f_q] + s_q, geo[start, t_q] + l_q - s_q),
            np.minimum(geo[end, f_q] + s_q, geo[end, t_q] + l_q - s_q),
        )

    def _place(self, path: NDArray[np.float64], radius: float, first: int, last: int) -> None:
        self.placed = self.placed.add(path, radius, first, last)
        cells = np.round((path - self.region.origin) / _CELL * 16).astype(np.int32)
        thickness = max(1, round(2 * radius / _CELL))
        cv2.polylines(self.occupied, [cells], False, 255, thickness, cv2.LINE_8, 4)
        self.free = (
            cv2.distanceTransform(255 - self.occupied, cv2.DIST_L2, 5).astype(np.float32) * _CELL
        )

    def _march(
        self, k: int, start: int, end: int, origin: NDArray[np.float64], heading: float
    ) -> tuple[NDArray[np.float64], float] | None:
        """Walk segment ``k`` from node ``start``; None as soon as it breaks a clearance rule."""
        d, rng = self.design, self.rng
        length, r = float(d.lengths[k]), float(d.radii[k])
        n = max(2, math.ceil(length / _STEP))
        ds = length / n
        c, exempt = d.clearance, d.exempt
        straight = min(exempt / 2, length)
        # Random bends: a few sinusoids, |κ| ≤ bend_curvature_per_m.
        s_all = np.arange(n + 1) * ds
        waves = rng.uniform(0.15, 0.6, size=3)
        phases = rng.uniform(0, 2 * math.pi, size=3)
        weights = rng.uniform(-1, 1, size=3)
        bend = np.sin(2 * math.pi * s_all[:, None] / waves + phases) @ weights
        bend *= (
            self.knobs.bend_curvature_per_m
            * rng.uniform(0.3, 1.0)
            / max(np.abs(weights).sum(), 1e-9)
        )
        q_xy, q_min, from_start, from_end = self._neighbours(k, start, end, origin, length)
        path = np.empty((n + 1, 2))
        path[0] = origin
        self_gap = math.ceil(exempt / ds)
        self_min = (2 * r + c) ** 2
        theta, kappa = heading, 0.0
        rate = self.kappa_max / 0.03 * ds
        free, inside = self.free, self.region.inside
        warn = r + c + self.r_max + 2 * _CELL
        x, y = float(origin[0]), float(origin[1])
        for i in range(1, n + 1):
            s_prev = s_all[i - 1]
            if s_prev < straight:
                target = 0.0
            else:
                target = float(bend[i]) + self._steer(x, y, theta, r)
                target = max(-self.kappa_max, min(self.kappa_max, target))
            kappa += max(-rate, min(rate, target - kappa))
            mid = theta + 0.5 * kappa * ds
            x += ds * math.cos(mid)
            y += ds * math.sin(mid)
            theta += kappa * ds
            path[i] = (x, y)
            row, col = self._cell(x, y)
            if row < 0 or inside[row, col] < r:
                return None
            s_i = s_all[i]
            if free[row, col] < warn and len(q_xy):
                dx = q_xy[:, 0] - x
                dy = q_xy[:, 1] - y
                close = dx * dx + dy * dy < q_min
                if close.any():
                    along = np.minimum(s_i + from_start[close], length - s_i + from_end[close])
                    if (along >= exempt).any():
                        return None
            if i > self_gap:
                own = path[: i - self_gap]
                dx = own[:, 0] - x
                dy = own[:, 1] - y
                if (dx * dx + dy * dy < self_min).any():
                    return None
        return path, theta

    def _steer(self, x: float, y: float, theta: float, r: float) -> float:
        """Curvature that turns away from an obstacle ahead, toward the freer side."""
        ahead = self._room(x, y, theta, r)
        if ahead >= 0.6 * self.look:
            return 0.0
        left = self._room(x, y, theta + 0.6, r)
        right = self._room(x, y, theta - 0.6, r)
        urgency = min(1.0, max(0.3, 1.0 - ahead / (0.6 * self.look)))
        return urgency * self.kappa_max * (1.0 if left >= right else -1.0)

    def _room(self, x: float, y: float, theta: float, r: float) -> float:
        """Free room (m) at the look-ahead point in direction ``theta`` (one :meth:`_room_at`)."""
        row, col = self._cell(x + self.look * math.cos(theta), y + self.look * math.sin(theta))
        if row < 0:
            return -1.0
        return min(
            float(self.region.inside[row, col]) - r,
            float(self.free[row, col]) - r - self.design.clearance,
        )

    def _room_at(
        self, xs: NDArray[np.float64], ys: NDArray[np.float64], r: float, *, cables: bool = True
    ) -> NDArray[np.float64]:
        """Free room (m) at points: the smaller slack to frame and cables; −1 off the grid."""
        cols = np.floor((xs - self.region.origin[0]) / _CELL + 0.5).astype(np.int64)
        rows = np.floor((ys - self.region.origin[1]) / _CELL + 0.5).astype(np.int64)
        h, w = self.region.shape
        valid = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        rows, cols = np.where(valid, rows, 0), np.where(valid, cols, 0)
        room = self.region.inside[rows, cols].astype(np.float64) - r
        if cables:
            room = np.minimum(room, self.free[rows, cols] - r - self.design.clearance)
        return np.where(valid, room, -1.0)

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        col = math.floor((x - self.region.origin[0]) / _CELL + 0.5)
        row = math.floor((y - self.region.origin[1]) / _CELL + 0.5)
        if 0 <= row < self.region.shape[0] and 0 <= col < self.region.shape[1]:
            return row, col
        return -1, -1


def _angle_between(angles: NDArray[np.float64], other: float) -> NDArray[np.float64]:
    """Unsigned angle (0..π) between each of ``angles`` and ``other``."""
    return np.abs((angles - other + math.pi) % (2 * math.pi) - math.pi)


def _shift_partially(
    design: _Design,
    camera: _Camera,
    plane: _Plane,
    layout: _Layout,
    knobs: SynthKnobs,
    rng: np.random.Generator,
) -> _Layout:
    """Slide the layout along a random direction until the wanted share leaves the frame.

    The visible rest must stay one piece (a harness crossing the border twice would show as
    two), so directions are redrawn until it does.
    """
    lo, hi = knobs.partial_fraction
    reach = 4.0 * max(float(np.ptp(np.concatenate(layout.paths), axis=0).max()), 0.1)
    for _ in range(24):
        target = rng.uniform(lo, hi)
        angle = rng.uniform(0, 2 * math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])

        def outside(t: float, direction: NDArray[np.float64] = direction) -> float:
            return _outside_fraction(design, camera, plane, layout.shifted(t * direction))

        a, b = 0.0, None
        for t in np.linspace(0.0, reach, 81)[1:]:
            if outside(float(t)) >= target:
                b = float(t)
                break
            a = float(t)
        if b is None:
            continue
        for _ in range(24):
            mid = 0.5 * (a + b)
            if outside(mid) >= target:
                b = mid
            else:
                a = mid
        shifted = layout.shifted(b * direction)
        if lo <= outside(b) <= hi and _visible_pieces(design, camera, plane, shifted) == 1:
            return shifted
    raise SynthesisError(
        f"no shift of design {design.name!r} leaves {lo:.0%}–{hi:.0%} of it outside the frame "
        "in one visible piece",
        field="knobs.partial_fraction",
    )


def _centrelines_px(
    design: _Design, camera: _Camera, plane: _Plane, layout: _Layout
) -> list[NDArray[np.float64]]:
    """Each segment's centreline (at height r) projected to pixels, in layout order."""
    return [
        camera.project(plane.to_camera(path, float(design.radii[k])))
        for k, path in enumerate(layout.paths)
    ]


def _outside_fraction(design: _Design, camera: _Camera, plane: _Plane, layout: _Layout) -> float:
    total = 0.0
    out = 0.0
    for uv, path in zip(_centrelines_px(design, camera, plane, layout), layout.paths, strict=True):
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        inside = camera.in_frame(uv)
        mid_inside = inside[:-1] & inside[1:]
        total += float(steps.sum())
        out += float(steps[~mid_inside].sum())
    return out / total if total > 0 else 0.0


def _visible_pieces(design: _Design, camera: _Camera, plane: _Plane, layout: _Layout) -> int:
    """Connected pieces of the visible centrelines, on a raster of half the resolution."""
    scale = 2
    canvas = np.zeros((camera.height // scale, camera.width // scale), np.uint8)
    for uv in _centrelines_px(design, camera, plane, layout):
        pts = np.round(uv / scale * 16).astype(np.int32)
        cv2.polylines(canvas, [pts], False, 255, 1, cv2.LINE_8, 4)
    count, _ = cv2.connectedComponents(canvas, connectivity=8)
    return count - 1


# ---------------------------------------------------------------------------------------------
# rendering


@dataclass(slots=True)
class _Attachment:
    segment: int
    shape: str
    size: float
    centre_ab: NDArray[np.float64]
    height: float
    polygon_ab: NDArray[np.float64] | None  # box corners; None for a disc
    colour: tuple[int, int, int]


def _past_leaf_ends(
    layout: _Layout,
    centrelines: list[NDArray[np.float64]],
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    seg: NDArray[np.int32],
    reach: float,
) -> NDArray[np.bool_]:
    """Pixels of a leaf segment that lie beyond its leaf node, along its end direction."""
    out = np.zeros(len(rows), dtype=bool)
    # a path end is a leaf end where no other path ends (told from the geometry itself)
    tips = np.array([p[i] for p in layout.paths for i in (0, -1)])
    owner = np.repeat(np.arange(len(layout.paths)), 2)
    for k, uv in enumerate(centrelines):
        if len(uv) < 2:
            continue
        mine = seg == k + 1
        for end in (0, -1):
            here = layout.paths[k][end]
            near = np.linalg.norm(tips - here, axis=1) < 1e-4
            if (near & (owner != k)).any():
                continue  # a branch node (or an inliner): the cable goes on
            tip = uv[end]
            back = uv[min(len(uv) - 1, 3)] if end == 0 else uv[max(0, len(uv) - 4)]
            direction = tip - back
            norm = float(np.hypot(*direction))
            if norm == 0:
                continue
            direction /= norm
            dx, dy = cols - tip[0], rows - tip[1]
            along = dx * direction[0] + dy * direction[1]
            # only the cap itself: the half-plane beyond the tip, near the tip (a bent
            # cable may come back past the same line further along)
            out |= mine & (along > 0) & (dx * dx + dy * dy <= reach * reach)
    return out


def _render(
    design: _Design,
    spec: HarnessTopology,
    camera: _Camera,
    plane: _Plane,
    layout: _Layout,
    knobs: SynthKnobs,
    rng: np.random.Generator,
    seed: int,
) -> StereoSample:
    h, w = camera.height, camera.width
    # Per-pixel geometry of the bare surface: ray · m and the plane's depth.
    u = (np.arange(w, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fx)
    m = plane.m.astype(np.float32)
    denom = m[0] * u[None, :] + m[1] * v[:, None] + m[2]
    offset = np.float32(plane.offset)
    z_plane = offset / denom

    gain = _lighting(camera, knobs, rng)
    surface, surface_palette = _surface(camera, plane, knobs, rng, gain)

    # Strategy: rasterize every centreline with its label; one distance transform then gives
    # for each pixel the nearest centreline pixel (→ its segment) and the distance to it.
    centrelines = _centrelines_px(design, camera, plane, layout)
    labels_cl = np.zeros((h, w), np.uint16)
    for k, uv in enumerate(centrelines):
        pts = np.round(uv * 16).astype(np.int32)
        cv2.polylines(labels_cl, [pts], False, k + 1, 1, cv2.LINE_8, 4)
    features = labels_cl > 0
    dist, nearest = cv2.distanceTransformWithLabels(
        np.where(features, 0, 255).astype(np.uint8),
        cv2.DIST_L2,
        5,
        labelType=cv2.DIST_LABEL_PIXEL,
    )
    lut = np.zeros(int(nearest.max()) + 1, np.int32)
    lut[nearest[features]] = labels_cl[features]
    radius_px_max = float(design.radii.max()) * camera.fx / float(z_plane.min())
    band = dist <= radius_px_max + 4.0 * knobs.mask_jitter_px + 2.0
    rows, cols = np.nonzero(band)
    seg = lut[nearest[rows, cols]]  # 1..k
    # A cable ends at its leaf node, cut flat: the design length is to the end of the cable,
    # so the tube must not run on past the node as a rounded cap.
    beyond = _past_leaf_ends(
        layout, centrelines, rows, cols, seg, radius_px_max + 4.0 * knobs.mask_jitter_px + 2.0
    )
    rows, cols, seg = rows[~beyond], cols[~beyond], seg[~beyond]
    radii = np.concatenate([[0.0], design.radii]).astype(np.float32)
    r_m = radii[seg]
    r_px = r_m * np.float32(camera.fx) / z_plane[rows, cols]
    dd = dist[rows, cols]
    # The silhouette wobbles by up to mask_jitter_px (never thinner than 60 % of the tube),
    # independently in the image and in the disparity (the matcher's edge fattening).
    jitter = knobs.mask_jitter_px
    limit = np.minimum(np.float32(jitter), 0.4 * r_px)
    edge_image = r_px + np.clip(
        _smooth_noise((h, w), 0.6 * jitter, 8.0, rng)[rows, cols], -limit, limit
    )
    edge_depth = r_px + np.clip(
        _smooth_noise((h, w), 0.6 * jitter, 8.0, rng)[rows, cols], -limit, limit
    )
    cover = edge_image - dd
    alpha = np.clip(cover + 0.5, 0.0, 1.0)
    on_cable = cover >= 0
    q = np.clip(dd / np.maximum(edge_image, 1e-3), 0.0, 1.0)
    nz = np.sqrt(1.0 - q * q)

    colours = _cable_colours(design, surface_palette, rng)
    # Lambert shading across the tube, a narrow highlight along its top, a little grain.
    shade = (0.45 + 0.55 * nz) * (1.0 + 0.04 * rng.standard_normal(len(rows), np.float32))
    cable = colours[seg] * shade[:, None] + (_HIGHLIGHT * nz**16)[:, None]
    cable *= gain[rows, cols][:, None]
    image_f = surface.copy()
    image_f[rows, cols] = image_f[rows, cols] * (1 - alpha[:, None]) + cable * alpha[:, None]

    labels = np.zeros((h, w), np.int32)
    labels[rows[on_cable], cols[on_cable]] = seg[on_cable]

    # Heights above the surface seen by the stereo matcher: the tube's top, r + √(r² − x²).
    height = np.zeros((h, w), np.float32)
    depth_cover = edge_depth - dd >= 0
    lateral = np.clip(dd / np.maximum(r_px, 1e-3), 0.0, 1.0)
    top = np.where(dd <= r_px, r_m * (1.0 + np.sqrt(1.0 - lateral * lateral)), r_m)
    height[rows[depth_cover], cols[depth_cover]] = top[depth_cover]

    attachments = _attachments(design, camera, plane, layout, knobs, rng, surface_palette)
    att_mask = np.zeros((h, w), np.uint8)
    for i, att in enumerate(attachments):
        _draw_attachment(att_mask, att, i + 1, camera, plane)
    if attachments:
        ar, ac = np.nonzero(att_mask)
        which = att_mask[ar, ac].astype(np.int64) - 1
        colour = np.array([a.colour for a in attachments], np.float32)[which]
        colour *= (0.92 + 0.05 * rng.standard_normal(len(ar), np.float32))[:, None]
        image_f[ar, ac] = colour * gain[ar, ac][:, None]
        labels[ar, ac] = ATTACHMENT_LABEL
        height[ar, ac] = np.array([a.height for a in attachments], np.float32)[which]

    noise = np.float32(knobs.sensor_noise)
    image = _to_uint8(image_f + noise * rng.standard_normal(image_f.shape, np.float32))
    background = _to_uint8(surface + noise * rng.standard_normal(surface.shape, np.float32))

    z = (offset - height) / denom
    disparity = np.float32(camera.fx * camera.baseline) / z
    disparity += np.float32(knobs.disparity_noise_px) * rng.standard_normal((h, w), np.float32)
    harness = labels > 0
    invalid = _blobs(harness, knobs.invalid_fraction, (1.5, 5.0), rng)
    bare = ~harness & (height == 0)
    invalid |= _blobs(bare, knobs.surface_invalid_fraction, (3.0, 12.0), rng)
    disparity[invalid] = np.nan

    truth = _truth(design, spec, camera, plane, layout, attachments, knobs, seed)
    return StereoSample(
        image=image,
        disparity=disparity.astype(np.float32),
        calibration=camera.calibration(),
        background=background,
        mask=None,
        truth=truth,
        segments=labels,
    )


def _surface(
    camera: _Camera,
    plane: _Plane,
    knobs: SynthKnobs,
    rng: np.random.Generator,
    gain: NDArray[np.float32],
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The lit, textured, empty work surface (float BGR) and its mean colour."""
    h, w = camera.height, camera.width
    base = np.array(_SURFACES[rng.integers(len(_SURFACES))], np.float32)
    base *= np.float32(rng.uniform(0.9, 1.08))
    texture = (
        1.0
        + _smooth_noise((h, w), 0.035, 120.0, rng)
        + _smooth_noise((h, w), 0.02, 12.0, rng)
        + 0.015 * rng.standard_normal((h, w), np.float32)
    )
    marks = np.ones((h, w), np.float32)
    if rng.random() < 0.5:  # a cutting mat: a 50 mm grid drawn on the surface
        _draw_grid(marks, camera, plane, rng)
    for _ in range(knobs.clutter):
        centre = (int(rng.integers(w)), int(rng.integers(h)))
        axes = (int(rng.integers(4, 40)), int(rng.integers(2, 14)))
        tone = float(rng.uniform(0.85, 1.1))
        cv2.ellipse(marks, centre, axes, float(rng.uniform(0, 180)), 0, 360, tone, -1, cv2.LINE_AA)
    surface = base[None, None, :] * (texture * marks * gain)[..., None]
    return surface.astype(np.float32), base


def _lighting(camera: _Camera, knobs: SynthKnobs, rng: np.random.Generator) -> NDArray[np.float32]:
    """Gain 1 ± ``lighting``: a linear gradient across the frame in a random direction."""
    angle = float(rng.uniform(0, 2 * math.pi))
    h, w = camera.height, camera.width
    x = np.linspace(-1, 1, w, dtype=np.float32)[None, :]
    y = np.linspace(-1, 1, h, dtype=np.float32)[:, None] * np.float32(h / w)
    ramp = np.float32(math.cos(angle)) * x + np.float32(math.sin(angle)) * y
    ramp /= np.abs(ramp).max()
    return (1.0 + np.float32(knobs.lighting) * ramp).astype(np.float32)


def _smooth_noise(
    shape: tuple[int, int], sigma: float, scale: float, rng: np.random.Generator
) -> NDArray[np.float32]:
    """Gaussian noise of standard deviation ``sigma`` correlated over about ``scale`` pixels."""
    h, w = shape
    coarse = rng.standard_normal(
        (max(2, math.ceil(h / scale) + 1), max(2, math.ceil(w / scale) + 1)), np.float32
    )
    fine = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    spread = float(fine.std())
    return (fine * np.float32(sigma / spread if spread > 0 else 0.0)).astype(np.float32)


def _draw_grid(
    marks: NDArray[np.float32], camera: _Camera, plane: _Plane, rng: np.random.Generator
) -> None:
    """Faint lines every 50 mm on the surface, seen in perspective."""
    tone = float(rng.uniform(0.9, 0.95))
    corners = np.array(
        [
            [0, 0],
            [camera.width - 1, 0],
            [0, camera.height - 1],
            [camera.width - 1, camera.height - 1],
        ],
        np.float64,
    )
    ab = plane.from_rays(camera.rays(corners))
    lo, hi = ab.min(axis=0) - 0.05, ab.max(axis=0) + 0.05
    spacing = 0.05
    phase = rng.uniform(0, spacing, size=2)
    for axis in (0, 1):
        other = 1 - axis
        for value in np.arange(lo[axis] + phase[axis], hi[axis], spacing):
            ends = np.zeros((2, 2))
            ends[:, axis] = value
            ends[:, other] = (lo[other], hi[other])
            uv = camera.project(plane.to_camera(ends))
            p0, p1 = (tuple(round(c * 16) for c in point) for point in uv)
            cv2.line(marks, p0, p1, tone, 1, cv2.LINE_AA, 4)


def _lab(bgr: NDArray[np.float32]) -> NDArray[np.float32]:
    """CIELAB (L* 0–100, a*, b* centred) of BGR colours (N, 3) in 0–255."""
    pixels = np.clip(bgr, 0, 255).astype(np.uint8).reshape(-1, 1, 3)
    lab = cv2.cvtColor(pixels, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32)
    return lab * np.array([100 / 255, 1, 1], np.float32) - np.array([0, 128, 128], np.float32)


def _cable_colours(
    design: _Design, surface: NDArray[np.float32], rng: np.random.Generator
) -> NDArray[np.float32]:
    """(S + 1, 3) BGR per label: the design's colour where named, else a random one.

    Random colours differ from the surface by ΔE*ab ≥ 35 from the shaded edge to the
    highlight, so background subtraction (ΔE 25) can see every cable.
    """
    names = list(_CABLE_COLOURS)
    table = np.array([_CABLE_COLOURS[n] for n in names], np.float32)
    ground = _lab(surface[None, :])
    delta = np.minimum(
        np.linalg.norm(_lab(table * 0.45) - ground, axis=1),
        np.linalg.norm(_lab(table * 1.05 + _HIGHLIGHT) - ground, axis=1),
    )
    allowed = [n for n, dist in zip(names, delta, strict=True) if dist >= 35] or ["black"]
    shared = allowed[int(rng.integers(len(allowed)))] if rng.random() < 0.5 else None
    out = np.zeros((len(design.segment_ids) + 1, 3), np.float32)
    for k, colour in enumerate(design.colours):
        name = _colour_name(colour)
        if name is None:
            name = shared or allowed[int(rng.integers(len(allowed)))]
        out[k + 1] = np.array(_CABLE_COLOURS[name], np.float32) * np.float32(
            rng.uniform(0.92, 1.05)
        )
    return out


def _colour_name(colour: str | None) -> str | None:
    """A design colour ('black', 'BK', German 'sw', …) as one of the palette's names."""
    if not colour:
        return None
    key = colour.strip().lower()
    return _COLOUR_NAMES.get(key) or _COLOUR_NAMES.get(key.split("/")[0].strip())


def _attachments(
    design: _Design,
    camera: _Camera,
    plane: _Plane,
    layout: _Layout,
    knobs: SynthKnobs,
    rng: np.random.Generator,
    surface: NDArray[np.float32],
) -> list[_Attachment]:
    """Connectors and clips glued to a cable's side, in view and clear of the other cables."""
    if knobs.attachments == 0:
        return []
    lengths, candidates = [], []
    for k, path in enumerate(layout.paths):
        r = float(design.radii[k])
        uv = camera.project(plane.to_camera(path, r))
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        keep = camera.in_frame(uv, margin=knobs.margin_px + 20) & (s > 0.02) & (s < s[-1] - 0.02)
        idx = np.nonzero(keep)[0]
        idx = idx[(idx > 0) & (idx < len(path) - 1)]
        candidates.append(idx)
        lengths.append(float(len(idx)))
    weights = np.asarray(lengths)
    if weights.sum() == 0:
        return []
    weights /= weights.sum()
    everything = np.concatenate(layout.paths)
    owner = np.concatenate([np.full(len(p), k) for k, p in enumerate(layout.paths)])
    radius_of = design.radii[owner]
    surface_lab = _lab(surface[None, :])
    colours = [
        c
        for c in _ATTACHMENT_COLOURS
        if np.linalg.norm(_lab(np.array([c], np.float32)) - surface_lab) >= 30
    ] or [(60, 60, 60)]
    out: list[_Attachment] = []
    lo, hi = knobs.attachment_size_m
    for _ in range(knobs.attachments):
        for _ in range(40):
            k = int(rng.choice(len(weights), p=weights))
            i = int(rng.choice(candidates[k]))
            path = layout.paths[k]
            r = float(design.radii[k])
            tangent = path[i + 1] - path[i - 1]
            tangent /= np.linalg.norm(tangent)
            side = np.array([-tangent[1], tangent[0]]) * (1.0 if rng.random() < 0.5 else -1.0)
            size = float(rng.uniform(lo, hi))
            centre = path[i] + side * (0.5 * r + 0.5 * size)
            # Clear of the other cables and of the other attachments.
            others = owner != k
            gap = np.linalg.norm(everything[others] - centre, axis=1) - radius_of[others]
            if gap.size and gap.min() < size + 0.006:
                continue
            if any(np.linalg.norm(a.centre_ab - centre) < a.size + size for a in out):
                continue
            shape = "box" if rng.random() < 0.6 else "disc"
            polygon = None
            if shape == "box":
                depth = size / 2
                width = size * float(rng.uniform(0.6, 1.2)) / 2
                polygon = np.array(
                    [
                        centre + sx * depth * side + sy * width * tangent
                        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
                    ]
                )
            out.append(
                _Attachment(
                    segment=k,
                    shape=shape,
                    size=size,
                    centre_ab=centre,
                    height=size * float(rng.uniform(0.5, 0.9)),
                    polygon_ab=polygon,
                    colour=colours[int(rng.integers(len(colours)))],
                )
            )
            break
    return out


def _draw_attachment(
    canvas: NDArray[np.uint8], att: _Attachment, value: int, camera: _Camera, plane: _Plane
) -> None:
    if att.polygon_ab is not None:
        uv = camera.project(plane.to_camera(att.polygon_ab, att.height))
        cv2.fillConvexPoly(canvas, np.round(uv * 16).astype(np.int32), value, cv2.LINE_8, 4)
        return
    centre = plane.to_camera(att.centre_ab[None, :], att.height)
    uv = camera.project(centre)[0]
    radius = 0.5 * att.size * camera.fx / float(centre[0, 2])
    cv2.circle(
        canvas,
        (round(uv[0] * 16), round(uv[1] * 16)),
        round(radius * 16),
        value,
        -1,
        cv2.LINE_8,
        4,
    )


def _blobs(
    where: NDArray[np.bool_],
    fraction: float,
    radius: tuple[float, float],
    rng: np.random.Generator,
) -> NDArray[np.bool_]:
    """Discs centred on ``where`` until they cover ``fraction`` of its pixels (±a small disc).

    Batches of discs approach the goal while much is missing; near it, single discs no larger
    than what is missing finish the job, so small harnesses get their share too.
    """
    out = np.zeros(where.shape, np.uint8)
    goal = fraction * int(where.sum())
    rows, cols = np.nonzero(where)
    mean_area = math.pi * ((radius[0] + radius[1]) / 2) ** 2
    covered = 0
    for _ in range(256):
        missing = goal - covered
        if missing < 3:  # a disc of radius 1 covers 5 pixels
            break
        if missing > 4 * mean_area:
            batch = int(0.5 * missing / mean_area)  # discs overlap: approach the goal
            sizes = rng.uniform(*radius, size=batch)
        else:
            sizes = np.array([min(rng.uniform(*radius), max(1.0, math.sqrt(missing / math.pi)))])
        for j, rad in zip(rng.integers(len(rows), size=len(sizes)), sizes, strict=True):
            centre = (int(cols[j]) * 16, int(rows[j]) * 16)
            cv2.circle(out, centre, int(rad * 16), 1, -1, cv2.LINE_8, 4)
        covered = int(np.count_nonzero((out > 0) & where))
    return out > 0


def _to_uint8(values: NDArray[np.float32]) -> NDArray[np.uint8]:
    return np.clip(np.rint(values), 0, 255).astype(np.uint8)


def _truth(
    design: _Design,
    spec: HarnessTopology,
    camera: _Camera,
    plane: _Plane,
    layout: _Layout,
    attachments: list[_Attachment],
    knobs: SynthKnobs,
    seed: int,
) -> SampleTruth:
    segments = []
    for k, path in enumerate(layout.paths):
        r = float(design.radii[k])
        xyz = plane.to_camera(path, r)
        length = float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())
        inside = camera.in_frame(camera.project(xyz))
        steps = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
        seen = float(steps[inside[:-1] & inside[1:]].sum()) / length
        seen = min(1.0, max(0.0, seen))
        segments.append(
            TruthSegment(
                id=design.segment_ids[k],
                label=k + 1,
                length_m=length,
                visible_fraction=seen,
                truncated=bool(not inside.all()),
            )
        )
    nodes = []
    for i, node_id in enumerate(design.node_ids):
        r = float(design.radii[list(design.incident[i])].max())
        xyz = plane.to_camera(layout.nodes[i][None, :], r)
        uv = camera.project(xyz)
        pixel = (float(uv[0, 0]), float(uv[0, 1])) if camera.in_frame(uv)[0] else None
        nodes.append(TruthNode(id=node_id, position_m=_vec3(xyz[0]), pixel=pixel))
    atts = []
    for att in attachments:
        xyz = plane.to_camera(att.centre_ab[None, :], att.height)
        uv = camera.project(xyz)[0]
        atts.append(
            TruthAttachment(
                segment=design.segment_ids[att.segment],
                shape="box" if att.shape == "box" else "disc",
                size_m=att.size,
                position_m=_vec3(xyz[0]),
                pixel=(float(uv[0]), float(uv[1])),
            )
        )
    surface = TruthSurface(
        point_m=_vec3(plane.origin),
        normal=_vec3(-plane.m),
        tilt_deg=plane.tilt_deg,
    )
    return SampleTruth(
        topology=spec,
        seed=seed,
        knobs=knobs.to_json(),
        surface=surface,
        segments=segments,
        nodes=nodes,
        attachments=atts,
    )


def _vec3(values: NDArray[np.float64]) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))
