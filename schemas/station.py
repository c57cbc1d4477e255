"""A fixed camera station: its calibration, background image and default mask source."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

__all__ = ["MASK_SOURCES", "StationCalibration", "StationPublic", "StationsPublic"]

#: How a station's images become masks by default.
MASK_SOURCES = ("background", "given", "color", "model")

_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True)
#: A JSON Schema integer: 640 or 640.0 (the schema says both are), never "640" or 640.5.
_Integral = Annotated[
    int, BeforeValidator(lambda v: int(v) if isinstance(v, float) and v.is_integer() else v)
]


class StationCalibration(BaseModel):
    """Pinhole, rectified, OpenCV camera frame (x right, y down, z forward)."""

    model_config = _STRICT

    width: _Integral = Field(gt=0, le=20000)
    height: _Integral = Field(gt=0, le=20000)
    fx: float = Field(gt=0, allow_inf_nan=False)
    fy: float = Field(gt=0, allow_inf_nan=False)
    cx: float = Field(allow_inf_nan=False)
    cy: float = Field(allow_inf_nan=False)
    baseline_m: float | None = Field(
        default=None, gt=0, allow_inf_nan=False, description="Stereo baseline; null for RGB only"
    )


class StationPublic(BaseModel):
    """One version of a station."""

    id: str
    version: int
    latest_version: int
    name: str
    calibration: StationCalibration
    mask_source: Literal["background", "given", "color", "model"]
    background_url: str | None
    created_at: datetime


class StationsPublic(BaseModel):
    count: int
    items: list[StationPublic]
