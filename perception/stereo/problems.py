"""The errors of the stereo sample contract, shared by its reader and its file formats."""

from __future__ import annotations

from schemas.errors import LoomError

__all__ = ["InvalidCalibration", "InvalidSample"]


class InvalidSample(LoomError):
    """A stereo sample with a missing, undecodable or inconsistent part."""

    status = 422
    title = "Invalid stereo sample"


class InvalidCalibration(InvalidSample):
    """A camera calibration that breaks the pinhole contract (e.g. a non-positive focal length)."""

    title = "Invalid calibration"
