"""Request work off the event loop, with Python's cyclic collector paused while it runs.

A route that parses a 100,000-segment design or computes its uniqueness allocates millions
of objects in a worker thread; each burst set off a full collection of the whole heap
(about 300 ms with such a design cached), and the collector holds the interpreter for all
of it, so ``/healthz`` stalled for as long. The work makes no reference cycles of note;
they wait for the next collection after it (see :mod:`graphs.collector`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from fastapi.concurrency import run_in_threadpool

from graphs.collector import collector_paused

__all__ = ["off_loop"]

T = TypeVar("T")


def _paused(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    with collector_paused():
        return fn(*args, **kwargs)


async def off_loop(fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)`` in a worker thread, the collector paused (request ids carried)."""
    return await run_in_threadpool(_paused, fn, *args, **kwargs)
