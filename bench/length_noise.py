"""Measure the stereo chain's length error and fit its model (``perception/stereo/noise.py``).

Run: ``nice -n 10 .venv/bin/python bench/length_noise.py [--seeds 100] [--save FILE]
[--load FILE] [--hold]``.

For seeds 0 … N−1 (development seeds: the evaluation uses seeds ≥ 1000) of the paper's
harness and of movo, full and partial views, each sample is synthesized and perceived as
:func:`perception.stereo.match.match_sample` perceives it (the design's leaf and branch counts,
its shortest leaf), and every observed segment whose design segments no other observed segment
touches (:func:`perception.stereo.match.true_segments`) is compared with their true 3D length —
for a truncated segment, with the length of them in view. Then

* ``a``, ``b`` of σ(L) = a + b·L by quantile regression: 2·(a + b·L) is the 95th percentile of
  |error| over the plain segments (not truncated, no merged, loose or unlocated end), because the
  matcher's confidence counts 2σ as noise (a 95 % rule; the errors have heavy tails — gross
  misplacements of a junction — so their root mean square would widen every σ for the few);
* ``s_merged`` (per merged end, in quadrature), ``s_unlocated`` (per end at a junction whose
  centre was not found) and ``s_truncated``: the smallest values with which 95 % of the
  segments with merged ends, with unlocated ends, and of the truncated ones, lie within 2σ
  (zero where σ(L) already covers them).

It prints the table by kind and length, and the constants to put into ``LENGTH_NOISE``. With
``--hold``, ``LENGTH_NOISE``'s other constants are kept and ``s_unlocated`` alone is fitted
(how the constant in code was made).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphs.examples import paper_harness  # noqa: E402
from graphs.formats import read_topology  # noqa: E402
from graphs.topology import Topology, build_topology  # noqa: E402
from perception.stereo.graph import stereo_graph  # noqa: E402
from perception.stereo.match import (  # noqa: E402
    branch_count,
    leaf_count,
    min_leaf_length,
    true_segments,
)
from perception.stereo.noise import LENGTH_NOISE, LengthNoise, SegmentEnds  # noqa: E402
from perception.synthetic import SynthKnobs, synthesize  # noqa: E402
from schemas.errors import LoomError  # noqa: E402

MOVO = (
    "harness/kbl/2018-12-27-volkswagen-vobesng-old-beetle/"
    "kblxml_2.3sr-1_000971619_ltgs_movo_170718.kbl"
)
BINS_M = (0.0, 0.05, 0.1, 0.2, 0.4, 2.0)
#: The confidence rule counts K·σ as noise (graphs.confidence.NoiseModel.k) ...
K = 2.0
#: ... so σ is fitted for K·σ to cover this share of the errors, tails and all.
COVERAGE = 0.95


@dataclass
class Record:
    """One observed segment and the truth it is compared with."""

    design: str
    seed: int
    partial: bool
    length_m: float
    true_m: float  # the design segments' true length, or the part in view where truncated
    leaf: bool
    truncated: bool
    merged: int
    loose: int
    unlocated: int = 0  # records saved before the term was measured have none

    @property
    def error(self) -> float:
        return self.length_m - self.true_m


def _designs(data: Path) -> list[tuple[str, Topology]]:
    designs = [("paper", build_topology(paper_harness()))]
    movo = data / MOVO
    if movo.is_file():
        designs.append(("movo", build_topology(read_topology(movo.read_bytes()).topology)))
    else:
        print(f"(movo skipped: {movo} not found; set LOOM_DATA)")
    return designs


def measure(topology: Topology, name: str, seed: int, partial: bool) -> list[Record]:
    """The comparable observed segments of one sample."""
    try:
        sample = synthesize(topology, seed=seed, knobs=replace(SynthKnobs(), partial=partial))
        graph = stereo_graph(
            sample,
            expected_leaves=leaf_count(topology),
            min_leaf_m=min_leaf_length(topology),
            expected_branches=branch_count(topology),
        )
    except LoomError as exc:
        print(f"  {name} seed {seed}: {type(exc).__name__}: {exc}")
        return []
    truth = sample.truth
    assert truth is not None and sample.segments is not None
    ids = [s.id for s in truth.segments]
    on = true_segments(graph, sample.segments, ids)
    by_id = {s.id: s for s in truth.segments}
    ends = graph.ends
    records = []
    for i, seg in enumerate(graph.spec.segments):
        designs = on.get(seg.id, frozenset())
        if not designs or any(
            designs & others for o, others in on.items() if o != seg.id
        ):  # shares a design segment: its true length is not known
            continue
        parts = [by_id[d] for d in designs]
        if seg.truncated:
            true = sum(p.visible_fraction * p.length_m for p in parts)
        elif any(p.truncated for p in parts):
            continue  # cut by the frame but not seen so: pruned at the border
        else:
            true = sum(p.length_m for p in parts)
        e: SegmentEnds = ends[i]
        records.append(
            Record(
                name,
                seed,
                partial,
                seg.length,
                true,
                e.leaf,
                e.truncated,
                e.merged,
                e.loose,
                e.unlocated,
            )
        )
    return records


def _plain(r: Record) -> bool:
    return not r.truncated and not r.merged and not r.loose and not r.unlocated


def fit_unlocated(records: list[Record], model: LengthNoise) -> LengthNoise:
    """``model`` with ``s_unlocated`` fitted and every other constant kept."""
    unlocated = [r for r in records if r.unlocated and not r.truncated and not r.loose]
    held = replace(model, unlocated_m=0.0)
    return replace(held, unlocated_m=_widening(unlocated, held, "unlocated_m"))


def fit(records: list[Record]) -> LengthNoise:
    """The model's constants (module docstring): 2σ at the 95th percentile of |error|."""
    plain = [r for r in records if _plain(r)]
    a, b = _quantile_line(
        np.array([r.true_m for r in plain]), np.abs([r.error for r in plain]) / K, COVERAGE
    )
    model = LengthNoise(base_m=a, per_m=b, merged_m=0.0, truncated_m=0.0)
    merged = [r for r in records if r.merged and not r.truncated and not r.loose]
    model = replace(model, merged_m=_widening(merged, model, "merged_m"))
    model = fit_unlocated(records, model)
    truncated = [r for r in records if r.truncated and not r.loose]
    return replace(model, truncated_m=_widening(truncated, model, "truncated_m"))


def _quantile_line(x: np.ndarray, y: np.ndarray, q: float) -> tuple[float, float]:
    """``a, b ≥ 0`` minimising the pinball loss of ``y ≈ a + b·x`` at quantile ``q`` (an LP)."""
    n = len(x)
    # variables: a, b, above_i, below_i ≥ 0 with a + b·x_i + above_i − below_i = y_i; a point
    # above the line costs q, one below it 1 − q
    cost = np.r_[0.0, 0.0, np.full(n, q), np.full(n, 1.0 - q)]
    rows = np.arange(n)
    eq = sparse.hstack(
        [
            sparse.csr_matrix(np.column_stack([np.ones(n), x])),
            sparse.csr_matrix((np.ones(n), (rows, rows)), shape=(n, n)),
            sparse.csr_matrix((-np.ones(n), (rows, rows)), shape=(n, n)),
        ]
    )
    solved = linprog(cost, A_eq=eq, b_eq=y, bounds=(0, None), method="highs")
    if not solved.success:
        raise RuntimeError(f"quantile fit failed: {solved.message}")
    return float(solved.x[0]), float(solved.x[1])


def _widening(rows: list[Record], model: LengthNoise, name: str) -> float:
    """The smallest extra term (m) with which ``COVERAGE`` of ``rows`` lie within K·σ."""

    def covered(extra: float) -> float:
        trial = replace(model, **{name: extra})
        return float(np.mean([abs(r.error) <= K * trial.std(r.true_m, _ends(r)) for r in rows]))

    if not rows or covered(0.0) >= COVERAGE:
        return 0.0
    low, high = 0.0, 0.1
    for _ in range(40):  # bisection to 0.1 µm
        mid = 0.5 * (low + high)
        low, high = (mid, high) if covered(mid) < COVERAGE else (low, mid)
    return high


def _ends(r: Record) -> SegmentEnds:
    return SegmentEnds(r.leaf, r.truncated, r.merged, r.loose, unlocated=r.unlocated)


def _row(label: str, rows: list[Record], model: LengthNoise) -> str:
    if not rows:
        return f"{label:<34} {0:>5}"
    err = np.array([r.error for r in rows])
    predicted = np.array([model.std(r.true_m, _ends(r)) for r in rows])
    inside = float(np.mean(np.abs(err) <= K * predicted))
    rms = np.sqrt(np.mean(err**2))
    p95 = np.percentile(np.abs(err), 95)
    sigma = np.sqrt(np.mean(predicted**2))
    return (
        f"{label:<34} {len(rows):>5} {1e3 * err.mean():>+7.2f} {1e3 * rms:>7.2f} "
        f"{1e3 * p95:>7.2f} {1e3 * sigma:>7.2f} {100 * inside:>6.1f}%"
    )


def report(records: list[Record], model: LengthNoise) -> None:
    """The table: errors by kind and length, against the model's σ."""
    print(f"{'kind':<34} {'n':>5} {'mean':>7} {'rms':>7} {'p95|e|':>7} {'σ model':>7} {'≤2σ':>7}")
    print(f"{'':<34} {'':>5} {'mm':>7} {'mm':>7} {'mm':>7} {'mm':>7}")
    kinds = [
        ("plain", _plain),
        ("  plain leaf", lambda r: r.leaf and _plain(r)),
        ("  plain inner", lambda r: not r.leaf and _plain(r)),
        ("merged end(s)", lambda r: r.merged and not r.truncated and not r.loose),
        ("unlocated junction end(s)", lambda r: r.unlocated and not r.truncated and not r.loose),
        ("truncated (vs in view)", lambda r: r.truncated and not r.merged and not r.loose),
        ("truncated, merged end", lambda r: r.truncated and r.merged),
        ("loose end (crossing cut)", lambda r: r.loose > 0),
    ]
    for label, keep in kinds:
        print(_row(label, [r for r in records if keep(r)], model))
    plain = [r for r in records if _plain(r)]
    for lo, hi in itertools.pairwise(BINS_M):
        rows = [r for r in plain if lo <= r.true_m < hi]
        print(_row(f"plain, L {1e3 * lo:.0f}–{1e3 * hi:.0f} mm", rows, model))
    for design in sorted({r.design for r in records}):
        for partial in (False, True):
            rows = [r for r in records if r.design == design and r.partial == partial]
            print(_row(f"all, {design} {'partial' if partial else 'full'}", rows, model))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="seeds 0 … N−1 (default 100)")
    parser.add_argument("--save", type=Path, help="write the records (JSON) here")
    parser.add_argument("--load", type=Path, help="fit records saved earlier instead")
    parser.add_argument(
        "--hold", action="store_true", help="keep LENGTH_NOISE's constants; fit s_unlocated only"
    )
    args = parser.parse_args()
    if args.seeds > 1000:
        parser.error("seeds ≥ 1000 are the evaluation's: fit on development seeds only")
    if args.load:
        records = [Record(**r) for r in json.loads(args.load.read_text())]
    else:
        data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
        records = []
        for name, topology in _designs(data):
            for partial in (False, True):
                for seed in range(args.seeds):
                    records += measure(topology, name, seed, partial)
                print(
                    f"{name} {'partial' if partial else 'full'}: {len(records)} records", flush=True
                )
    if args.save:
        args.save.write_text(json.dumps([asdict(r) for r in records]))
    model = fit_unlocated(records, LENGTH_NOISE) if args.hold else fit(records)
    seeds = sorted({r.seed for r in records})
    print(f"\n{len(records)} observed segments, seeds {seeds[0]}–{seeds[-1]}\n")
    report(records, model)
    print("\nfitted:", model)
    print("in code:", LENGTH_NOISE)


if __name__ == "__main__":
    main()
