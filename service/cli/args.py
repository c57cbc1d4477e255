"""Argument types and checks the ``loom`` commands share."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from service.cli.files import FileProblem

__all__ = ["require_folder", "tolerance", "whole_number"]


def whole_number(minimum: int) -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {text!r}")
        return value

    return parse


def tolerance(text: str) -> float:
    """An argparse type: a finite number ≥ 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def require_folder(path: Path, option: str, expected: str = "a folder") -> Path:
    """``path`` if it is a folder, else an error naming the option and what was expected."""
    if path.is_file():
        raise FileProblem(f"{path} is a file; expected {expected}", field=option)
    if not path.is_dir():
        raise FileProblem(f"no such folder: {path} (expected {expected})", field=option)
    return path
