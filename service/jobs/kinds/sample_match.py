"""Matching from what a station sends: a stereo sample, or one RGB image.

The same function runs inside the request or in a job worker (``WORKS["sample_match"]``):
its input is the design document, the stored request (options, and the station's
calibration and mask source when a station was named) and the uploaded files (kept with
the job until it ends, so a worker in another process can run or re-run it).

* **Stereo** (``disparity`` sent): :func:`perception.stereo.match.match_sample`, in metres.
* **Image only**: the skeleton tree of the mask in pixels (pruned to the design's leaves),
  matched with one fitted scale (px per metre) — the same tree, without depth.

The mask comes from the request's ``mask_source`` (:func:`~service.jobs.kinds.masks.mask_from`);
``model`` runs the shipped cable segmenter, or the ONNX file sent as the part ``model``.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from graphs.cost import CostWeights
from graphs.observed import build_observed
from graphs.optimal import doubtful_segments, match
from graphs.topology import build_topology
from perception.image.io import read_image
from perception.stereo.match import leaf_count, match_overlay, match_sample, match_title
from perception.stereo.overlay import draw_graph
from perception.stereo.sample import read_sample_files, stereo_calibration
from perception.stereo.tree import fit_leaves, pixel_length, skeleton_tree
from schemas.errors import InvalidTopology, LoomError
from schemas.graph import ObservedGraphSpec
from schemas.sample import StereoCalibration
from schemas.station import StationCalibration
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service.jobs.kinds.masks import MODEL_PART, MaskWording, mask_from, mask_source_of
from service.jobs.kinds.uploads import check_sizes, image_limit
from service.jobs.requests import SAMPLE_MASK_SOURCES, MatchOptions, SampleMatchRequest
from service.reports import match_report, noise_model
from service.settings import get_settings

__all__ = ["IMAGE_PARTS", "PARTS", "MissingPart", "run_sample_match"]

#: Upload parts a sample match takes (the stereo sample contract's names, and ``model``: an
#: ONNX cable segmenter for ``mask_source=model`` instead of the shipped one).
PARTS = ("image", "disparity", "background", "mask", "calibration", MODEL_PART)
#: The parts that are images, checked against the pixel limit before any is decoded.
IMAGE_PARTS = ("image", "disparity", "background", "mask")


class MissingPart(LoomError):
    """A part the chosen input or mask source needs is absent."""

    status = 422
    title = "Missing input"


def run_sample_match(
    document: dict[str, Any],
    request: dict[str, Any],
    files: dict[str, bytes],
    *,
    max_pixels: int | None = None,
) -> tuple[dict[str, Any], bytes | None]:
    """Perceive the uploaded sample, match it to the design; content and overlay PNG.

    ``request`` is a stored :class:`~service.jobs.requests.SampleMatchRequest`. Every image
    part's size is checked from its header against ``max_pixels`` (default: the
    ``LOOM_MAX_PIXELS`` setting) before any is decoded. Errors name the form part
    (``disparity``, ``calibration.fx``), not a body path.
    """
    topology = build_topology(validate_as(HarnessTopology, document, InvalidTopology))
    limit = image_limit(max_pixels)
    try:
        check_sizes(files, IMAGE_PARTS, max_pixels=limit)
        return _run(topology, SampleMatchRequest.from_json(request), files, limit)
    except LoomError as exc:
        if exc.location == "body":
            exc.location = "form"
        raise


def _run(
    topology: Any, request: SampleMatchRequest, files: dict[str, bytes], max_pixels: int
) -> tuple[dict[str, Any], bytes | None]:
    if "image" not in files:
        raise MissingPart("send the photo as the part 'image'", field="image", location="form")
    source = mask_source_of(files, request.mask_source, fallback="background", wording=_WORDING)
    if "disparity" in files:
        return _stereo(topology, request, files, source, max_pixels)
    return _image(topology, files, source, request.options, max_pixels)


_WORDING = MaskWording(
    error=MissingPart,
    part=lambda name: f"the part {name!r}",
    unknown=lambda source: (
        f"mask_source {source!r} cannot be used for matching here; use "
        f"{', '.join(SAMPLE_MASK_SOURCES[:-1])} or {SAMPLE_MASK_SOURCES[-1]}"
    ),
    background_hint=" (or a station with one)",
)


def _mask(image: np.ndarray, files: dict[str, bytes], source: str, max_pixels: int) -> np.ndarray:
    return mask_from(
        image, files, source, max_pixels=max_pixels, allow_empty=False, wording=_WORDING
    )


def _calibration(request: SampleMatchRequest, files: dict[str, bytes]) -> StereoCalibration | None:
    if "calibration" in files:
        return None  # the uploaded part is read (and checked) with the sample
    station = request.calibration
    if station is None:
        raise MissingPart(
            "a stereo sample needs its calibration: the part 'calibration' or a station_id",
            field="calibration",
            location="form",
        )
    return stereo_calibration(StationCalibration.model_validate(station))


def _stereo(
    topology: Any,
    request: SampleMatchRequest,
    files: dict[str, bytes],
    source: str,
    max_pixels: int,
) -> tuple[dict[str, Any], bytes]:
    calibration = _calibration(request, files)
    needed = {"given": "mask", "background": "background"}.get(source)
    if needed is not None and needed not in files:
        raise MissingPart(
            f"mask_source {source!r} needs the part {needed!r}"
            + (" (or a station with a background)" if needed == "background" else ""),
            field=needed,
            location="form",
        )
    sample = read_sample_files(
        {k: v for k, v in files.items() if k in PARTS and k != MODEL_PART},
        calibration=calibration,
        max_pixels=max_pixels,
    )
    # "given" is the sample's own mask (stereo_graph uses it); the others are made here
    mask = None if source == "given" else _mask(sample.image, files, source, max_pixels)
    options = request.options
    found = match_sample(
        topology,
        sample,
        mask=mask,
        k=options.k,
        partial=options.partial,
        max_hidden=options.max_hidden,
        noise=noise_model(get_settings().length_tolerance_rel),
    )
    content = _content(found.result, found.graph.spec, "stereo", source, found.graph.warnings)
    content["timings_ms"] = {**content["timings_ms"], **found.timings_ms}
    return content, _png(match_overlay(sample.image, found))


def _image(
    topology: Any, files: dict[str, bytes], source: str, options: MatchOptions, max_pixels: int
) -> tuple[dict[str, Any], bytes]:
    image = read_image(files["image"], field="image", max_pixels=max_pixels)
    mask = _mask(image, files, source, max_pixels)
    tree = skeleton_tree(mask)
    tree, warning = fit_leaves(tree, leaf_count(topology))
    warnings = [warning] if warning else []
    deg = tree.degree()
    spec = ObservedGraphSpec.model_validate(
        {
            "units": "px",
            "frame": "image",
            "nodes": [
                {"id": f"on{k}", "position": [float(tree.nodes[k][1]), float(tree.nodes[k][0])]}
                for k in sorted(tree.nodes)
            ],
            "segments": [
                {
                    "id": f"o{i}",
                    "from": f"on{s.a}",
                    "to": f"on{s.b}",
                    "length": round(
                        max(pixel_length(s.pixels), 1.0)
                        + 0.5 * tree.width_px * ((deg[s.a] == 1) + (deg[s.b] == 1)),
                        2,
                    ),
                    "truncated": s.truncated,
                }
                for i, s in enumerate(tree.segments)
            ],
        }
    )
    result = match(
        topology,
        build_observed(spec),
        weights=CostWeights(),
        k=options.k,
        partial=options.partial,
        max_hidden=options.max_hidden,
        noise=noise_model(get_settings().length_tolerance_rel),
    )
    labels: dict[str, str | None] = {f"o{i}": None for i in range(len(tree.segments))}
    for item in result.best.assignment:
        for observed in item.observed:
            labels[observed] = item.segment
    overlay = draw_graph(
        image,
        {f"o{i}": s.pixels for i, s in enumerate(tree.segments)},
        labels=labels,
        leaves=[tree.nodes[n] for n, d in deg.items() if d == 1],
        branches=[(tree.nodes[n], d) for n, d in deg.items() if d >= 3],
        title=match_title(result),
        doubtful=doubtful_segments(result),
        names=[a.segment for a in result.best.assignment] + list(result.unmatched_segments),
    )
    return _content(result, spec, "image", source, tuple(warnings)), _png(overlay)


def _content(
    result: Any, spec: ObservedGraphSpec, kind: str, source: str, warnings: tuple[str, ...]
) -> dict[str, Any]:
    report = match_report(result).model_dump(exclude={"solutions"})
    report["input"] = kind
    report["mask_source"] = source
    report["observed_graph"] = spec.model_dump(by_alias=True, exclude_none=True)
    report["warnings"] = list(warnings)
    return report


def _png(image: np.ndarray) -> bytes:
    ok, png = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - OpenCV always encodes a uint8 BGR image
        raise RuntimeError("PNG encoding failed")
    return png.tobytes()
