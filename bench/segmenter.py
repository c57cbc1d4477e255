"""Benchmark: Loom's shipped cable segmenter (``--mask model``) beside the authors' DeepLabv3+.

Run: ``.venv/bin/python bench/segmenter.py`` (``LOOM_DATA``, default ``../shared/data``).

The shipped model learnt from the dev split except every fifth picture of each set (the
held-out fifth, ``loom segmenter train --holdout 0.2``; the split is by name, so it is the same
here). Rows are scored on those held-out pictures only, through folders of links that keep
each set's layout, with the same functions as ``loom eval masks`` and ``loom eval instances``:
mask IoU pooled over the pictures, the mask's milliseconds per picture (the median of one run
each, after a warm-up: as the peers are timed), and the instance pipeline's PQ_dlo / PQ on the
model's masks, on the R101 masks and on the ground truth. The anchors are the issue's targets
and the R101 figures (mask IoU 0.82 EWD, 0.81 BWH; PQ_dlo 65.2 / 57.5 on the whole dev split).
``--all`` scores the whole dev split instead (training pictures included: not a measurement of
how the model does on pictures it never saw).
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from perception.image.segmenter.composite import Pair  # noqa: E402
from perception.image.segmenter.pairs import split_holdout  # noqa: E402
from service.cli.eval.instances import evaluate_instances  # noqa: E402
from service.cli.eval.masks import evaluate_masks  # noqa: E402

#: (set, folder, picture folders to subset, mask sources to compare, IoU target, PQ_dlo target)
SETS = [
    ("ewd", "EWD", ("test_imgs",), ("model", "r101"), 0.90, 80.0),
    ("bwh", "BWH", ("imgs",), ("model", "r101"), 0.90, 70.0),
    (
        "sbhc",
        "SBHC",
        ("S1/images", "S2/images", "S3/images"),
        ("model", "color-authors"),
        0.95,
        None,
    ),
    ("labd", "LABD_Syn", ("imgs",), ("model",), None, None),
]
HOLDOUT = 0.2


def held_out_copy(name: str, root: Path, picture_dirs: tuple[str, ...], into: Path) -> Path:
    """``root`` as links, its picture folders holding only the held-out pictures."""
    from perception.evaluation.datasets import open_dataset

    names = open_dataset(name, root).names
    empty = np.zeros((1, 1, 3), np.uint8)  # the split reads names and sets only
    _, held = split_holdout([Pair(n, empty, empty[..., 0] > 0, name) for n in names], HOLDOUT)
    keep = {p.name for p in held}
    target = into / root.name
    for entry in root.rglob("*"):
        rel = entry.relative_to(root)
        if entry.is_dir():
            continue
        folder = str(rel.parent)
        if folder in picture_dirs:
            stem = entry.stem if name != "sbhc" else f"{rel.parts[0]}_{entry.stem}"
            if stem not in keep:
                continue
        (target / rel.parent).mkdir(parents=True, exist_ok=True)
        (target / rel).symlink_to(entry)
    return target


def main() -> None:
    logging.getLogger("perception.evaluation.datasets").setLevel(logging.ERROR)  # the links
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--all", action="store_true", help="the whole dev split (not held out)")
    args = parser.parse_args()
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")) / "cvf-dlo"
    scope = "whole dev split (training pictures included)" if args.all else "held-out pictures"
    print(f"Loom cable segmenter, {scope}; threads: onnxruntime default")
    print(
        f"{'set':<5} {'mask':<13} {'imgs':>4} {'IoU':>6} {'mask ms':>7} {'PQ_dlo':>7} {'PQ':>6}"
        f" {'inst ms':>7}   {'target IoU / PQ_dlo':>19}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for name, folder, pictures, sources, iou_target, pq_target in SETS:
            root = data / folder
            if not root.is_dir():
                print(f"{name:<5} (no data at {root})")
                continue
            if not args.all:
                root = held_out_copy(name, root, pictures, Path(tmp))
            for source in (*sources, "gt"):
                masks = evaluate_masks(name, root, mask=source) if source != "gt" else None
                inst = evaluate_instances(name, root, mask=source)
                target = "" if source != "model" else f"{iou_target or '—'} / {pq_target or '—'}"
                iou = "—" if masks is None else f"{masks['mask_iou']:.3f}"
                ms = "—" if masks is None else f"{masks['ms_per_image_median']:.1f}"
                print(
                    f"{name:<5} {source:<13} {inst['images']:>4} {iou:>6} {ms:>7} "
                    f"{100 * inst['pq_dlo']:>7.2f} {100 * inst['pq']:>6.2f} "
                    f"{statistics.median(p['ms'] for p in inst['per_image']):>7.1f}   {target:>19}"
                )


if __name__ == "__main__":
    main()
