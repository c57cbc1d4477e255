"""Python's cyclic garbage collector, paused while a large match or uniqueness runs.

Matching a 30,000-leaf star allocates millions of small acyclic objects (tuples, closures,
blocks); each allocation burst triggers a collection that scans every tracked object of the
problem, which doubled the time of such a match. Reference counting still frees them; the
cycles the matcher makes (none by design) wait for the next collection after the pause.

The collector is process-wide, so the pause is counted: it ends when the last concurrent
caller leaves, and it never turns on a collector someone else had turned off.
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["collector_paused"]

_lock = threading.Lock()
_holders = 0
_we_disabled = False


@contextmanager
def collector_paused() -> Iterator[None]:
    """Pause the cyclic collector for the ``with`` block (re-entrant, thread-safe).

    Examples
    --------
    >>> import gc
    >>> with collector_paused():
    ...     gc.isenabled()
    False
    >>> gc.isenabled()
    True
    """
    global _holders, _we_disabled
    with _lock:
        if _holders == 0:
            _we_disabled = gc.isenabled()
            gc.disable()
        _holders += 1
    try:
        yield
    finally:
        with _lock:
            _holders -= 1
            if _holders == 0 and _we_disabled:
                gc.enable()
                _we_disabled = False
