"""Benchmark: what running a job's work in a child process costs (service.jobs.sandbox).

Run: ``.venv/bin/python bench/job_child.py [--repeat N]``.

A small match job (the paper's harness, 9 segments, against a noisy relabelled copy, k=3)
run by ``run_match`` in this process (before issue 18) and in a warm child of the sandbox
(after: pickling the design and request there and the report back, one pipe round trip),
and the start of a fresh child (what a job pays after a crash replaced its child). Median
milliseconds, with the target beside.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.timing import median_ms  # noqa: E402
from graphs.examples import observe, paper_harness  # noqa: E402
from graphs.topology import build_topology  # noqa: E402
from service.jobs.kinds.match import run_match  # noqa: E402
from service.jobs.requests import MatchOptions, MatchRequest  # noqa: E402
from service.jobs.sandbox import Limits, Sandbox  # noqa: E402

TARGET_OVERHEAD_MS = 5.0  # per job, warm child
TARGET_FRESH_MS = 100.0  # a new child forked from the warm fork server


def _job() -> tuple[dict, dict]:
    spec = paper_harness()
    graph = observe(build_topology(spec), rng=random.Random(1), noise=0.05).graph
    observed = {
        "units": "m",
        "nodes": [{"id": n} for n in graph.nodes],
        "segments": [
            {"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in graph.segments
        ],
    }
    request = MatchRequest(graph=observed, options=MatchOptions(k=3)).to_json()
    return spec.to_json_dict(), request


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    document, request = _job()
    sandbox = Sandbox(Limits())
    sandbox.run(run_match, document, request)  # starts the fork server and one child
    in_process = median_ms(lambda: run_match(document, request), args.repeat)
    in_child = median_ms(lambda: sandbox.run(run_match, document, request), args.repeat)

    def fresh() -> None:
        sandbox.close()  # no idle child: the next run forks one
        sandbox.run(run_match, document, request)

    fresh_ms = median_ms(fresh, max(5, args.repeat // 20))
    sandbox.close()
    rows = [
        ("small match, in process (before)", in_process, None),
        ("small match, warm child (after)", in_child, None),
        ("child cost per job (after − before)", in_child - in_process, TARGET_OVERHEAD_MS),
        ("small match, fresh child", fresh_ms, TARGET_FRESH_MS),
    ]
    print(f"{'step':<40} {'median ms':>10} {'target ms':>10}")
    for name, ms, target in rows:
        print(f"{name:<40} {ms:>10.2f} {'' if target is None else f'< {target:g}':>10}")


if __name__ == "__main__":
    start = time.perf_counter()
    main()
    print(f"({time.perf_counter() - start:.1f} s)")
