"""Benchmark: one image → DLO instances on the CVF-DLO data (dev split), beside the anchors.

Run: ``.venv/bin/python bench/instances.py`` (``LOOM_DATA``, default ``../shared/data``).

For each row it runs ``loom eval instances`` (the same function) with both methods, the
faithful CVF-DLO pipeline and Loom's (``--method faithful|loom``), one after the other on
the same machine, and prints DICE, PQ_dlo (the authors' evaluation), standard PQ and the
median over images of each image's fastest of 3 runs in milliseconds (mask in → routes out,
after one warm-up; ``--repeat 3``: other work on a shared machine only slows runs), with the paper's
Table II PQ_dlo, the authors' code measured here and mBEST's code measured here (issue 8's
anchors; ``../shared/docs/ANCHORS.md``). ``mask ms`` is the mask source's own time per image
(one run; for the shipped mask files their reading, for ``model`` the cable segmenter).

Beside the rows on the authors' DeepLabv3+ R101 masks are the rows on Loom's own cable
segmenter (``--mask model``, the shipped ONNX file); where it cannot be loaded (not shipped
yet, or onnxruntime missing) the row says so and the benchmark goes on.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from schemas.errors import LoomError  # noqa: E402
from service.cli.eval.instances import evaluate_instances  # noqa: E402

#: Timings per image; the fastest is kept (``loom eval instances --repeat``).
REPEAT = 3

#: mBEST (minimal bending energy) code run on held-back images (issue 8): PQ_dlo, PQ, ms
MBEST = {"sbhc": (97.55, 98.75, 24.7), "ewd": (71.8, 75.6, 13.4), "bwh": (36.1, 40.9, 26.5)}

#: (set, folder, mask, paper PQ_dlo, authors' code here: PQ_dlo, PQ, ms, mBEST here)
ROWS = [
    ("sbhc", "SBHC", "color", 96.69, (89.62, 94.6, 32.8), MBEST["sbhc"]),
    ("sbhc", "SBHC", "color-authors", 96.69, (89.62, 94.6, 32.8), MBEST["sbhc"]),
    ("sbhc", "SBHC", "gt", None, (83.93, 88.4, 37.7), None),
    ("ewd", "EWD", "gt", 80.45, (79.88, 87.1, 13.1), MBEST["ewd"]),
    ("ewd", "EWD", "r101", 65.31, None, None),
    ("ewd", "EWD", "model", None, None, None),
    ("bwh", "BWH", "gt", 71.87, (70.20, 76.0, 34.0), MBEST["bwh"]),
    ("bwh", "BWH", "r101", 59.40, None, None),
    ("bwh", "BWH", "model", None, None, None),
]


def _triple(anchor: tuple[float, float, float] | None) -> str:
    return "—" if anchor is None else f"{anchor[0]:.2f} / {anchor[1]:.1f} / {anchor[2]:.1f}"


def main() -> None:
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")) / "cvf-dlo"
    header = (
        f"{'set':<5} {'mask':<13} {'method':<8} {'imgs':>4} {'DICE':>6} {'PQ_dlo':>7} "
        f"{'PQ':>6} {'ms':>6} {'mask ms':>7}"
        f"   {'paper PQ_dlo':>12}   {'authors code here PQ_dlo/PQ/ms':>31}"
        f"   {'mBEST here PQ_dlo/PQ/ms':>24}"
    )
    print(header)
    print("-" * len(header))
    for name, folder, mask, paper, code, mbest in ROWS:
        root = data / folder
        if not root.is_dir():
            print(f"{name:<5} {mask:<13} (no data at {root})")
            continue
        anchor = "—" if paper is None else f"{paper:.2f}"
        here, peer = _triple(code), _triple(mbest)
        for method in ("faithful", "loom"):
            try:
                r = evaluate_instances(name, root, mask=mask, method=method, repeat=REPEAT)
            except (LoomError, ImportError, OSError) as exc:
                if mask != "model":
                    raise
                print(f"{name:<5} {mask:<13} model not shipped ({exc})", flush=True)
                break
            print(
                f"{name:<5} {mask:<13} {method:<8} {r['images']:>4} {100 * r['dice']:>6.2f} "
                f"{100 * r['pq_dlo']:>7.2f} {100 * r['pq']:>6.2f} "
                f"{r['ms_per_image_median']:>6.1f} {r['mask_ms_per_image_median']:>7.1f}"
                f"   {anchor:>12}   {here:>31}   {peer:>24}",
                flush=True,
            )


if __name__ == "__main__":
    main()
