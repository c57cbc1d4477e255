"""Benchmark: the exact matcher against the paper's enumeration, speed and accuracy.

Run: ``.venv/bin/python bench/matching.py [--trials N]`` (or ``make bench``);
``--scaling`` prints only the rows of symmetric and long designs (issue 18), ``--partial`` only
the partial-view cells (issue 16).

Designs: the paper's harness (9 segments), the KBL samples (22, 30 segments),
random recursive trees of 183 (the size of the Volkswagen main harness, not
shipped), 1,000 and 10,000 segments. Observations are the design itself,
shuffled, relabelled and with relative length noise (uniform ±noise per
segment). Printed per design: median milliseconds of the exact matcher (best
only; best + 3 alternatives), of full enumeration with Algorithms 1–2 where the
space has at most 100,000 solutions, and, at 0, 5, 10 and 20 % length noise,
the share of fully correct correspondences / of correctly assigned segments.

Partial-view cells (``--partial`` prints only these, issue 16 item 3): a part of the design
hidden (a leaf at the end of a chain, behind a design inliner; leaves whose branch node is then
seen as an end or dissolves), matched with the view left to the matcher (``partial=None``):
the share of observations whose hidden segments are exactly the ``unmatched_segments`` and
whose seen segments are all right, at 0, 1, 2 and 5 % length noise; the control row (nothing
hidden) must stay a full view.

Anchors ([Topo23]_): 3.37 s per 1216×1024 RGB-D sample end to end (Xeon
W-2145), 96.3 % correct on 54 real samples of the paper's harness. Targets: 183
segments under 50 ms, 10,000 under 5 s, in process.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.timing import median_ms  # noqa: E402
from graphs.enumerate import count_solutions, iter_solutions  # noqa: E402
from graphs.examples import (  # noqa: E402
    chain_topology,
    observe,
    paper_harness,
    random_tree_edges,
    star_topology,
)
from graphs.formats import read_topology  # noqa: E402
from graphs.optimal import match  # noqa: E402
from graphs.topology import Topology, build_topology  # noqa: E402
from graphs.uniqueness import Tolerances, uniqueness  # noqa: E402
from schemas.topology import HarnessTopology  # noqa: E402

NOISE = (0.0, 0.05, 0.10, 0.20)
ENUMERATION_LIMIT = 100_000


def _random(n: int, rng: random.Random) -> Topology:
    edges = random_tree_edges(n, rng)
    nodes = sorted({x for e in edges for x in e})
    spec = HarnessTopology.model_validate(
        {
            "name": f"random-{n}",
            "nodes": [{"id": x} for x in nodes],
            "segments": [
                {"id": f"s{i}", "from": a, "to": b, "length": rng.uniform(0.02, 1.5)}
                for i, (a, b) in enumerate(edges)
            ],
        }
    )
    return build_topology(spec)


def _designs(data: Path) -> list[tuple[str, Topology]]:
    designs = [("paper harness", build_topology(paper_harness()))]
    kbl = data / "harness" / "kbl"
    for pattern, label in (("*kbl24*.kbl", "KBL component box"), ("*movo*.kbl", "KBL movo")):
        for path in sorted(kbl.glob(f"*/{pattern}")) if kbl.is_dir() else []:
            designs.append((label, build_topology(read_topology(path.read_bytes()).topology)))
    rng = random.Random(2026)
    designs += [(f"random {n:,}", _random(n, rng)) for n in (183, 1_000, 10_000)]
    return designs


def _accuracy(topo: Topology, noise: float, trials: int, rng: random.Random) -> str:
    """``full/segments``: share of fully correct correspondences / of correct segments."""
    correct = segments = 0
    for _ in range(trials):
        obs = observe(topo, rng=rng, noise=noise)
        best = match(topo, obs.graph, k=0).best
        got = {a.segment: list(a.observed) for a in best.assignment}
        correct += got == obs.truth
        segments += sum(got.get(k) == v for k, v in obs.truth.items())
    return f"{correct / trials:.0%}/{segments / (trials * len(obs.truth)):.0%}"


def _row(label: str, topo: Topology, trials: int, rng: random.Random) -> str:
    n = len(topo.segments)
    repeat = 5 if n <= 1_000 else 2
    if n > 200:
        trials = max(3, trials // (10 if n <= 1_000 else 25))
    graph = observe(topo, rng=rng, noise=0.05).graph
    best_ms = median_ms(lambda: match(topo, graph, k=0), repeat)
    k3_ms = median_ms(lambda: match(topo, graph, k=3), repeat)
    count = count_solutions(topo, graph)
    if count <= ENUMERATION_LIMIT:
        enum = f"{median_ms(lambda: sum(1 for _ in iter_solutions(topo, graph)), 1):9.1f}"
    else:
        enum = f"{'> limit':>9}"
    shown = str(count) if count < 10**9 else f"1e{len(str(count)) - 1}"
    accs = " ".join(f"{_accuracy(topo, nz, trials, rng):>9}" for nz in NOISE)
    return f"{label:<20} {n:>6} {shown:>10} {best_ms:>9.1f} {k3_ms:>9.1f} {enum} {accs}"


def _scaling_rows() -> None:
    """Symmetric and long designs against a noisy copy (1 % length noise), with targets.

    Leaf and link lengths are U(0.05, 2) m, so neighbouring leaves of a large star are closer
    than the noise: ``correct`` is the share of segments assigned as observed, which only a
    design with distinct lengths could make 100 %.
    """
    rng = random.Random(18)
    header = f"{'design':<28} {'segs':>7} {'k=0 ms':>9} {'k=3 ms':>9} {'target':>8} {'correct':>8}"
    print(header)
    print("-" * len(header))
    lengths = lambda n: [rng.uniform(0.05, 2.0) for _ in range(n)]  # noqa: E731
    rows = [
        ("random 183 (KSK size)", _random(183, rng), 50.0),
        ("star 3,000", star_topology(lengths(3_000)), 1_000.0),
        ("star 30,000", star_topology(lengths(30_000)), 10_000.0),
        ("chain 100,000", chain_topology(lengths(100_000)), 10_000.0),
    ]
    for label, topo, target in rows:
        seen = observe(topo, rng=rng, noise=0.01)
        repeat = 5 if len(topo.segments) < 1_000 else 1
        best_ms = median_ms(lambda: match(topo, seen.graph, k=0), repeat)  # noqa: B023
        k3_ms = median_ms(lambda: match(topo, seen.graph, k=3), repeat)  # noqa: B023
        got = {a.segment: list(a.observed) for a in match(topo, seen.graph, k=0).best.assignment}
        correct = sum(got.get(s) == o for s, o in seen.truth.items()) / len(seen.truth)
        print(
            f"{label:<28} {len(topo.segments):>7,} {best_ms:>9.1f} {k3_ms:>9.1f} "
            f"{'< ' + _short(target):>8} {correct:>8.0%}",
            flush=True,
        )
    star = star_topology(lengths(100_000))
    for label, tol in (("ζ", None), ("ζ + features (1 mm)", Tolerances(length_abs=0.001))):
        ms = median_ms(lambda: uniqueness(star, tolerances=tol), 1)  # noqa: B023
        print(
            f"{'uniqueness star 100,000 ' + label:<28} {100_000:>7,} {ms:>9.1f} {'':>9} "
            f"{'< 5 s':>8}"
        )
    print("\nk=0: best only; k=3: best and 3 alternatives (Lawler-Murty), in process.")


PARTIAL_NOISE = (0.0, 0.01, 0.02, 0.05)


def _partial_cases(data: Path) -> list[tuple[str, Topology, frozenset[str]]]:
    """(label, design, hidden design segments) for the partial-view cells."""
    rng = random.Random(16)
    chain = chain_topology([round(rng.uniform(0.05, 0.4), 3) for _ in range(6)])
    paper = build_topology(paper_harness())
    arm = build_topology(
        HarnessTopology.model_validate(
            {
                "name": "Y with an inliner arm",
                "nodes": [{"id": n} for n in ("c", "a", "b", "m", "d")],
                "segments": [
                    {"id": f"s{i}", "from": a, "to": b, "length": x}
                    for i, (a, b, x) in enumerate(
                        [("c", "a", 0.3), ("c", "b", 0.5), ("c", "m", 0.2), ("m", "d", 0.12)]
                    )
                ],
            }
        )
    )
    cases = [
        ("chain 6, nothing hidden", chain, frozenset()),
        ("chain 6, end leaf hidden", chain, frozenset({"s5"})),
        ("chain 6, 2 end segs hidden", chain, frozenset({"s4", "s5"})),
        ("Y, leaf behind inliner", arm, frozenset({"s3"})),
        ("paper, nothing hidden", paper, frozenset()),
        ("paper, s7+s8 hidden", paper, frozenset({"s7", "s8"})),
        ("paper, s4 hidden", paper, frozenset({"s4"})),
    ]
    kbl = data / "harness" / "kbl"
    for path in sorted(kbl.glob("*/*movo*.kbl")) if kbl.is_dir() else []:
        movo = build_topology(read_topology(path.read_bytes()).topology)
        # Segment_28 runs from the inliner Node_10 to Node_29 and its two leaves
        hidden = frozenset({"Segment_28", "Segment_29", "Segment_30"})
        if hidden <= {s.id for s in movo.segments}:
            cases.append(("movo, end of chain hidden", movo, hidden))
    return cases


def _partial_rows(data: Path, trials: int) -> None:
    """The partial-view cells (module docstring): hidden segments reported unmatched."""
    cols = " ".join(f"{f'@{round(n * 100)}%':>7}" for n in PARTIAL_NOISE)
    header = f"{'partial view (auto)':<28} {'segs':>5} {'hidden':>6} {cols} {'partial':>8}"
    print(header)
    print("-" * len(header))
    rng = random.Random(1616)
    for label, topo, hidden in _partial_cases(data):
        keep = {s.id for s in topo.segments} - hidden
        shares, partial = [], 0
        for noise in PARTIAL_NOISE:
            right = 0
            for _ in range(trials):
                obs = observe(topo, rng=rng, noise=noise, keep=keep)
                result = match(topo, obs.graph, k=0)
                got = {a.segment: list(a.observed) for a in result.best.assignment}
                right += set(result.unmatched_segments) == hidden and got == obs.truth
                partial += result.partial
            shares.append(f"{right / trials:>7.0%}")
        print(
            f"{label:<28} {len(topo.segments):>5} {len(hidden):>6} {' '.join(shares)} "
            f"{partial / (trials * len(PARTIAL_NOISE)):>8.0%}",
            flush=True,
        )
    print(
        f"\nshare of {trials} observations per cell with exactly the hidden segments unmatched "
        "and every seen one right; partial: share reported as a partial view."
    )


def _short(ms: float) -> str:
    return f"{ms / 1e3:g} s" if ms >= 1_000 else f"{ms:g} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50, help="observations per noise level")
    parser.add_argument(
        "--scaling", action="store_true", help="only the rows of symmetric and long designs"
    )
    parser.add_argument(
        "--partial", action="store_true", help="only the partial-view cells (issue 16)"
    )
    args = parser.parse_args()
    if args.scaling:
        _scaling_rows()
        return
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
    if args.partial:
        _partial_rows(data, args.trials)
        return

    noise_cols = " ".join(f"{f'acc@{round(n * 100)}%':>9}" for n in NOISE)
    header = (
        f"{'design':<20} {'segs':>6} {'solutions':>10} {'best ms':>9} {'k=3 ms':>9} "
        f"{'enum ms':>9} {noise_cols}"
    )
    print(header)
    print("-" * len(header))
    rng = random.Random(7)
    for label, topo in _designs(data):
        print(_row(label, topo, args.trials, rng), flush=True)
    print(
        "\nanchors: paper 3.37 s per sample end to end, 96.3 % correct on 54 real samples; "
        "targets: 183 segments < 50 ms, 10,000 < 5 s."
    )
    print(
        f"acc: fully correct correspondences / correctly assigned segments, {args.trials} "
        "trials per cell (fewer for the large designs)."
    )
    print()
    _partial_rows(data, args.trials)
    print()
    _scaling_rows()


if __name__ == "__main__":
    main()
