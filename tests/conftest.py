"""Shared fixtures: where the public data sets are (``LOOM_DATA``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def data_root() -> Path:
    """``LOOM_DATA``, default ``../shared/data`` beside the repository."""
    return Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")).resolve()


@pytest.fixture(scope="session")
def loom_data() -> Path:
    """The data folder; tests that need it skip, saying why, where it is absent."""
    root = data_root()
    if not (root / "README.md").exists():
        pytest.skip(f"LOOM_DATA not found at {root} (set LOOM_DATA to the shared data folder)")
    return root


@pytest.fixture(scope="session")
def harness_dir(loom_data: Path) -> Path:
    path = loom_data / "harness"
    if not path.is_dir():
        pytest.skip(f"no harness designs under {path}")
    return path
