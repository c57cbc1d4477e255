"""The observed graph a caller sends (``ObservedGraphSpec``): what a camera saw.

The minimal document is accepted exactly as written::

    {"units": "m",
     "nodes": [{"id": "a"}, {"id": "b"}],
     "segments": [{"id": "e0", "from": "a", "to": "b", "length": 0.34}]}

Nodes may have any degree; a leaf segment is one with an end of degree 1.
Structural rules (dangling references, one component, no cycle) are checked in
:mod:`graphs.observed`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from schemas.bounds import Features, Identifier, Label

__all__ = ["GRAPH_UNITS", "ObservedGraphSpec", "ObservedNode", "ObservedSegment"]

#: Units of an observed graph; ``px`` means the matcher fits one scale (px per metre).
GRAPH_UNITS: dict[str, float | None] = {"m": 1.0, "mm": 1e-3, "px": None}

_STRICT = ConfigDict(extra="forbid", populate_by_name=True, frozen=True, strict=True)

Point = list[float]


class ObservedNode(BaseModel):
    """A node of the observed skeleton graph: an end, a branch point or a kink."""

    model_config = _STRICT

    id: Identifier
    position: list[float] | None = Field(
        default=None, min_length=2, max_length=3, description="2 or 3 numbers, in `frame`"
    )


class ObservedSegment(BaseModel):
    """A stretch of cable between two observed nodes."""

    model_config = _STRICT

    id: Identifier
    from_: Identifier = Field(alias="from")
    to: Identifier
    length: float = Field(gt=0, allow_inf_nan=False, description="In `units`")
    length_std: float | None = Field(
        default=None,
        ge=0,
        allow_inf_nan=False,
        description="In `units`: the standard deviation of `length` (the stereo chain reports "
        "it from its measured error model); null = the matcher's default, 2 mm",
    )
    polyline: list[list[float]] | None = Field(default=None, description="Points in `frame`")
    diameter: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    color: Label | None = None
    truncated: bool = Field(
        default=False,
        description="The segment leaves the field of view: its length is a lower bound",
    )
    features: Features = Field(default_factory=dict)


class ObservedGraphSpec(BaseModel):
    """An undirected observed graph in metres, millimetres or pixels."""

    model_config = _STRICT

    units: Literal["m", "mm", "px"] = "m"
    frame: Literal["image", "camera", "world"] | None = Field(
        default=None,
        description="image: pixels; camera: OpenCV camera frame (+Z forward); world",
    )
    nodes: list[ObservedNode]
    segments: list[ObservedSegment] = Field(json_schema_extra={"minItems": 1})
