"""The renderer: a scene → the image, the background, the disparity and the label map.

Step 5 of :mod:`perception.synthetic`. Centrelines are projected and rasterized; one distance
transform gives, per pixel, the nearest centreline and the distance to it, so the tube (radius
r·fx/Z px) is drawn with anti-aliased, jittered edges and shaded by its surface normal. The
silhouette wobbles independently in the image and in the disparity (a stereo matcher fattens
edges its own way), and a cable ends flat at its leaf node: the design length is to the end of
the cable. Disparity is ``fx·B/Z`` everywhere, with the tube's top surface on the harness,
Gaussian noise and invalid blobs (on the harness, and on textureless spots of the surface).
Attachments (boxes or discs glued to a cable's side, in view and clear of the other cables) are
drawn after the cables, labelled :data:`schemas.sample.ATTACHMENT_LABEL`. The work surface is lit
by a linear gradient, textured, and may carry a cutting mat's grid and a few marks, in the image
and the background alike; sensor noise differs between them.

The table's knobs (issue 16), each off by default and drawing nothing then: where a cable lies
across another (``crossings``), its raised stretch is drawn over the lower one, labelled as the
upper cable, its height including the lift; ``connectors`` puts a housing (a block wider and
taller than the cable) over the last 12–25 mm of a share of the leaves, labelled as its leaf;
``mono_colour`` tapes every cable the same near-black; ``edge_dropout`` makes blobs of invalid
disparity along the silhouette's edge (±2 px); ``shadows`` darkens the table beside the cables,
in the image only.

The random draws come in a fixed order (lighting, surface, the two silhouettes, cable colours,
grain, attachments, housings, sensor noise of image and background, disparity noise, invalid
blobs, edge dropouts, shadows): changing it changes every sample of a seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.synthetic.design import STEP_M, Design, SynthKnobs
from perception.synthetic.grow import Layout
from perception.synthetic.palette import ATTACHMENT_COLOURS, HIGHLIGHT, SURFACES, cable_colours, lab
from perception.synthetic.scene import Scene
from perception.synthetic.station import Camera, Plane
from schemas.sample import ATTACHMENT_LABEL

__all__ = ["Attachment", "Rendering", "render"]


@dataclass(slots=True)
class Attachment:
    """A connector or clip glued to a cable's side, in plane coordinates (metres)."""

    segment: int  # index of the segment it is glued to
    shape: str
    size: float
    centre_ab: NDArray[np.float64]
    height: float
    polygon_ab: NDArray[np.float64] | None  # box corners; None for a disc
    colour: tuple[int, int, int]


@dataclass(frozen=True, slots=True)
class Rendering:
    """What the renderer drew: a sample's arrays and the attachments it placed.

    Attributes
    ----------
    image : (H, W, 3) ndarray of uint8
        BGR, with sensor noise.
    background : (H, W, 3) ndarray of uint8
        The same surface without the harness (BGR), with its own sensor noise.
    disparity : (H, W) ndarray of float32
        Pixels; NaN in the invalid blobs.
    segments : (H, W) ndarray of int32
        0 off the harness, ``k + 1`` on segment ``k``, ``ATTACHMENT_LABEL`` on attachments.
    attachments : list of Attachment
    """

    image: NDArray[np.uint8]
    background: NDArray[np.uint8]
    disparity: NDArray[np.float32]
    segments: NDArray[np.int32]
    attachments: list[Attachment]


@dataclass(frozen=True, slots=True)
class _Tube:
    """The pixels near a cable: where each lies, which segment it shows, how far off its axis."""

    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    seg: NDArray[np.int32]  # 1..S, the nearest centreline's label
    r_m: NDArray[np.float32]  # the segment's radius (m)
    r_px: NDArray[np.float32]  # the same in pixels at the surface's depth there
    dd: NDArray[np.float32]  # distance to the nearest centreline pixel (px)
    lift: NDArray[np.float32] | None = None  # how far that centreline is off the table (m)


def render(scene: Scene, knobs: SynthKnobs, rng: np.random.Generator) -> Rendering:
    """Draw a scene as a stereo camera sees it (see the module notes).

    Parameters
    ----------
    scene : Scene
        The design laid out on the surface (:func:`perception.synthetic.layout.lay_out`).
    knobs : SynthKnobs
        Noise, jitter, lighting, attachments and clutter.
    rng : numpy.random.Generator
        Every random draw, in the order the module notes give.

    Returns
    -------
    Rendering
    """
    camera = scene.camera
    h, w = camera.height, camera.width
    denom, offset = _surface_depth(camera, scene.plane)
    z_plane = offset / denom

    gain = _lighting(camera, knobs, rng)
    surface, surface_palette = _surface(camera, scene.plane, knobs, rng, gain)
    tube, over = _tube(scene, knobs, z_plane)
    tubes = [tube] if over is None else [tube, over]
    edges = _silhouettes(tubes, knobs, (h, w), rng)
    colours = cable_colours(scene.design, surface_palette, rng, mono=knobs.mono_colour)
    image_f = surface.copy()
    labels = np.zeros((h, w), np.int32)
    height = np.zeros((h, w), np.float32)
    # Lower cables first, then what lies across them: the upper cable is drawn on top, its
    # label wins and its height (the lift included) is what the stereo matcher sees there.
    for part, (edge_image, edge_depth) in zip(tubes, edges, strict=True):
        _draw_cables(part, edge_image, colours, image_f, labels, gain, rng)
        _heights(part, edge_depth, height)

    attachments = _attachments(scene, knobs, rng, surface_palette)
    _draw_attachments(scene, attachments, image_f, labels, height, gain, rng)
    if knobs.connectors > 0:
        housings = _housings(scene, knobs, rng, surface_palette)
        _draw_housings(scene, housings, image_f, labels, height, gain, rng)

    noise = np.float32(knobs.sensor_noise)
    image_noise = noise * rng.standard_normal(image_f.shape, np.float32)
    background = _to_uint8(surface + noise * rng.standard_normal(surface.shape, np.float32))
    disparity = _disparity(camera, denom, offset, height, labels, knobs, rng)
    # Drawn last, so a sample with shadows is its seed's sample without them, darker beside
    # the cables in the image and the same everywhere else (and in every other array).
    if knobs.shadows > 0:
        _cast_shadows(scene, labels, height, image_f, knobs.shadows, rng)
    image = _to_uint8(image_f + image_noise)
    return Rendering(
        image=image,
        background=background,
        disparity=disparity.astype(np.float32),
        segments=labels,
        attachments=attachments,
    )


def _surface_depth(camera: Camera, plane: Plane) -> tuple[NDArray[np.float32], np.float32]:
    """Per-pixel geometry of the bare surface: ``ray · m`` (H, W) and the plane's offset.

    A point ``height`` metres above the surface seen at a pixel has depth
    ``z = (offset − height) / (ray · m)`` (float32, as the disparity is computed).
    """
    w, h = camera.width, camera.height
    u = (np.arange(w, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fx)
    m = plane.m.astype(np.float32)
    denom = m[0] * u[None, :] + m[1] * v[:, None] + m[2]
    return denom, np.float32(plane.offset)


def _tube(
    scene: Scene, knobs: SynthKnobs, z_plane: NDArray[np.float32]
) -> tuple[_Tube, _Tube | None]:
    """The pixels within reach of a centreline, each with its segment and distance to it.

    Strategy: rasterize every centreline with its label; one distance transform then gives
    for each pixel the nearest centreline pixel (→ its segment) and the distance to it. The
    band kept is the widest tube plus its jitter; pixels past a leaf end are dropped.

    Where a cable lies across another (``layout.lifts``), its raised stretch is left out of
    that raster and made a second tube of its own (with the lift of its nearest centreline
    point), drawn over the first: nearest-centreline labelling alone would split the X between
    the two cables instead of showing the upper one whole on top of the lower one.

    Returns
    -------
    (_Tube, _Tube or None)
        The cables on the table, and the raised stretches (None without crossings).
    """
    camera, design, layout = scene.camera, scene.design, scene.layout
    h, w = camera.height, camera.width
    centrelines = scene.centrelines_px()
    radius_px_max = float(design.radii.max()) * camera.fx / float(z_plane.min())
    reach = radius_px_max + 4.0 * knobs.mask_jitter_px + 2.0
    labels_cl = np.zeros((h, w), np.uint16)
    raised: list[tuple[int, NDArray[np.float64], NDArray[np.float64]]] = []
    for k, uv in enumerate(centrelines):
        lift = layout.lifts.get(k)
        if lift is None or not (lift > 0).any():
            _polyline(labels_cl, uv, k + 1)
            continue
        up = np.nonzero(lift > 0)[0]
        lo, hi = max(0, int(up[0]) - 1), min(len(uv) - 1, int(up[-1]) + 1)
        _polyline(labels_cl, uv[: lo + 1], k + 1)
        _polyline(labels_cl, uv[hi:], k + 1)
        raised.append((k, uv[lo : hi + 1], lift[lo : hi + 1]))
    rows, cols, seg, dist = _nearest(labels_cl, reach)
    # A cable ends at its leaf node, cut flat: the design length is to the end of the cable,
    # so the tube must not run on past the node as a rounded cap.
    beyond = _past_leaf_ends(layout, centrelines, rows, cols, seg, reach)
    base = _as_tube(
        rows[~beyond], cols[~beyond], seg[~beyond], dist[~beyond], design, camera, z_plane
    )
    if not raised:
        return base, None
    # The raised stretches: each step of their centrelines its own code, so the nearest
    # centreline pixel tells the segment and the lift there.
    codes = np.zeros((h, w), np.uint16)
    code_seg, code_lift = [0], [0.0]
    for k, uv, lift in raised:
        for i in range(len(uv) - 1):
            code_seg.append(k + 1)
            code_lift.append(0.5 * float(lift[i] + lift[i + 1]))
            _polyline(codes, uv[i : i + 2], len(code_seg) - 1)
    rows, cols, code, dist = _nearest(codes, reach)
    over = _as_tube(rows, cols, np.asarray(code_seg, np.int32)[code], dist, design, camera, z_plane)
    lifts = np.asarray(code_lift, np.float32)[code]
    return base, replace(over, lift=lifts)


def _polyline(canvas: NDArray[np.uint16], uv: NDArray[np.float64], value: int) -> None:
    """Draw a centreline (1/16 px precision) with ``value``, in place."""
    pts = np.round(uv * 16).astype(np.int32)
    cv2.polylines(canvas, [pts], False, value, 1, cv2.LINE_8, 4)


def _nearest(
    labels_cl: NDArray[np.uint16], reach: float
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.int32], NDArray[np.float32]]:
    """The pixels within ``reach`` of a drawn centreline: rows, cols, its value, the distance."""
    features = labels_cl > 0
    dist, nearest = cv2.distanceTransformWithLabels(
        np.where(features, 0, 255).astype(np.uint8),
        cv2.DIST_L2,
        5,
        labelType=cv2.DIST_LABEL_PIXEL,
    )
    near = np.asarray(nearest, np.int64)
    lut = np.zeros(int(near.max()) + 1, np.int32)
    lut[near[features]] = labels_cl[features]
    band = dist <= reach
    rows, cols = np.nonzero(band)
    return rows, cols, lut[near[rows, cols]], np.asarray(dist[rows, cols], np.float32)


def _as_tube(
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    seg: NDArray[np.int32],
    dist: NDArray[np.float32],
    design: Design,
    camera: Camera,
    z_plane: NDArray[np.float32],
) -> _Tube:
    """Pixels near centrelines with their segment's radius in metres and in pixels."""
    radii = np.concatenate([[0.0], design.radii]).astype(np.float32)
    r_m = radii[seg]
    r_px = r_m * np.float32(camera.fx) / z_plane[rows, cols]
    return _Tube(rows=rows, cols=cols, seg=seg, r_m=r_m, r_px=r_px, dd=dist)


def _silhouettes(
    tubes: list[_Tube], knobs: SynthKnobs, shape: tuple[int, int], rng: np.random.Generator
) -> list[tuple[NDArray[np.float32], NDArray[np.float32]]]:
    """Each tube's edge radius (px) at each of its pixels, in the image and in the disparity.

    The silhouette wobbles by up to ``mask_jitter_px`` (never thinner than 60 % of the tube),
    independently in the image and in the disparity (the matcher's edge fattening); one pair
    of wobble fields serves every tube, so a raised stretch wobbles as the cable it continues.
    """
    jitter = knobs.mask_jitter_px
    field_image = _smooth_noise(shape, 0.6 * jitter, 8.0, rng)
    field_depth = _smooth_noise(shape, 0.6 * jitter, 8.0, rng)
    out = []
    for tube in tubes:
        limit = np.minimum(np.float32(jitter), 0.4 * tube.r_px)
        rows, cols = tube.rows, tube.cols
        edge_image = tube.r_px + np.clip(field_image[rows, cols], -limit, limit)
        edge_depth = tube.r_px + np.clip(field_depth[rows, cols], -limit, limit)
        out.append((edge_image, edge_depth))
    return out


def _draw_cables(
    tube: _Tube,
    edge_image: NDArray[np.float32],
    colours: NDArray[np.float32],
    image_f: NDArray[np.float32],
    labels: NDArray[np.int32],
    gain: NDArray[np.float32],
    rng: np.random.Generator,
) -> None:
    """Paint the tube's cables over the image (float BGR, anti-aliased) and label them, in place.

    Lambert shading across the tube, a narrow highlight along its top, a little grain.
    """
    rows, cols, seg, dd = tube.rows, tube.cols, tube.seg, tube.dd
    cover = edge_image - dd
    alpha = np.clip(cover + 0.5, 0.0, 1.0)
    on_cable = cover >= 0
    q = np.clip(dd / np.maximum(edge_image, 1e-3), 0.0, 1.0)
    nz = np.sqrt(1.0 - q * q)
    shade = (0.45 + 0.55 * nz) * (1.0 + 0.04 * rng.standard_normal(len(rows), np.float32))
    cable = colours[seg] * shade[:, None] + (HIGHLIGHT * nz**16)[:, None]
    cable *= gain[rows, cols][:, None]
    image_f[rows, cols] = image_f[rows, cols] * (1 - alpha[:, None]) + cable * alpha[:, None]
    labels[rows[on_cable], cols[on_cable]] = seg[on_cable]


def _heights(tube: _Tube, edge_depth: NDArray[np.float32], height: NDArray[np.float32]) -> None:
    """Heights above the surface seen by the stereo matcher, in place: the tube's top.

    That is r + √(r² − x²) across a cable on the table, raised by the lift where it lies
    across another.
    """
    rows, cols, dd, r_px, r_m = tube.rows, tube.cols, tube.dd, tube.r_px, tube.r_m
    depth_cover = edge_depth - dd >= 0
    lateral = np.clip(dd / np.maximum(r_px, 1e-3), 0.0, 1.0)
    top = np.where(dd <= r_px, r_m * (1.0 + np.sqrt(1.0 - lateral * lateral)), r_m)
    if tube.lift is not None:
        top = top + tube.lift
    height[rows[depth_cover], cols[depth_cover]] = top[depth_cover]


def _draw_attachments(
    scene: Scene,
    attachments: list[Attachment],
    image_f: NDArray[np.float32],
    labels: NDArray[np.int32],
    height: NDArray[np.float32],
    gain: NDArray[np.float32],
    rng: np.random.Generator,
) -> None:
    """Paint the attachments into the image, the label map and the heights, in place."""
    camera = scene.camera
    att_mask = np.zeros((camera.height, camera.width), np.uint8)
    for i, att in enumerate(attachments):
        _draw_attachment(att_mask, att, i + 1, camera, scene.plane)
    if attachments:
        ar, ac = np.nonzero(att_mask)
        which = att_mask[ar, ac].astype(np.int64) - 1
        colour = np.array([a.colour for a in attachments], np.float32)[which]
        tops = np.array([a.height for a in attachments], np.float32)[which]
        _paint_solid((ar, ac), colour, ATTACHMENT_LABEL, tops, (image_f, labels, height), gain, rng)


def _paint_solid(
    pixels: tuple[NDArray[np.intp], NDArray[np.intp]],
    colour: NDArray[np.float32],
    label: int,
    top: float | NDArray[np.float32],
    maps: tuple[NDArray[np.float32], NDArray[np.int32], NDArray[np.float32]],
    gain: NDArray[np.float32],
    rng: np.random.Generator,
) -> None:
    """Paint a solid object (an attachment, a housing) into the image, labels and heights.

    A matte block: its colour (one row, or one per pixel) shaded by a few per cent of noise per
    pixel and lit by ``gain``; it hides whatever was drawn there.
    """
    rows, cols = pixels
    image_f, labels, height = maps
    shaded = colour * (0.92 + 0.05 * rng.standard_normal(len(rows), np.float32))[:, None]
    image_f[rows, cols] = shaded * gain[rows, cols][:, None]
    labels[rows, cols] = label
    height[rows, cols] = top


@dataclass(frozen=True, slots=True)
class _Housing:
    """A connector housing at a leaf's end: a block over the cable's last stretch (plane, m)."""

    segment: int
    polygon_ab: NDArray[np.float64]  # (4, 2) top-face corners
    height: float  # of its top face above the table
    colour: tuple[int, int, int]


#: Length of a housing along its leaf (m), at most :data:`_HOUSING_SHARE` of the leaf.
_HOUSING_LENGTH_M = (0.012, 0.025)
_HOUSING_SHARE = 0.35


def _housings(
    scene: Scene, knobs: SynthKnobs, rng: np.random.Generator, surface: NDArray[np.float32]
) -> list[_Housing]:
    """Connector housings at ``round(connectors × leaves)`` leaves drawn at random.

    A housing is part of its leaf, not glued beside it: it covers the cable's last 12–25 mm
    (at most 35 % of the leaf, and off any stretch raised over a crossing), ends flat at the
    leaf node, and is wider (1.6 diameters, at least diameter + 4 mm) and taller (1.4
    diameters, at least diameter + 3 mm) than the cable, ×1–1.3 each. The leaf's length as
    drawn still runs to the node, so a path measured over the housing's top climbs onto it,
    as it does on a real table.
    """
    design, layout = scene.design, scene.layout
    leaves = [
        (k, tip)
        for k in range(len(design.segment_ids))
        for tip in (int(n) for n in design.ends[k])
        if len(design.incident[tip]) == 1
    ]
    count = round(knobs.connectors * len(leaves))
    if count == 0:
        return []
    surface_lab = lab(surface[None, :])
    colours = [
        c
        for c in ATTACHMENT_COLOURS
        if np.linalg.norm(lab(np.array([c], np.float32)) - surface_lab) >= 30
    ] or [(60, 60, 60)]
    out = []
    for i in sorted(rng.choice(len(leaves), size=count, replace=False).tolist()):
        k, tip = leaves[i]
        path = layout.paths[k]
        at_start = bool(np.linalg.norm(path[0] - layout.nodes[tip]) < 1e-9)
        own = path if at_start else path[::-1]  # from the leaf node inwards
        steps = np.linalg.norm(np.diff(own, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        length = min(float(rng.uniform(*_HOUSING_LENGTH_M)), _HOUSING_SHARE * float(s[-1]))
        lift = layout.lifts.get(k)
        if lift is not None:
            raised = np.nonzero((lift if at_start else lift[::-1]) > 0)[0]
            if raised.size:
                length = min(length, float(s[raised[0]]) - STEP_M)
        if length < 0.005:
            continue
        d = 2.0 * float(design.radii[k])
        width = max(1.6 * d, d + 0.004) * float(rng.uniform(1.0, 1.3))
        top = max(1.4 * d, d + 0.003) * float(rng.uniform(1.0, 1.3))
        end = np.array([np.interp(length, s, own[:, 0]), np.interp(length, s, own[:, 1])])
        axis = own[0] - end
        axis /= np.linalg.norm(axis)
        side = np.array([-axis[1], axis[0]]) * (0.5 * width)
        polygon = np.array([own[0] + side, own[0] - side, end - side, end + side])
        colour = colours[int(rng.integers(len(colours)))]
        out.append(_Housing(segment=k, polygon_ab=polygon, height=top, colour=colour))
    return out


def _draw_housings(
    scene: Scene,
    housings: list[_Housing],
    image_f: NDArray[np.float32],
    labels: NDArray[np.int32],
    height: NDArray[np.float32],
    gain: NDArray[np.float32],
    rng: np.random.Generator,
) -> None:
    """Paint the housings into the image, the label map (their leaf's) and the heights."""
    camera = scene.camera
    for housing in housings:
        canvas = np.zeros((camera.height, camera.width), np.uint8)
        uv = camera.project(scene.plane.to_camera(housing.polygon_ab, housing.height))
        cv2.fillConvexPoly(canvas, np.round(uv * 16).astype(np.int32), 1, cv2.LINE_8, 4)
        colour = np.array(housing.colour, np.float32)[None, :]
        maps = (image_f, labels, height)
        label = housing.segment + 1
        rows, cols = np.nonzero(canvas)
        _paint_solid((rows, cols), colour, label, housing.height, maps, gain, rng)


def _disparity(
    camera: Camera,
    denom: NDArray[np.float32],
    offset: np.float32,
    height: NDArray[np.float32],
    labels: NDArray[np.int32],
    knobs: SynthKnobs,
    rng: np.random.Generator,
) -> NDArray[np.float32]:
    """``fx·B/Z`` of what each pixel sees, with Gaussian noise and NaN blobs."""
    z = (offset - height) / denom
    disparity = np.float32(camera.fx * camera.baseline) / z
    disparity += np.float32(knobs.disparity_noise_px) * rng.standard_normal(
        height.shape, np.float32
    )
    harness = labels > 0
    invalid = _blobs(harness, knobs.invalid_fraction, (1.5, 5.0), rng)
    bare = ~harness & (height == 0)
    invalid |= _blobs(bare, knobs.surface_invalid_fraction, (3.0, 12.0), rng)
    if knobs.edge_dropout > 0:
        # A stereo matcher loses its match where the depth jumps: at the silhouette's edge.
        # Drawn after every other blob, so the rest of the sample stays its seed's.
        ring = np.ones((5, 5), np.uint8)
        solid = harness.astype(np.uint8)
        band = (cv2.dilate(solid, ring) > 0) & (cv2.erode(solid, ring) == 0)
        invalid |= _blobs(band, knobs.edge_dropout, (1.5, 4.0), rng)
    disparity[invalid] = np.nan
    return disparity.astype(np.float32)


def _cast_shadows(
    scene: Scene,
    labels: NDArray[np.int32],
    height: NDArray[np.float32],
    image_f: NDArray[np.float32],
    darkness: float,
    rng: np.random.Generator,
) -> None:
    """Darken the table where the harness shadows it from one light, in the image only, in place.

    The light comes from a random azimuth at 35–60° elevation: what stands ``h`` above the
    table shadows it ``h / tan(elevation)`` away, soft-edged by a penumbra of half that. One
    offset for the scene, from the harness's median height (a cable's diameter), is enough to
    put a dark fringe beside every cable that background subtraction may take for harness.
    """
    camera = scene.camera
    on = labels > 0
    if not on.any():
        return
    azimuth = rng.uniform(0.0, 2 * math.pi)
    elevation = math.radians(rng.uniform(35.0, 60.0))
    z = float(scene.plane.origin[2])
    reach_px = float(np.median(height[on])) / math.tan(elevation) * camera.fx / z
    dx, dy = reach_px * math.cos(azimuth), reach_px * math.sin(azimuth)
    shift = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]], np.float32)
    caster = on.astype(np.float32)
    moved = cv2.warpAffine(caster, shift, (camera.width, camera.height))
    sigma = max(0.5 * reach_px, 0.8)
    shadow = np.asarray(cv2.GaussianBlur(moved, (0, 0), sigma), np.float32)
    bare = ~on
    image_f[bare] *= (1.0 - np.float32(darkness) * np.clip(shadow[bare], 0.0, 1.0))[:, None]


def _past_leaf_ends(
    layout: Layout,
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


def _surface(
    camera: Camera,
    plane: Plane,
    knobs: SynthKnobs,
    rng: np.random.Generator,
    gain: NDArray[np.float32],
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The lit, textured, empty work surface (float BGR) and its mean colour."""
    h, w = camera.height, camera.width
    base = np.array(SURFACES[rng.integers(len(SURFACES))], np.float32)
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


def _lighting(camera: Camera, knobs: SynthKnobs, rng: np.random.Generator) -> NDArray[np.float32]:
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
    marks: NDArray[np.float32], camera: Camera, plane: Plane, rng: np.random.Generator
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


def _attachments(
    scene: Scene, knobs: SynthKnobs, rng: np.random.Generator, surface: NDArray[np.float32]
) -> list[Attachment]:
    """Connectors and clips glued to a cable's side, in view and clear of the other cables."""
    if knobs.attachments == 0:
        return []
    design, layout = scene.design, scene.layout
    candidates = _attachment_sites(scene, knobs)
    weights = np.asarray([float(len(idx)) for idx in candidates])
    if weights.sum() == 0:
        return []
    weights /= weights.sum()
    everything = np.concatenate(layout.paths)
    owner = np.concatenate([np.full(len(p), k) for k, p in enumerate(layout.paths)])
    radius_of = design.radii[owner]
    surface_lab = lab(surface[None, :])
    colours = [
        c
        for c in ATTACHMENT_COLOURS
        if np.linalg.norm(lab(np.array([c], np.float32)) - surface_lab) >= 30
    ] or [(60, 60, 60)]
    out: list[Attachment] = []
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
                Attachment(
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


def _attachment_sites(scene: Scene, knobs: SynthKnobs) -> list[NDArray[np.intp]]:
    """Per segment, the indices of its centreline points an attachment may sit at.

    In view (20 px inside the margin), 2 cm from either end, never a path's first or last point.
    """
    camera, plane, design = scene.camera, scene.plane, scene.design
    candidates = []
    for k, path in enumerate(scene.layout.paths):
        r = float(design.radii[k])
        uv = camera.project(plane.to_camera(path, r))
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        keep = camera.in_frame(uv, margin=knobs.margin_px + 20) & (s > 0.02) & (s < s[-1] - 0.02)
        idx = np.nonzero(keep)[0]
        idx = idx[(idx > 0) & (idx < len(path) - 1)]
        candidates.append(idx)
    return candidates


def _draw_attachment(
    canvas: NDArray[np.uint8], att: Attachment, value: int, camera: Camera, plane: Plane
) -> None:
    """Fill the attachment's outline with ``value`` (1/16 px precision, as the tubes)."""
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
    """Rounded and clipped to 8-bit levels."""
    return np.clip(np.rint(values), 0, 255).astype(np.uint8)
