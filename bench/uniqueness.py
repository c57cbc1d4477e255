"""Benchmark: uniqueness ζ (and feature-aware ζ) on random trees and real KBL designs.

Run: ``make bench`` or ``.venv/bin/python bench/uniqueness.py [--repeat N]``.
Prints one table: median milliseconds per design (build the directed tree,
ζ with orbits and the exact automorphism count, feature-aware ζ at 10 mm),
with the anchors beside them (paper harness ζ = 1/9; issue target for 10,000
segments: well under a second).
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
from graphs.examples import paper_harness, random_tree_edges  # noqa: E402
from graphs.formats import read_topology  # noqa: E402
from graphs.topology import build_topology  # noqa: E402
from graphs.uniqueness import Tolerances, format_count, uniqueness  # noqa: E402
from schemas.topology import HarnessTopology  # noqa: E402

TOL = Tolerances(length_abs=0.01)


def _random_design(edges: list[tuple[str, str]], lengths: list[float]) -> HarnessTopology:
    nodes = sorted({n for e in edges for n in e})
    return HarnessTopology.model_validate(
        {
            "name": f"random-{len(edges)}",
            "nodes": [{"id": n} for n in nodes],
            "segments": [
                {"id": f"s{i}", "from": a, "to": b, "length": lengths[i]}
                for i, (a, b) in enumerate(edges)
            ],
        }
    )


def _cases(data: Path) -> list[tuple[str, HarnessTopology, str]]:
    cases = [("paper harness (METHOD.md)", paper_harness(), "ζ = 1/9, 8 automorphisms")]
    rng = random.Random(2026)
    for n in (100, 1_000, 10_000, 100_000):
        edges = random_tree_edges(n, rng)
        lengths = [rng.uniform(0.02, 1.5) for _ in edges]
        anchor = "target: well under 1 s" if n == 10_000 else ""
        cases.append((f"random tree, {n:,} segments", _random_design(edges, lengths), anchor))
    kbl_root = data / "harness" / "kbl"
    for path in sorted(kbl_root.glob("*/*.kbl")) if kbl_root.is_dir() else []:
        spec = read_topology(path.read_bytes(), name=path.stem).topology
        cases.append((f"KBL {path.stem[:38]}", spec, ""))
    return cases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per design")
    args = parser.parse_args()
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))

    header = (
        f"{'design':<48} {'segs':>7} {'build ms':>9} {'ζ ms':>9} {'ζ_feat ms':>10} "
        f"{'ζ':>7} {'ζ_feat':>7} {'|Aut| digits':>12}  anchor"
    )
    print(header)
    print("-" * len(header))
    for label, spec, anchor in _cases(data):
        repeat = max(1, args.repeat if len(spec.segments) <= 10_000 else args.repeat // 2)
        build_ms = median_ms(lambda spec=spec: build_topology(spec), repeat)
        topo = build_topology(spec)
        zeta_ms = median_ms(lambda topo=topo: uniqueness(topo), repeat)
        feat_ms = median_ms(lambda topo=topo: uniqueness(topo, tolerances=TOL), repeat)
        u = uniqueness(topo, tolerances=TOL)
        print(
            f"{label:<48} {len(spec.segments):>7} {build_ms:>9.2f} {zeta_ms:>9.2f} "
            f"{feat_ms:>10.2f} {u.zeta:>7.4f} {u.zeta_feature:>7.4f} "
            f"{len(format_count(u.automorphisms)):>12}  {anchor}"
        )
    print(
        f"\nζ_feat at length tolerance {TOL.length_abs} m; median of --repeat={args.repeat} runs."
    )


if __name__ == "__main__":
    main()
