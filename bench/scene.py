"""Benchmark: many views → scene route network → designed cables (CVF-DLO §IV-D, LABD-Syn).

Run: ``.venv/bin/python bench/scene.py`` (``LOOM_DATA``, default ``../shared/data``).

Each row is ``loom eval scene`` (the same function) with one laying surface — the design
ribbons (the stand-in for the unpublished cabin scan), the data README's cabin cylinder, and
none (triangulation across views) — run one after the other on the same machine; beside
them the paper's LABD figures: 84 candidate routes with the 14 cables among them, error
mostly under 20 mm (its Fig. 8; the paper used the scan and 20 views, the public copy has
19). Times are the whole run, reading included, and depend on the machine's load.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from service.cli.eval.scene import ANCHORS, evaluate_scene  # noqa: E402

SURFACES = ("ribbon", "cylinder", "none")


def main() -> None:
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")) / "cvf-dlo"
    root, design = data / "LABD_Syn", data / "LABD_design_cables"
    if not root.is_dir() or not design.is_dir():
        print(f"no LABD data under {data}")
        return
    header = (
        f"{'surface':<9} {'views':>5} {'candidates':>10} {'identified':>10} "
        f"{'median mm':>9} {'p90 mm':>7} {'seconds':>7}"
    )
    print(header)
    print("-" * len(header))
    for surface in SURFACES:
        r = evaluate_scene(root, design, surface=surface)
        med, p90 = r["route_error_median_m"], r["route_error_p90_m"]
        print(
            f"{surface:<9} {r['views']:>5} {r['candidate_routes']:>10} "
            f"{r['cables_identified']:>5}/{r['cables_designed']:<4} "
            f"{'—' if med is None else f'{1000 * med:.1f}':>9} "
            f"{'—' if p90 is None else f'{1000 * p90:.1f}':>7} {r['seconds']:>7.2f}",
            flush=True,
        )
    print(
        f"{'paper':<9} {20:>5} {ANCHORS['candidate_routes']:>10} "
        f"{ANCHORS['cables']:>5}/{ANCHORS['cables']:<4} {ANCHORS['error']}"
    )


if __name__ == "__main__":
    main()
