"""Junctions where thin branches part at a shallow angle (perception.stereo.partings)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from perception.stereo.pathtree import PathTree
from perception.stereo.tree import SkeletonTree, TreeOptions, pixel_length, skeleton_tree

CENTRE = (210, 210)


def arms(*spec: tuple[float, int, int], size: int = 420) -> np.ndarray:
    """A mask of straight cables from ``CENTRE``: (angle in degrees, length, width) each."""
    mask = np.zeros((size, size), np.uint8)
    for angle, length, width in spec:
        a = np.deg2rad(angle)
        tip = (round(CENTRE[0] + length * np.cos(a)), round(CENTRE[1] + length * np.sin(a)))
        cv2.line(mask, CENTRE, tip, 1, width)
    return mask > 0


def branch_nodes(tree: SkeletonTree) -> list[tuple[tuple[int, int], int]]:
    return [(tree.nodes[k], d) for k, d in tree.degree().items() if d >= 3]


def lengths(tree: SkeletonTree) -> list[int]:
    return sorted(round(pixel_length(s.pixels)) for s in tree.segments)


def test_two_thin_branches_at_a_shallow_angle_meet_where_the_cables_do() -> None:
    # A 9 px trunk and two 5 px branches 28° apart: their masks overlap for ~10 px past the
    # node, and thinning forks where they part.
    mask = arms((180, 180, 9), (-14, 150, 5), (14, 160, 5))
    before = skeleton_tree(mask, options=TreeOptions(shallow_partings=False))
    ((node, _),) = branch_nodes(before)
    assert np.hypot(node[0] - CENTRE[1], node[1] - CENTRE[0]) > 6
    after = skeleton_tree(mask)
    ((node, degree),) = branch_nodes(after)
    assert degree == 3
    assert np.hypot(node[0] - CENTRE[1], node[1] - CENTRE[0]) <= 2
    # each cable from the node to where thinning stops, about half a width before its tip
    for got, true in zip(lengths(after), (150, 160, 180), strict=True):
        assert true - 3 <= got <= true + 1


def test_a_node_split_by_a_shallow_parting_is_one_node_again() -> None:
    # Four cables at one node; two of them 18° apart fork 12 px out: a 3-way node and
    # another 3-way node, joined by a short stem no cable has.
    mask = arms((180, 180, 7), (-9, 150, 5), (9, 160, 5), (100, 140, 5))
    before = skeleton_tree(mask, options=TreeOptions(shallow_partings=False))
    assert sorted(d for _, d in branch_nodes(before)) == [3, 3]
    after = skeleton_tree(mask)
    ((node, degree),) = branch_nodes(after)
    assert degree == 4
    assert np.hypot(node[0] - CENTRE[1], node[1] - CENTRE[0]) <= 2
    for got, true in zip(lengths(after), (140, 150, 160, 180), strict=True):
        assert true - 3 <= got <= true + 3


@pytest.mark.parametrize("half_angle", [45, 60])
def test_branches_at_a_wide_angle_are_left_alone(half_angle: int) -> None:
    mask = arms((180, 180, 9), (-half_angle, 150, 5), (half_angle, 160, 5))
    plain = skeleton_tree(mask, options=TreeOptions(shallow_partings=False))
    assert branch_nodes(skeleton_tree(mask)) == branch_nodes(plain)
    assert lengths(skeleton_tree(mask)) == lengths(plain)


def _line(r0: int, c0: int, r1: int, c1: int) -> np.ndarray:
    n = max(abs(r1 - r0), abs(c1 - c0))
    t = np.linspace(0, 1, n + 1)[:, None]
    return np.rint(np.array([r0, c0]) + t * np.array([r1 - r0, c1 - c0])).astype(np.intp)


def test_sliding_a_node_extends_its_other_segments_and_merges_at_the_far_end() -> None:
    # a (0,0) — b (0,10) — c (0,20), and b — d (10,10): slide b 4 px back towards a.
    nodes = {0: (0, 0), 1: (0, 10), 2: (0, 20), 3: (10, 10)}
    segs = [(0, 1, _line(0, 0, 0, 10)), (1, 2, _line(0, 10, 0, 20)), (3, 1, _line(10, 10, 0, 10))]
    work = PathTree(nodes, segs)
    work.slide(0, 1, 4)
    assert work.nodes[1] == (0, 6)
    assert len(work.segs[0][2]) == 7  # (0,0) … (0,6)
    assert tuple(work.segs[1][2][0]) == (0, 6) and len(work.segs[1][2]) == 15
    assert tuple(work.segs[2][2][-1]) == (0, 6)
    assert (0, 6) in work.merged
    # all the way: b's segments now start at a, and b is gone
    work.slide(0, 1, 100)
    assert 1 not in work.nodes and 0 not in work.segs
    assert {(a, b) for a, b, _ in work.segs.values()} == {(0, 2), (3, 0)}
    with pytest.raises(ValueError, match="cannot slide"):
        work.slide(1, 3, 2)  # segment 1 does not end at node 3
