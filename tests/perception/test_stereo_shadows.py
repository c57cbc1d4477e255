"""Shadows on the table are no harness; a dark cable that looks like one stays."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graphs.examples import paper_harness
from graphs.topology import build_topology
from perception.image.masks import background_mask
from perception.stereo.graph import sample_mask
from perception.stereo.sample import StereoSample
from perception.stereo.shadows import table_shadows
from perception.synthetic import SynthKnobs, synthesize
from schemas.sample import StereoCalibration

TOPOLOGY = build_topology(paper_harness())


def _outside_and_lost(mask: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Share of ``mask`` off the true harness, and share of the harness ``mask`` misses."""
    return float((mask & ~truth).sum() / mask.sum()), float((truth & ~mask).sum() / truth.sum())


@pytest.mark.parametrize("seed", [1005, 1007])
def test_a_shadow_beside_the_harness_leaves_the_mask(seed: int) -> None:
    sample = synthesize(TOPOLOGY, seed=seed, knobs=SynthKnobs(shadows=0.5))
    truth = sample.segments > 0
    raw = background_mask(sample.image, sample.background)
    outside_raw, _ = _outside_and_lost(raw, truth)
    assert outside_raw > 0.25  # background subtraction takes the shadow for harness
    outside, lost = _outside_and_lost(sample_mask(sample), truth)
    assert outside < 0.05 and lost < 0.03


def test_a_dark_taped_harness_is_not_taken_for_its_own_shadow() -> None:
    # A grey-black harness on a grey table: by colour alone much of it would pass as shadow,
    # but it stands above the table.
    sample = synthesize(TOPOLOGY, seed=1003, knobs=SynthKnobs(mono_colour=True, shadows=0.5))
    truth = sample.segments > 0
    raw = background_mask(sample.image, sample.background)
    shadow = table_shadows(raw, sample.image, sample.background, sample.disparity)
    assert (shadow & truth).sum() < 0.03 * truth.sum()  # by colour alone: 5 %
    _, lost = _outside_and_lost(sample_mask(sample), truth)
    assert lost < 0.03


def test_without_a_table_in_view_nothing_is_taken_for_shadow() -> None:
    sample = synthesize(TOPOLOGY, seed=1005, knobs=SynthKnobs(shadows=0.5))
    raw = background_mask(sample.image, sample.background)
    no_table = np.full(sample.disparity.shape, np.nan, np.float32)
    assert not table_shadows(raw, sample.image, sample.background, no_table).any()


def test_where_the_depth_scatters_too_much_to_tell_a_wire_from_the_table_nothing_is_shadow() -> (
    None
):
    knobs = SynthKnobs(shadows=0.5, disparity_noise_px=1.0)
    sample = synthesize(TOPOLOGY, seed=1005, knobs=knobs)
    raw = background_mask(sample.image, sample.background)
    assert not table_shadows(raw, sample.image, sample.background, sample.disparity).any()


def test_a_thin_faint_wire_keeps_its_tip_in_the_stereo_mask() -> None:
    # A 2 px grey wire leaving a thick dark cable on a grey table: after the blur its edges are
    # below the threshold, and an opening would take the whole wire for a noise line.
    background = np.full((200, 300, 3), 150, np.uint8)
    image = background.copy()
    cv2.line(image, (20, 100), (150, 100), (40, 40, 40), 9)
    cv2.line(image, (150, 100), (280, 60), (60, 60, 60), 2)
    calibration = StereoCalibration(
        width=300, height=200, fx=1400.0, fy=1400.0, cx=150.0, cy=100.0, baseline_m=0.25
    )
    disparity = np.full((200, 300), 350.0, np.float32)  # the table 1 m away
    disparity[(image != background).any(axis=2)] = 351.0  # the cables 3 mm above it
    sample = StereoSample(
        image=image, disparity=disparity, calibration=calibration, background=background
    )
    wire_columns = sample_mask(sample)[:, 155:].any(axis=0).sum()
    assert wire_columns >= 124  # of the wire's 126 columns
    opened = background_mask(image, background)  # the image source's default: an opening
    assert opened[:, 155:].any(axis=0).sum() < 10
