"""``loom segmenter train`` and ``loom segmenter masks``: a station's own cable segmenter.

``train`` learns from image/mask folders (a station's) and/or the dev split's sets
(``--datasets``, what ``make segmenter`` builds the shipped model from), holds a fraction of
each set out, scores it at the end and writes one ONNX file that inference reads without
torch. ``masks`` makes training masks from a station's empty-table picture by background
subtraction, so a station can retrain without drawing a mask: the model then also works once
the lighting or the table changes, which background subtraction itself does not.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from schemas.errors import LoomError
from service.cli.args import whole_number
from service.cli.files import FileProblem
from service.settings import Settings

__all__ = ["DEV_SETS", "add_parsers", "dev_pairs", "held_out_scores", "run"]

#: The dev split's sets the shipped model learns from: (loader name, folder under ``cvf-dlo``).
DEV_SETS = (("bwh", "BWH"), ("ewd", "EWD"), ("sbhc", "SBHC"), ("labd", "LABD_Syn"))
_positive = whole_number(1)
_seed = whole_number(0)


def add_parsers(commands: Any) -> None:
    """``loom segmenter train|masks``."""
    seg = commands.add_parser("segmenter", help="train Loom's cable segmenter on your images")
    sub = seg.add_subparsers(dest="action", required=True)
    train = sub.add_parser(
        "train",
        help="image/mask pairs -> a cable segmenter (ONNX)",
        description="Train the cable segmenter (needs the training extra: "
        "pip install -e '.[train]'). Deterministic for the same --seed, --threads and --precision.",
    )
    train.add_argument("--images", type=Path, metavar="DIR", help="the pictures")
    train.add_argument(
        "--masks", type=Path, metavar="DIR", help="their masks, same file stems (0/255)"
    )
    train.add_argument(
        "--datasets",
        type=Path,
        metavar="CVF_DLO",
        help="also the dev split's BWH, EWD, SBHC, LABD_Syn under this folder "
        "($LOOM_DATA/cvf-dlo; what make segmenter uses)",
    )
    train.add_argument(
        "--init",
        choices=("default", "scratch"),
        default="default",
        help="start from the shipped model (default) or from random weights",
    )
    train.add_argument(
        "--epochs", type=_positive, default=10, metavar="N", help="passes (default 10)"
    )
    train.add_argument(
        "--crops-per-image",
        type=_positive,
        default=8,
        metavar="N",
        help="random crops of each picture an epoch (default 8)",
    )
    train.add_argument(
        "--holdout",
        type=_fraction,
        default=0.2,
        metavar="F",
        help="fraction of each set held out and scored at the end (default 0.2)",
    )
    train.add_argument(
        "--width",
        type=_positive,
        metavar="C",
        help="channels at 1/2 resolution, with --init scratch (default 16; --init default "
        "keeps the shipped model's)",
    )
    train.add_argument("--seed", type=_seed, default=0, metavar="S", help="random seed (default 0)")
    train.add_argument(
        "--threads",
        type=_positive,
        metavar="N",
        help="torch threads (default: LOOM_SEGMENTER_THREADS, else all cores)",
    )
    train.add_argument(
        "--precision",
        choices=("auto", "bf16", "fp32"),
        default="fp32",
        help="the forward pass in float32 (default: what the shipped model was trained in) or "
        "bfloat16 (about 1.4x as fast where the CPU has AVX-512); auto: bf16 where the CPU runs "
        "it natively",
    )
    train.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="MODEL.onnx",
        help="the model to write (use it with --mask model --model MODEL.onnx)",
    )
    train.add_argument("--json", action="store_true", help="print the record as JSON")
    train.set_defaults(usage_error=train.error)

    masks = sub.add_parser(
        "masks", help="training masks by background subtraction (a station's empty table)"
    )
    masks.add_argument(
        "--images", type=Path, required=True, metavar="DIR", help="the station's pictures"
    )
    masks.add_argument(
        "--background",
        type=Path,
        required=True,
        metavar="B.png",
        help="the station's empty table, same size as the pictures",
    )
    masks.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="DIR",
        help="folder for the masks (0/255 PNG, one per picture, same stem)",
    )


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number within [0, 1), got {text!r}") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"expected a number within [0, 1), got {text!r}")
    return value


def run(args: argparse.Namespace, settings: Settings) -> None:
    """Dispatch ``loom segmenter ACTION``."""
    if args.action == "train":
        _train(args, settings)
    else:
        _masks(args, settings)


def _train(args: argparse.Namespace, settings: Settings) -> None:
    from perception.image.segmenter.pairs import folder_pairs, split_holdout

    if (args.images is None) != (args.masks is None):
        args.usage_error("--images and --masks go together")
    if args.images is None and args.datasets is None:
        args.usage_error("name the pictures: --images DIR --masks DIR, and/or --datasets DIR")
    torch_missing = _torch_missing()
    if torch_missing:
        raise FileProblem(torch_missing, field="init")
    pairs = []
    if args.images is not None:
        pairs += folder_pairs(args.images, args.masks, max_pixels=settings.max_pixels)
    if args.datasets is not None:
        pairs += dev_pairs(args.datasets)
    train, held = split_holdout(pairs, args.holdout)
    threads = args.threads or settings.segmenter_threads
    init, init_name = _init_weights(args.init)
    if init is not None and args.width is not None and args.width != init_width(init):
        args.usage_error(
            f"--width {args.width}: the shipped model has width {init_width(init)}; "
            "a new width needs --init scratch"
        )
    record = _fit_and_export(args, train, held, threads, init, init_name)
    _print_record(record, args.output, json_out=args.json, stream=sys.stdout)


def _fit_and_export(
    args: argparse.Namespace,
    train: list[Any],
    held: list[Any],
    threads: int | None,
    init: Any,
    init_name: str,
) -> dict[str, Any]:
    from perception.image.model import OnnxMaskModel
    from perception.image.segmenter.training import (
        TrainConfig,
        bf16_supported,
        export_onnx,
        train_segmenter,
    )

    precision = args.precision
    if precision == "auto":
        precision = "bf16" if bf16_supported() else "fp32"
    elif precision == "bf16" and not bf16_supported():
        print(
            "warning: this CPU has no native bfloat16: --precision bf16 is emulated, slower "
            "than fp32 (the weights are as deterministic)",
            file=sys.stderr,
        )
    config = TrainConfig(
        precision=precision,
        epochs=args.epochs,
        crops_per_image=args.crops_per_image,
        seed=args.seed,
        threads=threads,
        width=init_width(init) if init is not None else (args.width or 16),
    )
    started = time.monotonic()
    model = train_segmenter(train, config, init=init, progress=_progress(sys.stderr, started))
    minutes = (time.monotonic() - started) / 60
    sets = sorted({p.group for p in train})
    record: dict[str, Any] = {
        "init": init_name,
        "train_images": len(train),
        "held_out_images": len(held),
        "sets": sets,
        "minutes": round(minutes, 1),
    }
    export_onnx(model, args.output, record=record)
    if held:  # scored as shipped: the exported file, its resizing and its clean-up
        masker = OnnxMaskModel(args.output, threads=threads)
        record["held_out"] = held_out_scores(masker, held)
        export_onnx(model, args.output, record=record)
    return record


def held_out_scores(masker: Any, pairs: Sequence[Any]) -> dict[str, Any]:
    """Mask IoU of ``masker`` on ``pairs``, pooled over all and per set (``loom eval masks``'s)."""
    from perception.evaluation.metrics import MaskOverlap, mask_overlap

    per_set: dict[str, tuple[MaskOverlap, int]] = {}
    for pair in pairs:
        overlap = mask_overlap(masker(pair.image, allow_empty=True), pair.mask)
        total, count = per_set.get(pair.group, (MaskOverlap(), 0))
        per_set[pair.group] = (total + overlap, count + 1)
    everything = sum((total for total, _ in per_set.values()), MaskOverlap())
    return {
        "mask_iou": everything.iou,
        "images": len(pairs),
        "per_set": {g: {"mask_iou": t.iou, "images": n} for g, (t, n) in sorted(per_set.items())},
    }


def dev_pairs(cvf_dlo: Path, *, sets: Sequence[tuple[str, str]] = DEV_SETS) -> list[Any]:
    """The pictures and ground-truth masks of the CVF-DLO sets under ``cvf_dlo``."""
    import numpy as np

    from perception.evaluation.datasets import open_dataset
    from perception.image.segmenter.composite import Pair

    return [
        Pair(sample.name, np.asarray(sample.image), np.asarray(sample.gt_mask), name)
        for name, folder in sets
        for sample in open_dataset(name, cvf_dlo / folder)
    ]


def _init_weights(init: str) -> tuple[Any, str]:
    if init == "scratch":
        return None, "scratch"
    import onnx

    from perception.image.segmenter import DEFAULT_MODEL
    from perception.image.segmenter.metadata import WEIGHTS_KEY
    from perception.image.segmenter.training import unpack_weights

    if not DEFAULT_MODEL.is_file():
        raise FileProblem(
            f"--init default: the shipped model {DEFAULT_MODEL} is missing; use --init scratch",
            field="init",
        )
    props = {p.key: p.value for p in onnx.load(str(DEFAULT_MODEL)).metadata_props}
    return unpack_weights(props[WEIGHTS_KEY]), f"default ({DEFAULT_MODEL.name})"


def init_width(weights: dict[str, Any]) -> int:
    """The width of a :class:`CableNet` from its weights: the stem's output channels."""
    return int(weights["stem.0.0.weight"].shape[0])


def _torch_missing() -> str:
    try:
        import onnx  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        return (
            f"training needs the training extra ({exc.name} is not installed): "
            "pip install -e '.[train]'"
        )
    return ""


def _progress(stream: TextIO, started: float) -> Any:
    def show(step: int, steps: int, loss: float) -> None:
        if step % 10 and step != steps:
            return
        width = 30
        filled = int(width * step / steps)
        elapsed = time.monotonic() - started
        left = elapsed / step * (steps - step)
        stream.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] step {step}/{steps} "
            f"loss {loss:.3f}  {elapsed / 60:.1f} min, {left / 60:.1f} min left "
        )
        if step == steps:
            stream.write("\n")
        stream.flush()

    return show


def _print_record(record: dict[str, Any], output: Path, *, json_out: bool, stream: TextIO) -> None:
    if json_out:
        stream.write(json.dumps({"output": str(output), **record}, indent=2) + "\n")
        return
    stream.write(f"wrote {output} ({record['train_images']} pictures, {record['minutes']} min)\n")
    held = record.get("held_out")
    if held:
        stream.write(f"held-out mask IoU {held['mask_iou']:.3f} over {held['images']} pictures\n")
        for name, scores in sorted(held["per_set"].items()):
            stream.write(f"  {name:<12} {scores['mask_iou']:.3f}  ({scores['images']})\n")


def _masks(args: argparse.Namespace, settings: Settings) -> None:
    import cv2

    from perception.image.masks import background_mask

    background = _read(args.background, "background", settings)
    if not args.images.is_dir():
        raise FileProblem(f"{args.images} is not a folder", field="images")
    args.output.mkdir(parents=True, exist_ok=True)
    written = 0
    for path in sorted(args.images.iterdir()):
        if path.suffix.lower() not in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
            continue
        image = _read(path, "images", settings)
        if image.shape[:2] != background.shape[:2]:
            raise FileProblem(
                f"{path} is {image.shape[1]}×{image.shape[0]} but the background is "
                f"{background.shape[1]}×{background.shape[0]}",
                field="images",
            )
        mask = background_mask(image, background, allow_empty=True)
        cv2.imwrite(str(args.output / f"{path.stem}.png"), mask.astype("uint8") * 255)
        written += 1
        if not mask.any():
            sys.stderr.write(f"warning: {path.name}: nothing differs from the background\n")
    if not written:
        raise FileProblem(f"{args.images} holds no image", field="images")
    sys.stdout.write(f"wrote {written} masks to {args.output}\n")


def _read(path: Path, field: str, settings: Settings) -> Any:
    from perception.image.io import read_image

    try:
        return read_image(path, field=field, max_pixels=settings.max_pixels)
    except LoomError as exc:  # unreadable, not an image, too large: say which file
        raise FileProblem(f"{path}: {exc.message}", field=field) from exc
