"""A straight cable on a tilted table, with raised blocks in the mask: stereo tests' scene.

The table is ~1.0 m from the camera and turned about its vertical axis (nearer to the right);
the cable lies along row ``ROW`` from column ``C0`` to ``C1 - 1``; a block (a housing, a clip)
is mask pixels whose disparity stands some millimetres nearer than the table's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from perception.stereo import StereoSample
from perception.stereo.depth import backproject
from schemas.sample import StereoCalibration

H, W, FX, B = 400, 800, 1400.0, 0.25
CAL = StereoCalibration(width=W, height=H, fx=FX, fy=FX, cx=W / 2, cy=H / 2, baseline_m=B)
ROW, C0, C1 = 200, 150, 600  # the cable: row ROW, columns C0..C1 - 1

#: A block: its rows, its columns and how much nearer than the table its top stands (m).
Block = tuple[slice, slice, float]


def table_disparity(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The table's disparity at ``(rows, cols)``."""
    return FX * B / 1.0 + 0.04 * (cols - W / 2) + 0.0 * rows


def cable_on_table(cable_px: int, blocks: Sequence[Block] = ()) -> StereoSample:
    """The cable ``cable_px`` wide, and ``blocks`` added to its mask, raised; disparity noise
    σ = 0.05 px (seeded)."""
    mask = np.zeros((H, W), np.uint8)
    half = cable_px // 2
    mask[ROW - half : ROW + half, C0:C1] = 255
    rr, cc = np.mgrid[0:H, 0:W].astype(np.float64)
    disparity = table_disparity(rr, cc).astype(np.float32)
    for rows, cols, raise_m in blocks:
        mask[rows, cols] = 255
        z = FX * B / disparity[rows, cols] - raise_m
        disparity[rows, cols] = (FX * B / z).astype(np.float32)
    disparity += np.random.default_rng(0).normal(0, 0.05, disparity.shape).astype(np.float32)
    image = np.zeros((H, W, 3), np.uint8)
    return StereoSample(image=image, disparity=disparity, calibration=CAL, mask=mask > 0)


def on_table_m() -> float:
    """The cable's length on the table, end to end along its centreline."""
    row = np.array([ROW - 0.5, ROW - 0.5])
    col = np.array([C0 - 0.5, C1 - 0.5])
    ends = backproject(row, col, table_disparity(row, col), CAL)
    return float(np.linalg.norm(ends[1] - ends[0]))
