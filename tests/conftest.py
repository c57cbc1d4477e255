"""Shared fixtures: where the public data sets are (``LOOM_DATA``), and how a test skips
without one (README, section Data, says what each set is and where it comes from)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Where a skipped test sends the reader.
SEE_DATA = "see README, section Data"


def data_root() -> Path:
    """``LOOM_DATA``, default ``../shared/data`` beside the repository."""
    return Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")).resolve()


def data_missing(name: str, path: Path | None = None) -> str:
    """The reason a test skips without data set ``name`` (``path``: the part it looked for)."""
    looked = f"; no {path}" if path is not None else ""
    return f"data set {name} not found under $LOOM_DATA={data_root()}{looked} ({SEE_DATA})"


def require_data(name: str, *paths: Path) -> Path:
    """Skip the calling test unless every one of ``paths`` exists; returns the first."""
    for path in paths:
        if not path.exists():
            pytest.skip(data_missing(name, path))
    return paths[0]


@pytest.fixture(scope="session")
def loom_data() -> Path:
    """The data folder; tests that need it skip, saying why, where it is absent."""
    root = data_root()
    if not (root / "README.md").exists():
        pytest.skip(
            f"no data sets under $LOOM_DATA={root} (no README.md there; set LOOM_DATA, "
            f"default ../shared/data; {SEE_DATA})"
        )
    return root


@pytest.fixture(scope="session")
def harness_dir(loom_data: Path) -> Path:
    """``harness/``: the KBL, VEC, XSD and trackDLO designs."""
    return require_data("harness (KBL/VEC/trackDLO designs)", loom_data / "harness")
