"""Benchmark: stereo sample → matched topology, on synthesized samples, as conditions worsen.

Run: ``.venv/bin/python bench/stereo.py [--samples N] [--seed S]``.

For the paper's harness (9 segments) and the Volkswagen ``movo`` harness (30 segments),
``N`` samples are synthesized per row (:mod:`perception.synthetic`): the defaults, then
one knob worsened at a time — disparity noise, invalid disparity, attached components
(clutter: short spurious leaves), mask jitter, partial views — and then what a real table
adds (issue 16 item 4): two crossings (a leaf lying across other cables), built lengths 1 %
off their design lengths (σ; the truth keeps the built ones), a mono-colour taped harness,
connector housings on half the leaves, shadows on the table (image only), invalid disparity
on 30 % of the silhouette's edge band. Each row prints the
issue's figures: the share of samples whose correspondence is right, the share of
segments right, the mean 3D length error (ours; the paper's farthest-point-sampling
estimate beside it) and the median time per sample (perception + matching).

Anchors ([Topo23]_, Table/Fig. 7): 96.3 % right on 54 real samples of the paper's
harness, 3.37 s per 1216×1024 sample (Xeon W-2145). Targets: ≥ 99 % (paper harness),
≥ 97 % (movo), < 0.3 s per sample on this 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphs.examples import paper_harness  # noqa: E402
from graphs.formats import read_topology  # noqa: E402
from graphs.topology import Topology, build_topology  # noqa: E402
from perception.synthetic import SynthKnobs  # noqa: E402
from service.cli.eval.stereo import evaluate_stereo  # noqa: E402

MOVO = (
    "harness/kbl/2018-12-27-volkswagen-vobesng-old-beetle/"
    "kblxml_2.3sr-1_000971619_ltgs_movo_170718.kbl"
)

ROWS: list[tuple[str, dict]] = [
    ("defaults", {}),
    ("disparity noise 0.5 px", {"disparity_noise_px": 0.5}),
    ("disparity noise 1.0 px", {"disparity_noise_px": 1.0}),
    ("invalid disparity 10 %", {"invalid_fraction": 0.10}),
    ("6 attachments", {"attachments": 6}),
    ("mask jitter 2 px", {"mask_jitter_px": 2.0}),
    ("partial view", {"partial": True}),
    # The table (issue 16 item 4): what a real station adds.
    ("crossings 2", {"crossings": 2}),
    ("length deviation 1 %", {"length_deviation_rel": 0.01}),
    ("mono colour", {"mono_colour": True}),
    ("connectors 50 %", {"connectors": 0.5}),
    ("shadows 0.5", {"shadows": 0.5}),
    ("edge dropout 30 %", {"edge_dropout": 0.3}),
    ("shallow branches 50 %", {"shallow_branches": 0.5}),
    ("tees 1", {"tees": 1}),
]


def _designs(data: Path) -> list[tuple[str, Topology]]:
    designs = [("paper harness", build_topology(paper_harness()))]
    movo = data / MOVO
    if movo.is_file():
        designs.append(("movo (KBL)", build_topology(read_topology(movo.read_bytes()).topology)))
    else:
        print(f"(movo skipped: {movo} not found; set LOOM_DATA)")
    return designs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000, help="first seed (dev seeds: 0-999)")
    args = parser.parse_args()
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
    print(f"{args.samples} samples per row, seeds {args.seed}..{args.seed + args.samples - 1}")
    header = (
        f"{'design':<15} {'condition':<24} {'right':>7} {'segments':>9} "
        f"{'len err':>8} {'FPS err':>8} {'ms':>6}"
    )
    print(header)
    print("-" * len(header))
    for name, topology in _designs(data):
        for label, knobs in ROWS:
            base = replace(SynthKnobs(), **knobs)
            report = evaluate_stereo(
                topology, samples=args.samples, seed=args.seed, partial=base.partial, knobs=base
            )
            err = report["length_error_mean_m"]
            fps = report["length_error_fps_mean_m"]
            ms = report["ms_per_sample_median"]
            print(
                f"{name:<15} {label:<24} {100 * report['accuracy']:>6.1f}% "
                f"{100 * report['segment_accuracy']:>8.1f}% "
                f"{'-' if err is None else f'{1000 * err:.1f}':>6}mm "
                f"{'-' if fps is None else f'{1000 * fps:.1f}':>6}mm "
                f"{'-' if ms is None else f'{ms:.0f}':>6}",
                flush=True,
            )
    print(
        "anchor: paper 96.3 % right (54 real samples), 3.37 s per sample; "
        "targets >= 99 % / >= 97 % (movo), < 300 ms"
    )


if __name__ == "__main__":
    main()
