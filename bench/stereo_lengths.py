"""Benchmark: the stereo chain's signed length error per design segment, on synthesized samples.

Run: ``.venv/bin/python bench/stereo_lengths.py [--design movo|paper] [--samples N] [--seed S]
[--knobs JSON]``.

Where a design has leaves of one node whose lengths differ by about a millimetre (movo's
Node_14: Segment_11 137.9 mm, Segment_13 138.8 mm), the share of samples matched exactly is set
by the spread of each segment's length error, not by its mean (a bias common to the siblings
moves both alike). For ``N`` samples from seed ``S`` (evaluation seeds: ≥ 1000) each sample is
perceived and matched as :func:`perception.stereo.match.match_sample` does, and every observed
segment that is exactly one design segment, wholly in view and not truncated, is compared with
that segment's true 3-D length. Printed: per design segment its count, mean and standard
deviation (mm), sorted by spread; then the fit ``error = k·L + c`` for leaves and for inner
segments, the pooled spread about each segment's own mean, and the count of errors over 3 and
5 mm. No anchor: the papers report a mean length error only (``bench/stereo.py`` prints it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphs.examples import paper_harness  # noqa: E402
from graphs.formats import read_topology  # noqa: E402
from graphs.topology import Topology, build_topology  # noqa: E402
from perception.stereo import match_sample, true_segments  # noqa: E402
from perception.synthetic import SynthKnobs, synthesize  # noqa: E402
from schemas.errors import LoomError  # noqa: E402

MOVO = (
    "harness/kbl/2018-12-27-volkswagen-vobesng-old-beetle/"
    "kblxml_2.3sr-1_000971619_ltgs_movo_170718.kbl"
)


def _design(name: str) -> Topology:
    if name == "paper":
        return build_topology(paper_harness())
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
    path = data / MOVO
    if not path.is_file():
        sys.exit(f"movo not found at {path}: set LOOM_DATA")
    return build_topology(read_topology(path.read_bytes()).topology)


def errors(
    topology: Topology, samples: int, seed: int, knobs: SynthKnobs
) -> dict[str, list[float]]:
    """Design segment → its signed length errors (mm) over the samples where it is seen whole."""
    out: dict[str, list[float]] = defaultdict(list)
    for k in range(samples):
        sample = synthesize(topology, seed=seed + k, knobs=knobs)
        assert sample.truth is not None and sample.segments is not None  # synthesized
        try:
            found = match_sample(topology, sample)
        except LoomError:  # unmatchable: no lengths to compare
            continue
        truth = {t.id: t for t in sample.truth.segments}
        observed = {s.id: s for s in found.graph.spec.segments}
        for oid, ids in true_segments(found.graph, sample.segments, list(truth)).items():
            if len(ids) != 1:
                continue
            (sid,) = ids
            whole = truth[sid].visible_fraction > 0.99 and not truth[sid].truncated
            if whole and not observed[oid].truncated:
                out[sid].append(1000.0 * (observed[oid].length - truth[sid].length_m))
    return out


def report(topology: Topology, found: dict[str, list[float]]) -> None:
    leaf = {
        s.id: 1 in (topology.degree(s.parent), topology.degree(s.child)) for s in topology.segments
    }
    length = {s.id: 1000.0 * (s.length or 0.0) for s in topology.segments}
    print(f"{'segment':<12} {'kind':<5} {'design mm':>9} {'n':>3} {'mean mm':>8} {'sd mm':>6}")
    for sid, e in sorted(found.items(), key=lambda kv: -float(np.std(kv[1]))):
        kind = "leaf" if leaf[sid] else "inner"
        mean, sd = float(np.mean(e)), float(np.std(e))
        print(f"{sid:<12} {kind:<5} {length[sid]:>9.1f} {len(e):>3} {mean:>+8.2f} {sd:>6.2f}")
    ids = [sid for sid, e in found.items() for _ in e]
    err = np.array([v for e in found.values() for v in e])
    x = np.array([length[sid] for sid in ids])
    is_leaf = np.array([leaf[sid] for sid in ids])
    for name, sel in (("leaves", is_leaf), ("inner", ~is_leaf)):
        if sel.sum() >= 2:
            k, c = np.polyfit(x[sel], err[sel], 1)
            print(f"{name}: n {sel.sum()}, error = {100 * k:+.2f} % of the length {c:+.2f} mm")
    about_own = np.concatenate([np.asarray(e) - np.mean(e) for e in found.values()])
    print(
        f"all: n {len(err)}, spread about each segment's mean {np.std(about_own):.2f} mm, "
        f"overall {np.std(err):.2f} mm; |error| > 3 mm: {(np.abs(err) > 3).sum()}, "
        f"> 5 mm: {(np.abs(err) > 5).sum()}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--design", choices=("movo", "paper"), default="movo")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument(
        "--knobs", default="{}", help="synthesizer knobs, e.g. '{\"crossings\": 2}'"
    )
    args = parser.parse_args()
    knobs = SynthKnobs(**json.loads(args.knobs))
    print(f"{args.design}: {args.samples} samples from seed {args.seed}, knobs {args.knobs}")
    topology = _design(args.design)
    report(topology, errors(topology, args.samples, args.seed, knobs))


if __name__ == "__main__":
    main()
