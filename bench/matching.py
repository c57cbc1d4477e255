"""Benchmark: the exact matcher against the paper's enumeration, speed and accuracy.

Run: ``.venv/bin/python bench/matching.py [--trials N]`` (or ``make bench``).

Designs: the paper's harness (9 segments), the KBL samples (22, 30 segments),
random recursive trees of 183 (the size of the Volkswagen main harness, not
shipped), 1,000 and 10,000 segments. Observations are the design itself,
shuffled, relabelled and with relative length noise (uniform ±noise per
segment). Printed per design: median milliseconds of the exact matcher (best
only; best + 3 alternatives), of full enumeration with Algorithms 1–2 where the
space has at most 100,000 solutions, and, at 0, 5, 10 and 20 % length noise,
the share of fully correct correspondences / of correctly assigned segments.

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
from graphs.examples import observe, paper_harness, random_tree_edges  # noqa: E402
from graphs.formats import read_topology  # noqa: E402
from graphs.optimal import match  # noqa: E402
from graphs.topology import Topology, build_topology  # noqa: E402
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50, help="observations per noise level")
    args = parser.parse_args()
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))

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


if __name__ == "__main__":
    main()
