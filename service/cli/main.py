"""The ``loom`` command line.

``loom serve`` runs the service; ``loom topology show|uniqueness|convert``
reads a design (our JSON, KBL, VEC or trackDLO, detected by content);
``loom match`` says which observed segment is which design segment (from an observed
graph, or from a stereo sample); ``loom synth`` makes stereo samples of a design and
``loom graph`` the observed graph of one; ``loom eval`` measures a pipeline; ``loom segmenter``
trains the cable segmenter on a station's own pictures.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from schemas.errors import LoomError
from service.cli import scene as cli_scene
from service.cli import segmenter as cli_segmenter
from service.cli import stereo as cli_stereo
from service.cli.args import require_folder, tolerance, whole_number
from service.cli.eval.masks import MASK_CHOICES
from service.cli.output import print_error
from service.jobs.requests import BRANCHED, MATCH_VIEWS, MAX_HIDDEN, VIEWS, K
from service.settings import Settings, get_settings
from service.version import VERSION

__all__ = ["main"]


_tolerance = tolerance
_count = whole_number(0)
_XSD_HELP = "folder of KBL/VEC XSDs to validate against (LOOM_XSD_DIR)"
_FILE_HELP = "the design: Loom JSON, KBL, VEC or trackDLO (detected by content)"
_DESCRIPTION = (
    "Loom tells which segment of a wire harness a camera sees is which branch of the "
    "harness's design: it reads and scores designs (Loom JSON, KBL, VEC, trackDLO), matches "
    "observed graphs and stereo samples to them, evaluates the pipelines on public data and "
    "runs the HTTP service."
)
_EPILOG = "Run 'loom COMMAND -h' for a command's options; README.md has a walk-through."


def _parser() -> argparse.ArgumentParser:
    """The ``loom`` argument parser: one builder per command group, in ``loom -h`` order."""
    parser = argparse.ArgumentParser(prog="loom", description=_DESCRIPTION, epilog=_EPILOG)
    parser.add_argument("--version", action="version", version=f"loom {VERSION}")
    commands = parser.add_subparsers(dest="command", required=True)
    _add_serve(commands)
    _add_topology(commands)
    _add_match(commands)
    _add_eval(commands)
    cli_stereo.add_parsers(commands)
    cli_segmenter.add_parsers(commands)
    return parser


def _add_serve(commands: Any) -> None:
    """``loom serve``."""
    serve = commands.add_parser("serve", help="run the HTTP service (OpenAPI at /docs)")
    serve.add_argument(
        "--host",
        help="interface to bind (LOOM_HOST, default 127.0.0.1: this machine only); 0.0.0.0 "
        "for stations on other hosts, then set LOOM_API_KEYS",
    )
    serve.add_argument("--port", type=int, help="port (LOOM_PORT, default 8000)")
    serve.add_argument("--database-url", help="SQLAlchemy URL (LOOM_DATABASE_URL)")
    serve.add_argument("--data-dir", type=Path, help="embedded database folder (LOOM_DATA_DIR)")


def _add_topology(commands: Any) -> None:
    """``loom topology show|uniqueness|convert``."""
    topology = commands.add_parser("topology", help="read and score harness designs")
    sub = topology.add_subparsers(dest="action", required=True)

    show = sub.add_parser("show", help="counts of a design")
    show.add_argument("file", type=Path, help=_FILE_HELP)
    show.add_argument("--json", action="store_true", help="print JSON")
    show.add_argument("--xsd-dir", type=Path, help=_XSD_HELP)

    uniq = sub.add_parser("uniqueness", help="topological (and feature-aware) uniqueness")
    uniq.add_argument("file", type=Path, help=_FILE_HELP)
    uniq.add_argument("--length-tol", type=_tolerance, metavar="M", help="absolute, metres")
    uniq.add_argument("--length-rel-tol", type=_tolerance, metavar="R", help="relative, fraction")
    uniq.add_argument("--diameter-tol", type=_tolerance, metavar="M", help="absolute, metres")
    uniq.add_argument("--json", action="store_true", help="print JSON")
    uniq.add_argument("--xsd-dir", type=Path, help=_XSD_HELP)

    convert = sub.add_parser("convert", help="write a design as Loom JSON (metres)")
    convert.add_argument("file", type=Path, help=_FILE_HELP)
    convert.add_argument(
        "-o", "--output", type=Path, required=True, metavar="OUT.json", help="the Loom JSON"
    )
    convert.add_argument("--xsd-dir", type=Path, help=_XSD_HELP)


def _add_match(commands: Any) -> None:
    """``loom match`` (its defaults and lower limits: :mod:`service.jobs.requests`)."""
    match = commands.add_parser("match", help="which observed segment is which design segment")
    match.add_argument("--topology", type=Path, required=True, help="design: JSON, KBL, VEC")
    observed = match.add_mutually_exclusive_group(required=True)
    observed.add_argument(
        "--graph", type=Path, metavar="G.json", help="observed graph JSON (docs/MATCHING.md)"
    )
    observed.add_argument("--sample", type=Path, metavar="DIR", help="a stereo sample folder")
    match.add_argument(
        "--overlay", type=Path, metavar="OUT.png", help="with --sample: segments by design segment"
    )
    match.add_argument(
        "--k",
        type=whole_number(K.low),
        default=K.default,
        help=f"alternatives to rank (default {K.default})",
    )
    match.add_argument(
        "--enumerate", action="store_true", help="also list every solution (Algorithms 1-2)"
    )
    match.add_argument(
        "--limit", type=_count, default=100_000, help="most solutions --enumerate lists"
    )
    match.add_argument(
        "--view",
        choices=VIEWS,
        default="auto",
        help="auto: full view if the graph is the design as seen, else partial",
    )
    match.add_argument(
        "--max-hidden",
        type=whole_number(MAX_HIDDEN.low),
        default=MAX_HIDDEN.default,
        help="partial views: unseen-branch nodes one observed chain may pass "
        f"(default {MAX_HIDDEN.default})",
    )
    match.add_argument("--json", action="store_true", help="print JSON")
    match.add_argument("--xsd-dir", type=Path, help=_XSD_HELP)
    match.set_defaults(usage_error=match.error)


_MASK_HELP = (
    "color: Loom's colour rule; color-authors: the CVF-DLO authors' SBHC thresholds; "
    "r101, r50: the authors' DeepLabv3+ masks; model: Loom's cable segmenter (or --model)"
)


def _add_data_set(parser: argparse.ArgumentParser, *, mask_default: str | None) -> None:
    """``--dataset``, ``--root``, ``--mask`` and ``--model``: the options of both image evals."""
    parser.add_argument(
        "--dataset",
        required=True,
        choices=("bwh", "ewd", "sbhc", "labd"),
        help="which CVF-DLO set's layout --root has (README, section Data)",
    )
    parser.add_argument(
        "--root", required=True, type=Path, help="the data-set folder, e.g. $LOOM_DATA/cvf-dlo/BWH"
    )
    parser.add_argument(
        "--mask",
        default=mask_default,
        required=mask_default is None,
        choices=MASK_CHOICES,
        help=_MASK_HELP,
    )
    parser.add_argument(
        "--model",
        type=Path,
        metavar="FILE",
        help="with --mask model: an ONNX segmenter instead of the shipped one "
        "(threads: LOOM_SEGMENTER_THREADS)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(usage_error=parser.error)


def _add_eval(commands: Any) -> None:
    """``loom eval instances|masks|stereo|scene``."""
    evaluate = commands.add_parser("eval", help="evaluate a pipeline on a public data set")
    eval_sub = evaluate.add_subparsers(dest="action", required=True)
    inst = eval_sub.add_parser("instances", help="one image -> DLO instances (CVF-DLO)")
    _add_data_set(inst, mask_default="gt")
    inst.add_argument(
        "--branched",
        default="auto",
        choices=BRANCHED,
        help="auto (default): decided at each junction, crossing or bifurcation; yes / no: "
        "every image is / is not a branched harness",
    )
    inst.add_argument(
        "--method",
        default="loom",
        choices=("loom", "faithful"),
        help="Loom's pipeline (default) or the faithful CVF-DLO one",
    )
    inst.add_argument("--overlays", type=Path, metavar="OUTDIR", help="write PNG overlays here")
    inst.add_argument(
        "--repeat",
        type=whole_number(1),
        default=1,
        metavar="N",
        help="time each image N times and keep its fastest run (default 1)",
    )
    masks = eval_sub.add_parser(
        "masks", help="a mask source against the ground-truth masks (mask IoU, time)"
    )
    _add_data_set(masks, mask_default=None)
    cli_stereo.add_eval_parser(eval_sub)
    cli_scene.add_scene_eval_parser(eval_sub)


def _settings(args: argparse.Namespace) -> Settings:
    settings = get_settings()
    updates = {
        key: value
        for key, value in (
            ("host", getattr(args, "host", None)),
            ("port", getattr(args, "port", None)),
            ("database_url", getattr(args, "database_url", None)),
            ("data_dir", getattr(args, "data_dir", None)),
            ("xsd_dir", getattr(args, "xsd_dir", None)),
        )
        if value is not None
    }
    return Settings.model_validate({**settings.model_dump(), **updates}) if updates else settings


def _read(args: argparse.Namespace, settings: Settings) -> Any:
    from service.cli.files import read_topology_file

    return read_topology_file(args.file, settings=settings, option="file")


def _print_json(data: Any) -> None:
    print(json.dumps(data, indent=2))


def _show(args: argparse.Namespace, settings: Settings) -> None:
    from service.reports import summary_report

    report = summary_report(_read(args, settings))
    if args.json:
        _print_json(report.model_dump())
        return
    total = "unknown" if report.total_length_m is None else f"{report.total_length_m:.3f} m"
    print(f"{report.name} ({report.format})")
    print(
        f"  nodes     {report.nodes}  (leaves {report.leaves}, branches {report.branches}, "
        f"inliners {report.inliners})"
    )
    print(f"  segments  {report.segments}, total length {total}, cycles {report.cycles}")
    for warning in report.warnings:
        print(f"  warning: {warning}")


def _uniqueness(args: argparse.Namespace, settings: Settings) -> None:
    from graphs.uniqueness import Tolerances
    from service.reports import uniqueness_report

    tolerances = Tolerances(
        length_abs=args.length_tol, length_rel=args.length_rel_tol, diameter=args.diameter_tol
    )
    report = uniqueness_report(_read(args, settings), tolerances=tolerances)
    if args.json:
        _print_json(report.model_dump(exclude_none=True))
        return
    n = sum(len(o) for o in report.orbits)
    print(f"zeta           {report.zeta:.4f}  ({round(report.zeta * n)} of {n} segments unique)")
    print(f"automorphisms  {report.automorphisms}")
    for orbit in report.orbits:
        if len(orbit) > 1:
            print(f"  alike by topology: {', '.join(orbit)}")
    if report.zeta_feature is not None:
        print(f"zeta_feature   {report.zeta_feature:.4f}")
        for group in report.ambiguous or []:
            print(f"  alike within tolerance: {', '.join(group)}")
    for warning in report.warnings:
        print(f"warning: {warning}")


def _convert(args: argparse.Namespace, settings: Settings) -> None:
    imported = _read(args, settings)
    args.output.write_text(json.dumps(imported.topology.to_json_dict(), indent=2) + "\n")
    for warning in imported.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"wrote {args.output} ({len(imported.topology.segments)} segments)")


def _match(args: argparse.Namespace, settings: Settings) -> None:
    from graphs.cost import CostWeights
    from graphs.enumerate import iter_solutions
    from graphs.optimal import match
    from graphs.topology import build_topology
    from service.cli.files import read_graph_file, read_topology_file
    from service.cli.output import match_json
    from service.reports import match_report, noise_model, solution_cost

    if args.sample is not None:
        report, extras = cli_stereo.run_match(args, settings)
        if args.json:
            _print_json(match_json(report, **extras))
            return
        _print_match(report)
        for warning in extras["perception"]["warnings"]:
            print(f"  warning: {warning}")
        return
    imported = read_topology_file(args.topology, settings=settings, option="--topology")
    topology = build_topology(imported.topology)
    graph = read_graph_file(args.graph, settings=settings, option="--graph")
    from service.jobs.kinds.match import check_segments

    check_segments(
        settings.max_segments, design=len(topology.segments), observed=len(graph.segments)
    )
    view = MATCH_VIEWS[args.view]
    weights = CostWeights()
    result = match(
        topology,
        graph,
        k=args.k,
        partial=view,
        max_hidden=args.max_hidden,
        weights=weights,
        noise=noise_model(settings.length_tolerance_rel),
    )
    solutions = None
    if args.enumerate:
        scale = result.scale or 1.0
        solutions = [
            (s.pairs, solution_cost(topology, graph, s.pairs, scale=scale, weights=weights))
            for s in iter_solutions(topology, graph, limit=args.limit)
        ]
    report = match_report(result, solutions=solutions)
    if args.json:
        _print_json(match_json(report))
        return
    _print_match(report)


def _print_match(report: Any) -> None:
    view_text = "partial view" if report.partial else "full view"
    print(
        f"cost {report.cost:.4f}  ({view_text}; {report.solution_count} solutions; "
        f"margin {'none' if report.margin is None else f'{report.margin:.4f}'})"
    )
    if report.scale is not None:
        print(f"scale {report.scale:.2f} px/m")
    if report.verdict is not None:
        print(f"verdict {report.verdict}")
    for item in report.assignment:
        observed = item.observed if isinstance(item.observed, str) else " + ".join(item.observed)
        doubt = ""
        if item.sure is False and item.exchanges_with:
            doubt = f"  not sure: or {', '.join(item.exchanges_with)}"
        elif item.sure is False:  # no alternative within the noise: its length does not fit
            doubt = "  not sure: its length does not fit"
        print(f"  {item.segment:>12} -> {observed}{' (reversed)' if item.reversed else ''}{doubt}")
    if report.unmatched_segments:
        print(f"  not seen: {', '.join(report.unmatched_segments)}")
    from service.reports import describe_exchanges

    for i, alt in enumerate(report.alternatives, 1):
        print(f"alternative {i}: cost {alt.cost:.4f}, exchanges {describe_exchanges(report, alt)}")
    for i, sol in enumerate(report.solutions or [], 1):
        pairs = ", ".join(f"{a.segment}->{a.observed}" for a in sol.assignment)
        print(f"solution {i}: cost {sol.cost:.4f}: {pairs}")


def _data_set(args: argparse.Namespace) -> None:
    """Check what both image evals read before any work: the folder, ``--model`` with its mask."""
    if args.model is not None and args.mask != "model":
        args.usage_error(f"--model needs --mask model (got --mask {args.mask})")
    require_folder(args.root, "--root", "a data-set folder, e.g. $LOOM_DATA/cvf-dlo/BWH")


def _mask_name(args: argparse.Namespace) -> str:
    return f"{args.mask} mask" + ("" if args.model is None else f" {args.model}")


def _eval_instances(args: argparse.Namespace, settings: Settings) -> None:
    from service.cli.eval.instances import evaluate_instances, progress_bar

    _data_set(args)
    report = evaluate_instances(
        args.dataset,
        args.root,
        mask=args.mask,
        model=args.model,
        threads=settings.segmenter_threads,
        branched=args.branched,
        method=args.method,
        overlays=args.overlays,
        progress=progress_bar(sys.stderr),
        repeat=args.repeat,
    )
    if args.json:
        _print_json(report)
        return
    print(
        f"{args.dataset} ({_mask_name(args)}, branched {args.branched}): {report['images']} "
        f"images, {report['ms_per_image_median']:.1f} ms per image (median; the mask "
        f"{report['mask_ms_per_image_median']:.1f} ms)"
    )
    print(f"{'tier':<8} {'images':>6} {'PQ_dlo':>8} {'PQ':>8} {'DICE':>8}")
    rows = [*report["per_tier"].items(), ("all", report)]
    for tier, m in rows:
        print(
            f"{tier:<8} {m['images']:>6} {100 * m['pq_dlo']:>8.2f} {100 * m['pq']:>8.2f} "
            f"{100 * m['dice']:>8.2f}"
        )
    print(
        f"PQ over the whole set {100 * report['pq_pooled']:.2f} "
        f"(TP {report['tp']}, FP {report['fp']}, FN {report['fn']})"
    )


def _eval_masks(args: argparse.Namespace, settings: Settings) -> None:
    from service.cli.eval.instances import progress_bar
    from service.cli.eval.masks import evaluate_masks

    _data_set(args)
    report = evaluate_masks(
        args.dataset,
        args.root,
        mask=args.mask,
        model=args.model,
        threads=settings.segmenter_threads,
        progress=progress_bar(sys.stderr),
    )
    if args.json:
        _print_json(report)
        return
    print(
        f"{args.dataset} ({_mask_name(args)}): {report['images']} images, mask IoU "
        f"{report['mask_iou']:.4f} over the set (median per image "
        f"{report['mask_iou_median']:.4f}), {report['ms_per_image_median']:.1f} ms per image "
        "(median)"
    )


def _serve(args: argparse.Namespace, settings: Settings) -> None:
    import uvicorn

    from service.http.app import create_app

    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        timeout_graceful_shutdown=int(settings.request_timeout_s),
        access_log=False,  # Loom writes its own JSON access log, with request ids
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the process exit status (1 for a Loom error)."""
    args = _parser().parse_args(argv)
    if args.command == "match" and args.overlay is not None and args.sample is None:
        args.usage_error(
            "--overlay needs --sample: the overlay is drawn on the sample's image, and an "
            "observed graph (--graph) has none"
        )
    settings = _settings(args)
    handlers = {"show": _show, "uniqueness": _uniqueness, "convert": _convert}
    try:
        if args.command == "serve":
            _serve(args, settings)
        elif args.command == "match":
            _match(args, settings)
        elif args.command == "eval" and args.action == "scene":
            cli_scene.run_eval_scene(args, settings)
        elif args.command == "eval" and args.action == "stereo":
            cli_stereo.run_eval(args, settings)
        elif args.command == "eval" and args.action == "masks":
            _eval_masks(args, settings)
        elif args.command == "eval":
            _eval_instances(args, settings)
        elif args.command == "synth":
            cli_stereo.run_synth(args, settings)
        elif args.command == "graph":
            cli_stereo.run_graph(args, settings)
        elif args.command == "segmenter":
            cli_segmenter.run(args, settings)
        else:
            handlers[args.action](args, settings)
    except LoomError as exc:
        print_error(exc, sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
