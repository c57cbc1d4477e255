"""The stereo sample contract: ``calibration.json`` and ``truth.json`` (see ``docs/STEREO.md``).

A stereo sample is a folder a customer's station writes (image, background or mask, disparity,
calibration); synthetic samples add their ground truth. These models are the two JSON files of
that folder; the arrays are read by :mod:`perception.stereo.sample`.
"""

from __future__ import annotations

from typing import Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from schemas.station import StationCalibration
from schemas.topology import HarnessTopology

__all__ = [
    "ATTACHMENT_LABEL",
    "DEFAULT_DISPARITY_SCALE",
    "SampleTruth",
    "StereoCalibration",
    "TruthAttachment",
    "TruthNode",
    "TruthSegment",
    "TruthSurface",
]

#: Value of ``segments.png`` on attached components (connectors, clips): not a design segment.
ATTACHMENT_LABEL: Final = 65535
#: Pixels of disparity per unit of a 16-bit PNG disparity map: 1/16, as Nerian cameras write.
DEFAULT_DISPARITY_SCALE: Final = 1.0 / 16.0

_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True)

Vector3 = tuple[float, float, float]
Pixel = tuple[float, float]


class StereoCalibration(StationCalibration):
    """``calibration.json``: pinhole, rectified, OpenCV camera frame (x right, y down, z forward).

    A station's calibration (:class:`schemas.station.StationCalibration`) whose baseline is
    required. Depth follows from disparity as ``z = fx · baseline_m / d`` (left camera,
    horizontal baseline).
    """

    baseline_m: float = Field(gt=0, allow_inf_nan=False)  # type: ignore[assignment]
    disparity_scale: float = Field(
        default=DEFAULT_DISPARITY_SCALE,
        gt=0,
        allow_inf_nan=False,
        description="Pixels of disparity per unit of a 16-bit PNG disparity; unused for TIFF",
    )


class TruthSegment(BaseModel):
    """One design segment as synthesized: its label in ``segments.png`` and what is in view."""

    model_config = _STRICT

    id: str = Field(min_length=1, description="Design segment id")
    label: int = Field(ge=1, lt=ATTACHMENT_LABEL, description="Its value in segments.png")
    length_m: float = Field(gt=0, allow_inf_nan=False, description="3D length of the centreline")
    visible_fraction: float = Field(ge=0, le=1, description="Share of the centreline in frame")
    truncated: bool = Field(description="Part of the segment lies outside the frame")


class TruthNode(BaseModel):
    """A design node: where it is (camera frame, metres) and where it is seen (``[u, v]`` px)."""

    model_config = _STRICT

    id: str = Field(min_length=1)
    position_m: Vector3
    pixel: Pixel | None = Field(description="[u, v] = [column, row]; null outside the frame")


class TruthAttachment(BaseModel):
    """A small component glued to a cable (connector, clip): a spurious skeleton leaf."""

    model_config = _STRICT

    segment: str = Field(min_length=1, description="Design segment it is attached to")
    shape: Literal["box", "disc"]
    size_m: float = Field(gt=0, allow_inf_nan=False)
    position_m: Vector3
    pixel: Pixel = Field(description="[u, v] of its centre")


class TruthSurface(BaseModel):
    """The work surface the harness lies on: the plane ``normal · (X − point_m) = 0``."""

    model_config = _STRICT

    point_m: Vector3 = Field(description="Where the optical axis meets the surface")
    normal: Vector3 = Field(description="Unit normal pointing from the surface to the camera")
    tilt_deg: float = Field(ge=0, le=90, description="Angle between normal and optical axis")


class SampleTruth(BaseModel):
    """``truth.json`` of a synthetic sample: the design and where each part of it was put."""

    model_config = _STRICT

    topology: HarnessTopology = Field(description="The design, in metres")
    seed: int
    knobs: dict[str, Any]
    surface: TruthSurface
    segments: list[TruthSegment]
    nodes: list[TruthNode]
    attachments: list[TruthAttachment]

    @model_validator(mode="after")
    def _consistent(self) -> SampleTruth:
        """Labels are 1..k in order and every design segment and node is described once."""
        for k, seg in enumerate(self.segments):
            if seg.label != k + 1:
                raise ValueError(f"segments[{k}] must have label {k + 1}, got {seg.label}")
        design = sorted(s.id for s in self.topology.segments)
        if sorted(s.id for s in self.segments) != design:
            raise ValueError("segments must list every design segment exactly once")
        if sorted(n.id for n in self.nodes) != sorted(n.id for n in self.topology.nodes):
            raise ValueError("nodes must list every design node exactly once")
        known = set(design)
        for i, att in enumerate(self.attachments):
            if att.segment not in known:
                raise ValueError(f"attachments[{i}] names unknown segment {att.segment!r}")
        return self
