"""``loom eval scene``: its arguments and the printing; the evaluation is
:mod:`service.cli.eval.scene` (kept apart so ``loom -h`` does not import the scene pipeline).

``loom eval scene --root DIR --design DIR [--surface ribbon|cylinder|none|MESHFILE]
[--principal-point file|center] [--no-refine] [--shuffle-masks SEED] [--pose-noise DEG,M SEED]
[--plot OUT.png] [--json]``

``--surface ribbon`` is a surface built from the design: for checking the pipeline, not a
measurement; a ribbon run warns on stderr (and in ``warnings`` of ``--json``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_scene_eval_parser", "pose_noise_argument", "run_eval_scene"]


def add_scene_eval_parser(eval_subparsers: Any) -> argparse.ArgumentParser:
    """Add ``scene`` to the ``loom eval`` sub-commands; returns its parser."""
    scene = eval_subparsers.add_parser(
        "scene", help="many views -> scene route network -> designed cables (CVF-DLO, LABD)"
    )
    scene.add_argument("--root", required=True, type=Path, help="e.g. …/cvf-dlo/LABD_Syn")
    scene.add_argument(
        "--design", required=True, type=Path, help="folder of W0x_y.json designed cables"
    )
    scene.add_argument(
        "--surface",
        default="cylinder",
        metavar="cylinder|none|MESHFILE|ribbon",
        help="laying surface: the README's cabin cylinder (default), none (triangulate across "
        "views), a mesh file (OBJ, PLY, STL, GLB, FBX), or design ribbons — ribbon is a surface "
        "built from the design: for checking the pipeline, not a measurement",
    )
    scene.add_argument(
        "--principal-point",
        default="center",
        choices=("file", "center"),
        help="from the pose file, or the image centre (LABD-Syn renders: center, default)",
    )
    scene.add_argument(
        "--ribbon-orientation",
        default="wall",
        choices=("wall", "radial"),
        help="design ribbons lie on the wall (default) or stand radially (docs/SCENES.md)",
    )
    scene.add_argument(
        "--no-refine",
        dest="refine",
        action="store_false",
        help="project onto a cylinder or mesh alone, without refining by triangulation",
    )
    scene.add_argument(
        "--shuffle-masks",
        type=int,
        metavar="SEED",
        help="control that must fail: give each view another view's mask (a derangement "
        "seeded by SEED); almost no cable may be identified",
    )
    scene.add_argument(
        "--pose-noise",
        nargs=2,
        type=str,
        metavar=("DEG,M", "SEED"),
        help="robustness to pose drift: turn every camera by DEG degrees and move it by M "
        "metres, in random directions drawn with SEED (e.g. --pose-noise 0.5,0.005 0)",
    )
    scene.add_argument("--plot", type=Path, metavar="OUT.png", help="draw the routes in 3-D")
    scene.add_argument("--json", action="store_true", help="print JSON")
    scene.set_defaults(usage_error=scene.error)
    return scene


def pose_noise_argument(amount: str, seed: str) -> tuple[float, float, int]:
    """``--pose-noise DEG,M SEED`` as ``(degrees, metres, seed)``.

    Raises
    ------
    ValueError
        Not two numbers and a whole number, or out of range; the message says what is wanted.
    """
    wanted = f"--pose-noise wants DEG,M SEED (e.g. 0.5,0.005 0), got {amount!r} {seed!r}"
    parts = amount.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        degrees, metres, number = float(parts[0]), float(parts[1]), int(seed)
    except ValueError:
        raise ValueError(wanted) from None
    if not (0 <= degrees < 180 and 0 <= metres < 1e3) or number < 0:
        raise ValueError(f"{wanted}: an angle in [0, 180) degrees, metres >= 0, a seed >= 0")
    return degrees, metres, number


def run_eval_scene(args: argparse.Namespace, settings: Any) -> None:
    """Run the evaluation; print the table (or JSON with ``--json``)."""
    from service.cli.args import require_folder
    from service.cli.eval.instances import progress_bar
    from service.cli.eval.scene import evaluate_scene, print_scene_report

    del settings  # nothing configurable beyond the arguments
    pose_noise = None
    if args.pose_noise is not None:
        try:
            pose_noise = pose_noise_argument(*args.pose_noise)
        except ValueError as exc:
            args.usage_error(str(exc))
    require_folder(args.root, "--root", "a LABD-Syn-like scene folder (imgs/, masks/, json/)")
    require_folder(args.design, "--design", "a folder of W0x_y.json designed cables")
    report = evaluate_scene(
        args.root,
        args.design,
        surface=args.surface,
        principal_point=args.principal_point,
        orientation=args.ribbon_orientation,
        refine=args.refine,
        plot=args.plot,
        shuffle=args.shuffle_masks,
        pose_noise=pose_noise,
        progress=progress_bar(sys.stderr),
    )
    for line in report["warnings"]:
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print_scene_report(report, sys.stdout)
