"""The numba kernels behind the skeleton, the cleaning and the route masks equal their plain
numpy / scipy definitions (they replaced those for speed; the results must not move)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from perception.dlo._skeleton_kernels import OFFSETS as _OFFSETS
from perception.dlo._skeleton_kernels import components as _components
from perception.dlo._skeleton_kernels import cut_discs as _cut_discs
from perception.dlo._skeleton_kernels import neighbour_table as _neighbour_table
from perception.dlo._skeleton_kernels import row_starts as _row_starts
from perception.image.clean import clean_mask_fast
from perception.image.masks import clean_mask
from perception.instances.route_masks import _blank_labels, _draw_segments, _grow


def _pixels(rng: np.random.Generator, shape: tuple[int, int], p: float) -> np.ndarray:
    return np.argwhere(rng.random(shape) < p).astype(np.intp)  # row-major, as findNonZero


@pytest.mark.parametrize("seed", range(5))
def test_neighbour_table_equals_an_index_image(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 40)), int(rng.integers(1, 40)))
    px = _pixels(rng, shape, float(rng.uniform(0.05, 0.9)))
    index = np.full((shape[0] + 2, shape[1] + 2), -1, dtype=np.intp)
    index[px[:, 0] + 1, px[:, 1] + 1] = np.arange(len(px))
    want = index[px[:, 0:1] + 1 + _OFFSETS[:, 0], px[:, 1:2] + 1 + _OFFSETS[:, 1]]
    nb, degree = _neighbour_table(px, _row_starts(px[:, 0], shape[0]))
    assert np.array_equal(nb, want)
    assert np.array_equal(degree, (want >= 0).sum(axis=1))


@pytest.mark.parametrize("seed", range(5))
def test_disc_cut_equals_a_ball_query(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (60, 80)
    px = _pixels(rng, shape, 0.3)
    centers = px[rng.choice(len(px), 12, replace=False)]
    # radii on the lattice's distances too (exact squares, square roots), where it is tight
    radii = np.concatenate(
        [
            rng.uniform(0.5, 9, 4),
            rng.integers(1, 8, 4).astype(float),
            np.sqrt(rng.integers(1, 60, 4)),
        ]
    )
    want = np.full(len(px), -1, dtype=np.intp)
    best = np.full(len(px), np.inf)
    for i, hits in enumerate(cKDTree(px).query_ball_point(centers, radii + 1e-9)):
        idx = np.asarray(hits, dtype=np.intp)
        d2 = ((px[idx] - centers[i]) ** 2).sum(axis=1).astype(np.float64)
        closer = d2 < best[idx]
        want[idx[closer]] = i
        best[idx[closer]] = d2[closer]
    got = _cut_discs(px, _row_starts(px[:, 0], shape[0]), centers, radii)
    assert np.array_equal(got, want)


@pytest.mark.parametrize("seed", range(5))
def test_components_are_numbered_by_first_node(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 40
    pairs = rng.integers(0, n, size=(int(rng.integers(0, 50)), 2)).astype(np.intp)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, raw = connected_components(graph, directed=False)
    first = {}
    want = np.array([first.setdefault(c, len(first)) for c in raw])
    assert np.array_equal(_components(n, pairs), want)


def test_clean_fast_fills_holes_next_to_any_side() -> None:
    rng = np.random.default_rng(7)
    for _ in range(40):
        m = rng.random((40, 50)) < 0.93  # dense: many small holes, some at the border
        m[rng.integers(0, 40), :] = False
        assert np.array_equal(clean_mask_fast(m), clean_mask(m))


@pytest.mark.parametrize(("holes", "specks"), [(0, 32), (16, 0), (1, 1), (40, 2), (200, 300)])
def test_clean_fast_equals_clean_at_any_sizes(holes: int, specks: int) -> None:
    rng = np.random.default_rng(holes + specks)
    for _ in range(10):
        m = rng.random((60, 70)) < rng.uniform(0.1, 0.95)
        want = clean_mask(m, max_hole_area=holes, min_area=specks)
        assert np.array_equal(clean_mask_fast(m, max_hole_area=holes, min_area=specks), want)


def test_bridges_round_in_box_coordinates() -> None:
    """A line's half-way pixels round half to even in the coordinates of the box, not of the
    padded label image: the same pixels as before the padding."""
    ends = np.array([[0, 3, 12, 4], [2, 0, 3, 8], [5, 5, 9, 6]], dtype=np.intp)
    labels = _blank_labels(np.zeros((14, 10), np.uint8))
    _draw_segments(labels, ends, 0)
    want = np.full((14, 10), -2, dtype=np.int32)
    for k, (a0, a1, b0, b1) in enumerate(ends):
        n = max(abs(b0 - a0), abs(b1 - a1))
        t = np.arange(n + 1) / max(n, 1)
        rows = np.rint(a0 + t * (b0 - a0)).astype(np.intp)
        cols = np.rint(a1 + t * (b1 - a1)).astype(np.intp)
        want[rows, cols] = k
    assert np.array_equal(labels[1:-1, 1:-1], want)


def test_growth_reaches_the_foreground_breadth_first() -> None:
    fg = np.zeros((5, 7), np.uint8)
    fg[1:4, :] = 1
    labels = _blank_labels(fg)
    labels[2 + 1, 0 + 1] = 0  # sources, padded coordinates
    labels[2 + 1, 6 + 1] = 1
    labels[0 + 1, 3 + 1] = 2  # off the mask: grows, but is not returned
    box, full, element = _grow(labels, fg, 10, 20, 100)
    assert len(box) == fg.sum() and set(box) == set(np.flatnonzero(fg))
    assert np.array_equal(full, (box // 7 + 10) * 100 + box % 7 + 20)
    got = np.full(fg.size, -1)
    got[box] = element
    assert list(got.reshape(fg.shape)[2]) == [0, 0, 2, 2, 2, 1, 1]
