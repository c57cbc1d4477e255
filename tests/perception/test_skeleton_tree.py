"""The skeleton tree (the stereo paper's MST graph) on constructed masks and real harness masks."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.stereo.tree import (
    NoSkeleton,
    TreeOptions,
    pixel_length,
    prune_to_leaves,
    skeleton_tree,
)
from tests.conftest import require_data


def star(angles_deg, lengths, *, width=9, size=420, centre=(210, 210)) -> np.ndarray:
    m = np.zeros((size, size), np.uint8)
    for ang, length in zip(angles_deg, lengths, strict=True):
        a = np.deg2rad(ang)
        tip = (
            round(centre[0] + length * np.cos(a)),
            round(centre[1] + length * np.sin(a)),
        )
        cv2.line(m, centre, tip, 1, width)
    return m > 0


def test_a_node_of_degree_five_stays_one_node_of_degree_five() -> None:
    tree = skeleton_tree(star((0, 72, 144, 216, 288), (150, 120, 140, 110, 130)))
    degrees = sorted(tree.degree().values())
    assert degrees == [1, 1, 1, 1, 1, 5]
    lengths = sorted(round(pixel_length(s.pixels)) for s in tree.segments)
    # each arm from the centre to where thinning stops, about half a width before the tip
    for got, arm in zip(lengths, sorted((150, 120, 140, 110, 130)), strict=True):
        assert arm - 8 <= got <= arm + 2


def test_a_pinhole_loop_is_cut_open_and_leaves_no_spurious_leaf() -> None:
    mask = star((0, 180), (150, 150), width=11)
    mask[210, 150] = False  # a one-pixel hole: thinning makes a small loop around it
    tree = skeleton_tree(mask)
    assert sorted(tree.degree().values()) == [1, 1]
    assert len(tree.segments) == 1


def test_a_crack_across_the_cable_is_bridged() -> None:
    mask = star((0, 90, 180), (150, 150, 150))
    mask[:, 280:284] = False  # a 4 px gap across one arm (an occluding strip)
    tree = skeleton_tree(mask)
    assert sorted(tree.degree().values()) == [1, 1, 1, 3]
    assert tree.dropped_pieces == 0


def test_clutter_apart_from_the_harness_is_dropped_and_counted() -> None:
    mask = star((0, 90, 180), (150, 150, 150))
    cv2.circle(mask.view(np.uint8), (30, 400), 6, 1, -1)
    tree = skeleton_tree(mask)
    assert tree.dropped_pieces == 1
    assert sorted(tree.degree().values()) == [1, 1, 1, 3]


def test_the_shortest_leaves_are_pruned_to_the_designs_count() -> None:
    mask = star((0, 90, 180, 270), (150, 150, 150, 40))
    tree = skeleton_tree(mask)
    assert len(tree.leaves) == 4
    pruned = prune_to_leaves(tree, 3)
    assert sorted(pruned.degree().values()) == [1, 1, 1, 3]
    # dropping the 40 px arm leaves a degree-3 node and three arms of ~150 px
    assert len(pruned.leaves) == 3 and len(pruned.segments) == 3
    assert min(pixel_length(s.pixels) for s in pruned.segments) > 130
    # down to two leaves: the node dissolves and two arms join into one segment
    line = prune_to_leaves(tree, 2)
    assert sorted(line.degree().values()) == [1, 1] and len(line.segments) == 1
    assert pixel_length(line.segments[0].pixels) > 280


def test_segments_touching_the_border_are_truncated() -> None:
    mask = star((0, 90, 180), (150, 150, 250), size=420, centre=(210, 210))
    tree = skeleton_tree(mask)
    cut = [s for s in tree.segments if s.truncated]
    assert len(cut) == 1
    assert cut[0].pixels[:, 1].min() <= TreeOptions().border_px + 5


def test_an_empty_mask_is_a_clear_error() -> None:
    with pytest.raises(NoSkeleton) as err:
        skeleton_tree(np.zeros((50, 50), bool))
    assert err.value.field == "mask"


GNN = "gnn-dmlo/masks"


def _gnn_masks(loom_data: Path) -> list[Path]:
    folder = require_data("GNN_DMLO masks", loom_data / GNN)
    return sorted(folder.glob("*.png"))


def test_real_harness_masks_give_consistent_trees(loom_data: Path) -> None:
    from perception.image.io import read_mask

    paths = _gnn_masks(loom_data)
    assert len(paths) >= 20
    counts = []
    for path in paths:
        tree = skeleton_tree(read_mask(path))
        degree = tree.degree()
        ends = {tuple(s.pixels[0]) for s in tree.segments} | {
            tuple(s.pixels[-1]) for s in tree.segments
        }
        # every node is where its segments end, with as many segments as its degree
        for node, pixel in tree.nodes.items():
            assert pixel in ends
            touching = sum(
                (tuple(s.pixels[0]) == pixel) + (tuple(s.pixels[-1]) == pixel)
                for s in tree.segments
            )
            assert touching == degree[node]
        # every leaf is an end of the skeleton: one skeleton neighbour
        from skimage.morphology import skeletonize

        sk = skeletonize(read_mask(path))
        loose = set(tree.loose_ends)
        for leaf in tree.leaves:
            r, c = tree.nodes[leaf]
            nb = sk[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].sum() - 1
            assert (nb == 1) != (leaf in loose), (path.name, leaf)
        # the harness piece's skeleton is covered but for the thinning spurs dropped
        assert tree.covered_pixels() >= 0.95 * tree.tree_pixels, path.name
        counts.append((path.name, len(tree.leaves), len(loose), len(tree.branch_nodes)))
    # where cables overlap the skeleton has loops; they are few, and flagged, not hidden
    assert sum(c[2] for c in counts) <= len(counts) * 2
    print(
        "\n".join(f"{n}: {lv} leaves ({lo} loop cuts), {b} branch nodes" for n, lv, lo, b in counts)
    )
