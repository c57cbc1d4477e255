"""The stereo commands of ``loom``: ``synth``, ``graph``, ``match --sample``, ``eval stereo``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from service.cli.args import require_folder, whole_number
from service.cli.files import FileProblem
from service.settings import Settings

__all__ = ["add_eval_parser", "add_parsers", "run_eval", "run_graph", "run_match", "run_synth"]


_positive = whole_number(1)
_seed = whole_number(0)


def add_parsers(commands: Any) -> None:
    """``loom synth`` and ``loom graph``."""
    synth = commands.add_parser("synth", help="synthesize stereo samples of a harness design")
    synth.add_argument("--topology", type=Path, required=True, help="design: JSON, KBL, VEC")
    synth.add_argument("--seed", type=_seed, default=0, help="seed of the first sample")
    synth.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="folder to write sample_0000/, sample_0001/, ... into (about 9 MB each)",
    )
    synth.add_argument("--count", type=_positive, default=1, help="samples (default 1)")
    synth.add_argument("--partial", action="store_true", help="part of the harness out of frame")

    graph = commands.add_parser("graph", help="a stereo sample -> the observed graph (metres)")
    graph.add_argument(
        "--sample",
        type=Path,
        required=True,
        metavar="DIR",
        help="one sample folder: image.png, disparity.tiff or .png, calibration.json, "
        "background.png or mask.png (docs/STEREO.md)",
    )
    graph.add_argument(
        "--expected-leaves", type=_positive, metavar="N", help="prune to the design's leaf count"
    )
    graph.add_argument(
        "--overlay", type=Path, metavar="OUT.png", help="draw the graph on the sample's image"
    )
    graph.add_argument(
        "-o", "--output", type=Path, required=True, metavar="G.json", help="the graph, JSON"
    )


def add_eval_parser(eval_sub: Any) -> None:
    """``loom eval stereo``."""
    ev = eval_sub.add_parser("stereo", help="synthetic stereo samples -> matching accuracy")
    ev.add_argument("--topology", type=Path, required=True, help="design: JSON, KBL, VEC")
    ev.add_argument("--samples", type=_positive, default=20, help="samples to synthesize")
    ev.add_argument(
        "--seed",
        type=_seed,
        default=0,
        help="seed of the first synthesized sample; sample i uses seed + i (default 0)",
    )
    ev.add_argument("--partial", action="store_true", help="partial views")
    ev.add_argument("--root", type=Path, help="evaluate a saved set instead (loom synth --out)")
    ev.add_argument("--json", action="store_true", help="print JSON")


def _design(path: Path, settings: Settings):  # -> Topology
    from graphs.topology import build_topology
    from service.cli.files import read_topology_file

    imported = read_topology_file(path, settings=settings, option="--topology")
    return build_topology(imported.topology)


_SAMPLE = "a sample folder (image.png, disparity.tiff or disparity.png, calibration.json, ...)"


def _check_sample_folder(path: Path) -> None:
    """Say what is wrong with a folder that is not one sample, naming the files it lacks."""
    from perception.stereo.sample import FILE_NAMES

    def has(part: str, folder: Path = path) -> bool:
        return any((folder / name).is_file() for name in FILE_NAMES[part])

    if not any(has(part) for part in FILE_NAMES):
        samples = sorted(p for p in path.iterdir() if p.is_dir() and has("image", p))
        if samples:
            raise FileProblem(
                f"{path} is a folder of {len(samples)} samples, not one sample; give one, "
                f"e.g. --sample {samples[0]} (loom eval stereo --root takes the whole folder)",
                field="--sample",
            )
        raise FileProblem(f"{path} holds no sample; expected {_SAMPLE}", field="--sample")
    missing = [
        " or ".join(FILE_NAMES[part])
        for part in ("image", "disparity", "calibration")
        if not has(part)
    ]
    if not (has("background") or has("mask")):
        missing.append("background.png or mask.png")
    if missing:
        raise FileProblem(
            f"the sample {path} has no {'; no '.join(missing)} (docs/STEREO.md)",
            field="--sample",
        )


def _sample(path: Path, settings: Settings):  # -> StereoSample
    """The sample folder, its images refused above ``LOOM_MAX_PIXELS`` before decoding."""
    from perception.stereo.sample import read_sample

    _check_sample_folder(require_folder(path, "--sample", _SAMPLE))
    return read_sample(path, max_pixels=settings.max_pixels)


def _write_png(path: Path, image: Any) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise FileProblem(f"cannot write {path}", field="--overlay")


def run_synth(args: argparse.Namespace, settings: Settings) -> None:
    from perception.synthetic import SynthKnobs, write_synthetic_set
    from service.cli.eval.instances import progress_bar

    topology = _design(args.topology, settings)
    bar = progress_bar(sys.stderr)
    written = write_synthetic_set(
        topology,
        args.out,
        seed=args.seed,
        count=args.count,
        knobs=SynthKnobs(partial=args.partial),
        progress=lambda done, total, path: bar(done, total, Path(path).name),
    )
    bar(len(written), len(written), "done")  # the bar reports each sample as it starts
    print(f"{len(written)} sample(s) in {args.out}")


def run_graph(args: argparse.Namespace, settings: Settings) -> None:
    from perception.stereo.graph import stereo_graph
    from perception.stereo.match import graph_overlay

    sample = _sample(args.sample, settings)
    graph = stereo_graph(sample, expected_leaves=args.expected_leaves)
    doc = graph.spec.model_dump(by_alias=True, exclude_none=True)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(doc, indent=1) + "\n")
    if args.overlay is not None:
        _write_png(args.overlay, graph_overlay(sample.image, graph))
    tree = graph.tree
    print(
        f"{len(graph.spec.segments)} segments, {len(tree.leaves)} leaves, "
        f"{len(tree.branch_nodes)} branch nodes -> {args.output}"
    )
    for warning in graph.warnings:
        print(f"  warning: {warning}")


def run_match(args: argparse.Namespace, settings: Settings) -> tuple[Any, dict[str, Any]]:
    """``loom match --sample``: the report of ``loom match``, and what perception saw."""
    from perception.stereo.match import match_overlay, match_sample
    from service.reports import match_report, noise_model

    topology = _design(args.topology, settings)
    sample = _sample(args.sample, settings)
    view = {"auto": None, "full": False, "partial": True}[args.view]
    found = match_sample(
        topology,
        sample,
        k=args.k,
        partial=view,
        max_hidden=args.max_hidden,
        noise=noise_model(settings.length_tolerance_rel),
    )
    if args.overlay is not None:
        _write_png(args.overlay, match_overlay(sample.image, found))
    extras = {
        "observed_graph": found.graph.spec.model_dump(by_alias=True, exclude_none=True),
        "perception": {"warnings": list(found.graph.warnings), "timings_ms": found.timings_ms},
    }
    return match_report(found.result), extras


def run_eval(args: argparse.Namespace, settings: Settings) -> None:
    from service.cli.eval.instances import progress_bar
    from service.cli.eval.stereo import evaluate_stereo

    if args.root is not None:
        require_folder(args.root, "--root", "a folder of samples (loom synth --out)")
    topology = _design(args.topology, settings)
    report = evaluate_stereo(
        topology,
        samples=args.samples,
        seed=args.seed,
        partial=args.partial,
        root=args.root,
        progress=progress_bar(sys.stderr),
    )
    if args.json:
        print(json.dumps(report, indent=1))
        return
    err = report["length_error_mean_m"]
    fps = report["length_error_fps_mean_m"]
    ms = report["ms_per_sample_median"]
    print(
        f"{topology.name}: {report['samples']} samples{' (partial views)' if args.partial else ''}"
    )
    print(f"  accuracy          {100 * report['accuracy']:.1f} %   (anchor: paper 96.3 % on 54)")
    print(f"  segment accuracy  {100 * report['segment_accuracy']:.1f} %")
    if err is not None:
        print(f"  length error      {1000 * err:.1f} mm mean (FPS estimate {1000 * fps:.1f} mm)")
    if ms is not None:
        print(f"  time              {ms:.0f} ms per sample, median   (anchor: paper 3.37 s)")
    for failure in report["failures"][:10]:
        print(f"  {failure['sample']}: {failure['reason']}")
