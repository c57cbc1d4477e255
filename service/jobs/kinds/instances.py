"""The ``instances`` job: one image (+ mask) → DLO instance routes ([CVF-DLO]_), with an overlay.

It runs only inside its request (``POST /v1/instances``): the uploaded images are not kept
with the job, so it is not in ``WORKS`` and a worker that finds one whose request died fails
it saying so. The mask comes from the form (``mask_source``: the mask sent, the background
difference, the colour rule, or the cable segmenter: the shipped one or the ONNX file sent as
``model``); :func:`perception.instances.segment_instances` finds the routes (``branched``:
``"auto"`` lets it decide at each junction, ``True``/``False`` override it for the image),
and this module turns them into the result's content (the one place the instances pipeline's
output becomes JSON) and a PNG overlay with a colour per route.

Perception and OpenCV are imported when the work runs, not when the service starts.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from schemas.errors import LoomError
from service.jobs.kinds.masks import MaskWording, mask_from, mask_source_of
from service.jobs.kinds.uploads import check_sizes, image_limit

__all__ = ["MissingInput", "run_instances"]


class MissingInput(LoomError):
    """A form field the chosen mask source needs is absent."""

    status = 422
    title = "Missing input"


def run_instances(
    files: dict[str, bytes],
    mask_source: str | None,
    *,
    branched: bool | Literal["auto"] = "auto",
    max_pixels: int | None = None,
) -> tuple[dict[str, Any], bytes]:
    """Segment the uploaded image into DLO instances; the content and a PNG overlay.

    ``files`` holds the form's ``image`` and, as the mask source needs, ``mask``,
    ``background`` or ``model`` (an ONNX segmenter); ``mask_source`` None means ``given``
    with a mask, ``model`` with a model, else ``color``. ``branched`` is passed to
    :func:`~perception.instances.segment_instances`. Every image's size is checked from its
    header against ``max_pixels`` (default: the ``LOOM_MAX_PIXELS`` setting) before any is
    decoded. Errors name form fields.
    """
    limit = image_limit(max_pixels)
    try:
        check_sizes(files, ("image", "mask", "background"), max_pixels=limit)
        return _segment(files, mask_source, branched, limit)
    except LoomError as exc:
        if exc.location == "body":
            exc.location = "form"  # the fields named are form fields, not body paths
        raise


def _segment(
    files: dict[str, bytes],
    mask_source: str | None,
    branched: bool | Literal["auto"],
    max_pixels: int,
) -> tuple[dict[str, Any], bytes]:
    from perception.image.io import read_image
    from perception.instances import segment_instances

    if "image" not in files:
        raise MissingInput(
            "send the photo in the form field 'image'", field="image", location="form"
        )
    source = mask_source_of(files, mask_source, fallback="color", wording=_WORDING)
    image = read_image(files["image"], field="image", max_pixels=max_pixels)
    mask = mask_from(
        image, files, source, max_pixels=max_pixels, allow_empty=True, wording=_WORDING
    )
    found = segment_instances(image, mask, branched=branched)
    return _content(found, source), _overlay(image, found.routes)


_WORDING = MaskWording(
    error=MissingInput,
    part=lambda name: f"the form field {name!r}",
    unknown=lambda source: f"unknown mask_source {source!r}",
)


def _content(found: Any, source: str) -> dict[str, Any]:
    """The result's content: the mask source, what the junctions were taken for, each route
    and the observed graph."""
    return {
        "mask_source": source,
        "reason": found.reason,
        "branched": found.branched,
        "junctions": {"crossings": found.crossings, "bifurcations": found.bifurcations},
        "routes": [
            {
                "pixels": np.asarray(r.pixels).tolist(),
                "area_px": int(np.count_nonzero(r.mask)),
                "closed": r.closed,
                "intersections": list(r.intersections),
                "cost": r.cost,
            }
            for r in found.routes
        ],
        "graph": found.graph.model_dump(by_alias=True, exclude_none=True),
    }


def _overlay(image: np.ndarray, routes: Any) -> bytes:
    """The image darkened, each route's mask in its own colour (no repeat up to 40 routes)."""
    import cv2

    from perception.stereo.overlay import palette

    overlay = (image * 0.4).astype(np.uint8)
    routes = list(routes)
    colours = palette(f"r{i}" for i in range(len(routes)))
    for i, r in enumerate(routes):
        colour = np.array(colours[f"r{i}"], dtype=float)
        overlay[r.mask] = (0.4 * overlay[r.mask] + 0.6 * colour).astype(np.uint8)
    ok, png = cv2.imencode(".png", overlay)
    assert ok
    return png.tobytes()
