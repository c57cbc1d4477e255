"""``loom eval scene``: its arguments and the printing; the evaluation is
:mod:`service.cli.eval.scene` (kept apart so ``loom -h`` does not import the scene pipeline).

``loom eval scene --root DIR --design DIR [--surface ribbon|cylinder|none|MESHFILE]
[--principal-point file|center] [--no-refine] [--shuffle-masks SEED] [--plot OUT.png] [--json]``

``--surface ribbon`` is a surface built from the design: for checking the pipeline, not a
measurement; a ribbon run warns on stderr (and in ``warnings`` of ``--json``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_scene_eval_parser", "run_eval_scene"]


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
    scene.add_argument("--plot", type=Path, metavar="OUT.png", help="draw the routes in 3-D")
    scene.add_argument("--json", action="store_true", help="print JSON")
    return scene


def run_eval_scene(args: argparse.Namespace, settings: Any) -> None:
    """Run the evaluation; print the table (or JSON with ``--json``)."""
    from service.cli.args import require_folder
    from service.cli.eval.instances import progress_bar
    from service.cli.eval.scene import evaluate_scene, print_scene_report

    del settings  # nothing configurable beyond the arguments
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
        progress=progress_bar(sys.stderr),
    )
    for line in report["warnings"]:
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print_scene_report(report, sys.stdout)
