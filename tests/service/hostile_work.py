"""Work functions for the sandbox tests: module level with light imports, because they go
to a child process by reference and the child imports this module under the time limit."""

from __future__ import annotations

import ctypes
import os
import time

from schemas.errors import InvalidGraph


def pid() -> int:
    return os.getpid()


def segfault() -> None:
    ctypes.string_at(0)


def sleep_long() -> None:
    time.sleep(3600)


def allocate_gib(gib: int) -> int:
    return len(bytearray(gib * 2**30))


def refuse() -> None:
    raise InvalidGraph("segment s1 has no length", field="segments[1].length", location="form")


def bug() -> None:
    raise ValueError("/tmp/loom-secret-xyz/state.bin is broken")


def slow_crash(document, request, files):
    """A job's work that runs a while and then dies of SIGSEGV."""
    time.sleep(1.5)
    segfault()
