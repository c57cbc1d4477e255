"""Benchmark: the 2D graph (mask → skeleton tree, px) on the 20 real harness masks of GNN_DMLO.

Run: ``.venv/bin/python bench/real_masks.py``.

No labels ship with these masks (640×480, real automotive harnesses before and after
manipulation), so this prints what the graph is, per mask: leaves, loop cuts (leaves the
MST made where cables overlap in the image, flagged as ``loose_ends``), branch nodes by
degree, segments, the share of the harness's skeleton pixels the segments cover, and the
time. ``tests/perception/test_skeleton_tree.py`` asserts the properties (every leaf a skeleton
end or a flagged cut, degrees = segment counts, coverage ≥ 95 %).
"""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from perception.image.io import read_mask  # noqa: E402
from perception.stereo.tree import skeleton_tree  # noqa: E402


def main() -> None:
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
    folder = data / "gnn-dmlo" / "masks"
    paths = sorted(folder.glob("*.png"))
    if not paths:
        sys.exit(f"no masks in {folder} (set LOOM_DATA)")
    print(
        f"{'mask':<20} {'leaves':>6} {'cuts':>5} {'branch (degree: n)':<22} "
        f"{'segs':>5} {'cover':>6} {'ms':>6}"
    )
    for path in paths:
        mask = read_mask(path)
        clock = time.perf_counter()
        tree = skeleton_tree(mask)
        ms = 1e3 * (time.perf_counter() - clock)
        degrees = Counter(d for d in tree.degree().values() if d >= 3)
        branch = " ".join(f"{d}:{n}" for d, n in sorted(degrees.items()))
        cover = tree.covered_pixels() / tree.tree_pixels
        print(
            f"{path.name:<20} {len(tree.leaves):>6} {len(tree.loose_ends):>5} {branch:<22} "
            f"{len(tree.segments):>5} {100 * cover:>5.1f}% {ms:>6.1f}"
        )


if __name__ == "__main__":
    main()
