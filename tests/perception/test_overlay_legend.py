"""Overlays a person reads: distinct colours, a legend, a title, doubtful segments marked."""

from __future__ import annotations

import random

import numpy as np
import pytest

from graphs.examples import observe, paper_harness
from graphs.optimal import Match, MatchResult, SegmentMatch, doubtful_segments, match
from graphs.topology import build_topology
from perception.stereo import draw_graph, match_title, palette, stereo_graph
from perception.stereo.overlay import PALETTE
from tests.perception.test_stereo import _scene

H, W = 900, 1400


def _rows(n: int, *, length: int = 600) -> dict[str, np.ndarray]:
    """``n`` horizontal segments ``s1…sn``, 19 px apart from row 100, from column 40."""
    return {
        f"s{i + 1}": np.stack([np.full(length, 100 + 19 * i), np.arange(40, 40 + length)], axis=1)
        for i in range(n)
    }


def _black() -> np.ndarray:
    return np.zeros((H, W, 3), np.uint8)


def test_the_palette_has_forty_distinct_colours_none_grey() -> None:
    assert len(PALETTE) == len(set(PALETTE)) == 40
    assert all(max(c) - min(c) > 60 for c in PALETTE)  # saturated: never the grey of "unassigned"
    colours = palette(f"s{i}" for i in range(40))
    assert len(set(colours.values())) == 40


def test_forty_segments_are_drawn_in_forty_colours() -> None:
    segments = _rows(40)
    out = draw_graph(_black(), segments, thickness=3, legend=False)
    seen = {tuple(int(v) for v in out[rc[300][0], rc[300][1]]) for rc in segments.values()}
    assert len(seen) == 40 and (0, 0, 0) not in seen


def test_a_segment_keeps_its_colour_whichever_others_are_seen() -> None:
    design = [f"s{i}" for i in range(1, 13)]
    assert palette(design)["s9"] == palette([*design, "s9"])["s9"]
    few = _rows(9)
    only_s9 = {"s9": few["s9"]}
    r, c = few["s9"][300]
    full = draw_graph(_black(), few, names=design, legend=False)
    alone = draw_graph(_black(), only_s9, names=design, legend=False)
    assert (full[r, c] == alone[r, c]).all()


def test_the_legend_shows_every_label_in_its_colour() -> None:
    segments = _rows(12, length=400)  # columns 40–440: the legend's side of the image is free
    out = draw_graph(_black(), segments, thickness=3)
    colours = palette(segments)
    right = out[:, W // 2 :].reshape(-1, 3)
    for name, colour in colours.items():
        assert (right == colour).all(axis=1).sum() > 50, name  # its swatch
    bare = draw_graph(_black(), segments, thickness=3, legend=False)
    assert not bare[:, W // 2 :].any()


def test_the_title_is_drawn_along_the_top() -> None:
    segments = _rows(3)
    plain = draw_graph(_black(), segments, legend=False)
    titled = draw_graph(_black(), segments, legend=False, title="cost 0.3040 | margin 0.0100")
    other = draw_graph(_black(), segments, legend=False, title="cost 9.9999 | margin 1.0000")
    assert not plain[:40].any() and titled[:40].any()
    assert (titled[:40] != other[:40]).any() and (titled[60:] == plain[60:]).all()


def test_doubtful_segments_are_outlined_and_hatched() -> None:
    segments = {
        "sure": np.stack([np.full(500, 200), np.arange(100, 600)], axis=1),
        "doubt": np.stack([np.full(500, 400), np.arange(100, 600)], axis=1),
    }
    out = draw_graph(_black(), segments, thickness=4, legend=False, doubtful={"doubt"})
    colours = palette(segments)
    cols = slice(150, 550)  # away from the labels at the middle and the ends

    def outline(row: int) -> int:  # white pixels just outside the line, above and below it
        band = np.concatenate([out[row - 5 : row - 2, cols], out[row + 3 : row + 6, cols]])
        return int((band == 255).all(axis=2).sum())

    def own_colour(row: int) -> float:  # share of the centre line in the segment's colour
        line = out[row, cols]
        name = "sure" if row == 200 else "doubt"
        return float((line == colours[name]).all(axis=1).mean())

    assert outline(400) > 300 and outline(200) == 0
    assert own_colour(200) == 1.0 and 0.3 < own_colour(400) < 0.95  # hatched: broken by strokes


def _result(cost: float, margin: float) -> MatchResult:
    best = Match(
        (SegmentMatch("s1", ("o1",), False), SegmentMatch("s2", ("o2",), True)), cost, {}, {}
    )
    alt = Match(
        (SegmentMatch("s1", ("o2",), False), SegmentMatch("s2", ("o1",), True)),
        cost + margin,
        {},
        {},
    )
    return MatchResult(best, (alt,), 2, margin, False, (), None)


def test_doubt_is_a_small_margin_for_the_cost() -> None:
    assert doubtful_segments(_result(0.30, 0.01)) == ("s1", "s2")
    assert doubtful_segments(_result(0.30, 0.20)) == ()
    assert doubtful_segments(_result(0.0, 0.01)) == ()  # a perfect match is not in doubt


def test_the_title_gives_cost_margin_and_solution_count() -> None:
    title = match_title(_result(0.3040, 0.0123))
    assert title == "cost 0.3040 | margin 0.0123 | 2 solutions | 1 reversed"
    topology = build_topology(paper_harness())
    found = match(topology, observe(topology, rng=random.Random(1), noise=0.02).graph)
    assert f"margin {found.margin:.4f}" in match_title(found) and "8 solutions" in match_title(
        found
    )


@pytest.mark.parametrize("arms", [[(0, 300), (120, 250), (240, 200)]])
def test_observed_ids_are_never_design_ids(arms: list[tuple[int, int]]) -> None:
    graph = stereo_graph(_scene(arms), expected_leaves=3)
    design = paper_harness()
    design_ids = {n.id for n in design.nodes} | {s.id for s in design.segments}
    nodes = [n.id for n in graph.spec.nodes]
    segments = [s.id for s in graph.spec.segments]
    assert all(n.startswith("on") for n in nodes) and all(s.startswith("o") for s in segments)
    assert not (set(nodes) | set(segments)) & design_ids
    assert not set(nodes) & set(segments)
