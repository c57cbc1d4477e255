"""Deep trees need deep recursion; raise Python's limit, never lower it.

The limit is process-wide: lowering it back after a call could break another
thread that is deep in its own recursion, so it only ever grows. Python-to-
Python calls in CPython 3.11+ do not consume the C stack, so a higher limit is
safe for the pure-Python recursions of this package.
"""

from __future__ import annotations

import sys
import threading

__all__ = ["ensure_recursion_limit"]

_lock = threading.Lock()


def ensure_recursion_limit(depth: int) -> None:
    """Make sure at least ``depth`` nested Python calls are allowed.

    Parameters
    ----------
    depth : int
        The recursion limit needed; the limit is raised to it if lower, never lowered.
    """
    with _lock:
        if sys.getrecursionlimit() < depth:
            sys.setrecursionlimit(depth)
