"""Where the design lies: a surface drawn at a distance, a layout grown on it, maybe shifted.

Steps 1, 3 and 4 of :mod:`perception.synthetic`. The surface is a plane at distance ``Z0``
along the optical axis, tilted up to ``max_tilt_deg``; the distance is drawn from
``distance_m``, no nearer than the design's footprint needs (a random layout packs its
footprint into about a fifth of the area it spreads over). Layouts are grown on it
(:mod:`perception.synthetic.grow`) until one keeps every clearance rule: four tries per
surface, then the surface is moved 8 % further away; a design that does not fit even at the
largest distance is a :class:`~perception.synthetic.design.SynthesisError` that says how large
the field of view is there. With ``partial=True`` the fitted layout is then shifted along a
random direction until a fraction in ``partial_fraction`` of the harness length is outside the
frame, the visible rest in one piece.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.synthetic.cross import add_crossings
from perception.synthetic.design import Design, SynthesisError, SynthKnobs
from perception.synthetic.grow import Layout, frame_region, grow_layout
from perception.synthetic.scene import Scene
from perception.synthetic.station import Camera, Plane

__all__ = ["lay_out"]


def lay_out(design: Design, knobs: SynthKnobs, rng: np.random.Generator) -> Scene:
    """The scene of one sample: the design laid out on a surface in view (module notes).

    Parameters
    ----------
    design : Design
    knobs : SynthKnobs
        The camera, the distance and tilt ranges, the margin and ``partial``.
    rng : numpy.random.Generator
        Draws the distance, the surfaces, the layouts and the partial shift, in that order.

    Returns
    -------
    Scene

    Raises
    ------
    SynthesisError
        The design does not fit the field of view at the largest distance, or no shift leaves
        the wanted share outside the frame in one visible piece.
    """
    camera = Camera.from_knobs(knobs)
    plane, layout = _fit_layout(design, camera, knobs, rng)
    scene = Scene(design, camera, plane, layout)
    if knobs.crossings or knobs.tees:
        scene = _cross(scene, knobs, rng)
    return _shift_partially(scene, knobs, rng) if knobs.partial else scene


def _cross(scene: Scene, knobs: SynthKnobs, rng: np.random.Generator) -> Scene:
    """The scene with ``knobs.crossings`` crossings; other layouts drawn while one has no room."""
    for _ in range(12):
        crossed = add_crossings(scene, knobs, rng)
        if crossed is not None:
            return crossed
        plane, layout = _fit_layout(scene.design, scene.camera, knobs, rng)
        scene = Scene(scene.design, scene.camera, plane, layout)
    raise SynthesisError(
        f"no layout of design {scene.design.name!r} with {knobs.crossings} clean crossing(s) "
        f"and {knobs.tees} T(s) found in 12 layouts (a leaf long enough to lie across "
        "another cable is needed)",
        field="knobs.tees" if knobs.tees and not knobs.crossings else "knobs.crossings",
    )


def _fit_layout(
    design: Design, camera: Camera, knobs: SynthKnobs, rng: np.random.Generator
) -> tuple[Plane, Layout]:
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
        plane = Plane.sample(distance, knobs.max_tilt_deg, rng)
        region = frame_region(camera, plane, knobs)
        for _ in range(4):
            tries += 1
            layout = grow_layout(design, region, knobs, rng)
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


def _fov_text(camera: Camera, knobs: SynthKnobs, distance: float) -> str:
    """The field of view at ``distance``, less the margin: ``"0.95×0.80 m"``."""
    w = (camera.width - 2 * knobs.margin_px) * distance / camera.fx
    h = (camera.height - 2 * knobs.margin_px) * distance / camera.fx
    return f"{w:.2f}×{h:.2f} m"


def _shift_partially(scene: Scene, knobs: SynthKnobs, rng: np.random.Generator) -> Scene:
    """Slide the layout along a random direction until the wanted share leaves the frame.

    The visible rest must stay one piece (a harness crossing the border twice would show as
    two), so directions are redrawn until it does.
    """
    design, layout = scene.design, scene.layout
    lo, hi = knobs.partial_fraction
    reach = 4.0 * max(float(np.ptp(np.concatenate(layout.paths), axis=0).max()), 0.1)
    for _ in range(24):
        target = rng.uniform(lo, hi)
        angle = rng.uniform(0, 2 * math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])

        def outside(t: float, direction: NDArray[np.float64] = direction) -> float:
            return _outside_fraction(replace(scene, layout=layout.shifted(t * direction)))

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
        shifted = replace(scene, layout=layout.shifted(b * direction))
        if lo <= outside(b) <= hi and _visible_pieces(shifted) == 1:
            return shifted
    raise SynthesisError(
        f"no shift of design {design.name!r} leaves {lo:.0%}–{hi:.0%} of it outside the frame "
        "in one visible piece",
        field="knobs.partial_fraction",
    )


def _outside_fraction(scene: Scene) -> float:
    """Share of the harness length whose steps are not wholly inside the frame."""
    total = 0.0
    out = 0.0
    for uv, path in zip(scene.centrelines_px(), scene.layout.paths, strict=True):
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        inside = scene.camera.in_frame(uv)
        mid_inside = inside[:-1] & inside[1:]
        total += float(steps.sum())
        out += float(steps[~mid_inside].sum())
    return out / total if total > 0 else 0.0


def _visible_pieces(scene: Scene) -> int:
    """Connected pieces of the visible centrelines, on a raster of half the resolution."""
    scale = 2
    canvas = np.zeros((scene.camera.height // scale, scene.camera.width // scale), np.uint8)
    for uv in scene.centrelines_px():
        pts = np.round(uv / scale * 16).astype(np.int32)
        cv2.polylines(canvas, [pts], False, 255, 1, cv2.LINE_8, 4)
    count, _ = cv2.connectedComponents(canvas, connectivity=8)
    return count - 1
