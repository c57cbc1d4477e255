"""Benchmark: the timing bounds that used to sit in unit tests (a busy machine made them red).

Run: ``.venv/bin/python bench/guards.py`` (``LOOM_DATA``, default ``../shared/data``).

Median milliseconds (one warm-up, then ``REPEAT`` runs) of: refusing a billion-laughs KBL file
(the DOCTYPE pre-scan, before any parser runs), skeletonizing three BWH ground-truth masks, and
scoring ~10 instances on a 896 × 504 image (DICE, PQ_dlo, PQ), each with its target beside.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.timing import median_ms  # noqa: E402
from graphs.formats import read_topology  # noqa: E402
from perception.dlo.skeleton import skeletonize_mask  # noqa: E402
from perception.evaluation.metrics import foreground, score_image  # noqa: E402
from perception.image.io import read_mask  # noqa: E402
from schemas.errors import UnsupportedFormat  # noqa: E402

REPEAT = 15


def billion_laughs(levels: int = 10) -> str:
    """A KBL file whose nested entities would expand to 10**levels copies of "lol".

    Shared with ``tests/graphs/test_formats.py``, which checks that it is refused.
    """
    entities = ['<!ENTITY lol "lol">']
    for i in range(1, levels):
        entities.append(f'<!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">')
    text = (
        '<?xml version="1.0"?>\n<!DOCTYPE KBL_container [\n'
        + "\n".join(entities)
        + f"\n]>\n<KBL_container>&lol{levels - 1};</KBL_container>"
    )
    return text


def _refuse(content: bytes) -> None:
    try:
        read_topology(content)
    except UnsupportedFormat:
        return
    raise AssertionError("the billion-laughs file was not refused")


def _instances() -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(7)
    h, w = 504, 896
    gt = []
    for _ in range(10):
        mask = np.zeros((h, w), bool)
        r0, c0 = rng.integers(0, h - 60), rng.integers(0, w - 400)
        mask[r0 : r0 + 12, c0 : c0 + 400] = True  # a 12 px wide cable
        mask[r0 : r0 + 60, c0 : c0 + 12] = True
        gt.append(mask)
    return [np.roll(m, 3, axis=1) for m in gt], gt, foreground(gt)


def _row(name: str, fn, target_ms: float) -> None:
    fn()  # warm-up (numba, caches)
    ms = median_ms(fn, REPEAT)
    print(f"{name:<38} {ms:>9.2f} {'< ' + format(target_ms, 'g'):>10}", flush=True)


def main() -> None:
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
    print(f"{'guard':<38} {'median ms':>9} {'target ms':>10}")
    print("-" * 59)
    laughs = billion_laughs().encode()
    _row("billion laughs refused (utf-8)", lambda: _refuse(laughs), 100)
    for name in ("b2_0", "b3_1", "b4_2"):
        path = data / "cvf-dlo" / "BWH" / "masks" / f"{name}.png"
        if not path.exists():
            print(f"skeleton BWH {name}: {path} not found (set LOOM_DATA)")
            continue
        mask = read_mask(path)
        _row(f"skeletonize BWH {name}", lambda mask=mask: skeletonize_mask(mask), 2000)
    pred, gt, gt_mask = _instances()
    _row("score 10 instances, 896 x 504", lambda: score_image(pred, gt, gt_mask), 5)


if __name__ == "__main__":
    main()
