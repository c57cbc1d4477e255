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
``--model FILE`` scores another model file in the ``model`` rows (a retrained or candidate
network, beside the same R101 and ground-truth rows). ``--all`` scores the whole dev split
instead (training pictures included: not a measurement of how the model does on pictures it
never saw).

``--errors`` prints, instead, where the model's mask is wrong, per set, on the held-out pictures
and on the training ones: the mask IoU at probability thresholds 0.3–0.7 (the file's is 0.5),
and the shares of the union that are false cable and missed cable within 2 px of the true
mask's edge ("near": the outline) and further from it ("far": whole structures). A model that
is no better on its training pictures than on held-out ones is short of capacity, not data;
errors on the outline are the resolution's, far ones the network's judgement.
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


THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7)
NEAR_PX = 2.0


def mask_errors(data: Path, model_file: Path | None = None) -> None:
    """Print IoU by threshold and the near / far error shares per set (``--errors``)."""
    import cv2

    from perception.image.masks import clean_mask
    from perception.image.segmenter import load_segmenter
    from service.cli.segmenter import dev_pairs

    model = load_segmenter(model_file)
    train, held = split_holdout(dev_pairs(data), HOLDOUT)
    print(
        f"{'pictures':<9} {'set':<5} "
        + " ".join(f"{'IoU@' + str(t):>7}" for t in THRESHOLDS)
        + f"  {'FP near':>7} {'FP far':>6} {'FN near':>7} {'FN far':>6}"
    )
    for label, pairs in (("held out", held), ("trained", train)):
        counts: dict[str, np.ndarray] = {}
        for pair in pairs:
            prob = model.probabilities(pair.image)
            truth = pair.mask > 0
            row = counts.setdefault(pair.group, np.zeros(len(THRESHOLDS) * 3 + 5))
            for k, t in enumerate(THRESHOLDS):
                m = clean_mask(prob >= t)
                row[3 * k : 3 * k + 3] += [
                    (m & truth).sum(),
                    (m & ~truth).sum(),
                    (~m & truth).sum(),
                ]
            m = model(pair.image) > 0  # as the file's threshold gives it
            outside = cv2.distanceTransform((~truth).astype(np.uint8), cv2.DIST_L2, 3)
            inside = cv2.distanceTransform(truth.astype(np.uint8), cv2.DIST_L2, 3)
            false, missed = m & ~truth, ~m & truth
            row[-5:] += [
                (m | truth).sum(),
                (false & (outside <= NEAR_PX)).sum(),
                (false & (outside > NEAR_PX)).sum(),
                (missed & (inside <= NEAR_PX)).sum(),
                (missed & (inside > NEAR_PX)).sum(),
            ]
        for group, row in counts.items():
            ious = [row[3 * k] / row[3 * k : 3 * k + 3].sum() for k in range(len(THRESHOLDS))]
            union, *shares = row[-5:]
            print(
                f"{label:<9} {group:<5} "
                + " ".join(f"{iou:>7.3f}" for iou in ious)
                + "  "
                + " ".join(
                    f"{v / union:>{w}.3f}" for v, w in zip(shares, (7, 6, 7, 6), strict=True)
                )
            )


def main() -> None:
    logging.getLogger("perception.evaluation.datasets").setLevel(logging.ERROR)  # the links
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--all", action="store_true", help="the whole dev split (not held out)")
    parser.add_argument(
        "--errors", action="store_true", help="where the mask is wrong, held out and trained on"
    )
    parser.add_argument(
        "--model", type=Path, metavar="FILE", help="score this ONNX file instead of the shipped one"
    )
    args = parser.parse_args()
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")) / "cvf-dlo"
    if args.errors:
        mask_errors(data, args.model)
        return
    scope = "whole dev split (training pictures included)" if args.all else "held-out pictures"
    which = "the shipped model" if args.model is None else str(args.model)
    print(f"Loom cable segmenter ({which}), {scope}; threads: onnxruntime default")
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
                model = args.model if source == "model" else None
                masks = (
                    evaluate_masks(name, root, mask=source, model=model) if source != "gt" else None
                )
                inst = evaluate_instances(name, root, mask=source, model=model)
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
