"""Run a job's work in a child process under a time and an address-space limit.

A segfault in a C reader (open3d's OBJ parser dies on a 16-byte file), a design whose
matching never ends or an image that decodes to 12 GB must fail its job, not the
service. So every job's work — ``WORKS`` in a worker, the same functions inside a
synchronous request — runs here, in a child process:

* **Children** come from the standard library's ``multiprocessing`` with the
  ``forkserver`` context: each is forked from a small server process that has imported
  the job kinds (and the perception pipelines) once, so a new child costs a fork, not
  seconds of imports, and never inherits the service's threads, sockets or database
  connections. ``concurrent.futures.ProcessPoolExecutor`` was not used: one dead child
  breaks the whole executor (every job in flight fails), and a task cannot be stopped
  at its deadline.
* **Warm**: a child runs one task at a time and goes back to the idle set afterwards
  (up to ``keep_idle`` of them); a child that died, overran or ran out of memory is
  discarded and the next task gets a fresh one.
* **Limits** (:class:`Limits`, from ``LOOM_JOB_TIMEOUT_S`` and ``LOOM_JOB_MEMORY_MB``):
  the child sets ``RLIMIT_AS`` to the memory limit before each task; the parent waits
  at most the time limit for the answer and then kills the child.
* **Plain data both ways**: the function goes by reference (module and name: it must be
  a module-level function), its arguments and its result by pickle. A
  :class:`~schemas.errors.LoomError` raised in the child is rebuilt in the parent as the
  same class with the same fields, so the client gets the same status, title and field
  as when the work ran in the service process. Any other exception becomes
  :class:`WorkFailed`, whose text names only the exception's type: the traceback is
  logged, never stored or answered.

A failure of the child itself is a :class:`JobLimitError` whose ``kind`` is
``crashed`` (a signal or an exit), ``timeout`` or ``memory``, naming the ``LOOM_``
setting; it is deterministic for its input, so the job fails at once and is not retried.
The child also watches a pipe from the service: when the service dies, the child exits
instead of finishing orphaned work.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import multiprocessing
import os
import pickle
import resource
import signal
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.reduction import ForkingPickler
from typing import Any, ClassVar, Protocol

from schemas.errors import LoomError

__all__ = [
    "JobCrashed",
    "JobLimitError",
    "JobOutOfMemory",
    "JobTimedOut",
    "Limits",
    "Sandbox",
    "WorkFailed",
    "configure",
    "in_child",
    "shared_sandbox",
]

log = logging.getLogger("loom.jobs")

_READY = "ready"  # a child's first message
_STARTUP_S = 300  # the longest a child may take to start (the fork server's imports)

#: Imported once by the fork server, so children start with them loaded (``__main__``:
#: the program's main module, imported there once rather than in every child).
PRELOAD = (
    "__main__",
    "service.jobs.sandbox",
    "service.jobs.kinds.match",
    "service.jobs.kinds.sample_match",
    "service.jobs.kinds.scene",
    "service.jobs.kinds.instances",
    "perception.instances",
    "perception.scene",
)


class _LimitSettings(Protocol):
    job_timeout_s: float
    job_memory_mb: int


@dataclass(frozen=True, slots=True)
class Limits:
    """What one job's child may take: seconds of wall time and MiB of address space."""

    timeout_s: float = 300.0
    memory_mb: int = 4096

    @classmethod
    def of(cls, settings: _LimitSettings) -> Limits:
        """The limits of ``LOOM_JOB_TIMEOUT_S`` and ``LOOM_JOB_MEMORY_MB``."""
        return cls(timeout_s=settings.job_timeout_s, memory_mb=settings.job_memory_mb)


class JobLimitError(LoomError):
    """The child running a job's work died or overran a limit; ``kind`` says which."""

    kind: ClassVar[str] = "crashed"


class JobCrashed(JobLimitError):
    """The child died (a signal such as SIGSEGV, or an exit) while running the work."""

    status = 422
    title = "Job crashed"
    kind = "crashed"


class JobTimedOut(JobLimitError):
    """The work ran past ``LOOM_JOB_TIMEOUT_S``."""

    status = 422
    title = "Job ran out of time"
    kind = "timeout"


class JobOutOfMemory(JobLimitError):
    """The work needed more than ``LOOM_JOB_MEMORY_MB`` of address space."""

    status = 413
    title = "Job ran out of memory"
    kind = "memory"


class WorkFailed(Exception):
    """The work raised an exception that is not a Loom error (a bug): its type only."""


class Sandbox:
    """Warm child processes that run one task at a time each, under :class:`Limits`."""

    def __init__(self, limits: Limits | None = None, *, keep_idle: int = 4) -> None:
        self.limits = limits or Limits()
        self.keep_idle = keep_idle
        self._context = multiprocessing.get_context("forkserver")
        self._idle: list[_Child] = []
        self._lock = threading.Lock()

    def run(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` in a child; its result, or its error raised here.

        Raises
        ------
        JobCrashed, JobTimedOut, JobOutOfMemory
            The child died, overran ``limits.timeout_s`` or ran out of memory.
        LoomError
            What the work raised, rebuilt as the same class with the same fields.
        WorkFailed
            Any other exception of the work (logged with its traceback).
        """
        limits = self.limits
        task = ForkingPickler.dumps((fn, args, kwargs, limits.memory_mb))  # a bug fails here
        child = self._checkout()
        try:
            outcome = child.call(task, limits.timeout_s)
        except BaseException:
            child.stop()
            raise
        if outcome[0] in ("ok", "loom", "error"):
            self._checkin(child)
        else:
            child.stop()
        return _unpack(outcome, limits)

    def warm(self, count: int = 1) -> None:
        """Start ``count`` idle children now (the first one starts the fork server)."""
        children = [_Child(self._context) for _ in range(count)]
        for child in children:
            self._checkin(child)

    def close(self) -> None:
        """Stop the idle children (a busy one goes back to the idle set when its task ends)."""
        with self._lock:
            idle, self._idle = self._idle, []
        for child in idle:
            child.stop()

    def _checkout(self) -> _Child:
        with self._lock:
            while self._idle:
                child = self._idle.pop()
                if child.alive():
                    return child
                child.stop()
        return _Child(self._context)

    def _checkin(self, child: _Child) -> None:
        with self._lock:
            if len(self._idle) < self.keep_idle:
                self._idle.append(child)
                return
        child.stop()


_shared: Sandbox | None = None
_shared_lock = threading.Lock()


def shared_sandbox() -> Sandbox:
    """The process's sandbox, which workers and synchronous requests share."""
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = Sandbox()
        return _shared


def configure(limits: Limits) -> Sandbox:
    """Set the limits of the process's sandbox (the app does, from its settings)."""
    sandbox = shared_sandbox()
    sandbox.limits = limits
    return sandbox


def in_child(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)`` on the process's sandbox (see :meth:`Sandbox.run`)."""
    return shared_sandbox().run(fn, *args, **kwargs)


# --------------------------------------------------------------------------- #
# Parent side


class _Child:
    """One child process, its task pipe and the lifeline it watches."""

    def __init__(self, context: Any) -> None:
        if not getattr(context, "_loom_preload", False):
            context.set_forkserver_preload(list(PRELOAD))
            context._loom_preload = True
        self.conn, child_conn = context.Pipe()
        lifeline, self._lifeline = context.Pipe(duplex=False)
        self.process = context.Process(
            target=_child_main, args=(child_conn, lifeline), name="loom-job", daemon=True
        )
        self.process.start()
        child_conn.close()
        lifeline.close()
        self._ready = False

    def alive(self) -> bool:
        return self.process.is_alive()

    def call(self, task: bytes | memoryview, timeout_s: float) -> tuple[str, Any]:
        """Send one pickled task; the child's answer, or what became of the child.

        The time limit starts once the child is up: the first child waits for the fork
        server to import :data:`PRELOAD`, which is the service's cost, not the job's.
        """
        if not self._ready:
            try:
                if not self.conn.poll(_STARTUP_S):
                    return ("crashed", f"it did not start within {_STARTUP_S} s")
                self._ready = self.conn.recv() == _READY
            except (EOFError, ConnectionResetError):
                return self._death()
        try:
            self.conn.send_bytes(task)
        except (BrokenPipeError, ConnectionResetError, EOFError):
            return self._death()
        if not self.conn.poll(timeout_s):
            return ("timeout", None)
        try:
            return self.conn.recv()  # type: ignore[no-any-return]
        except (EOFError, ConnectionResetError):
            return self._death()

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(5)
        self.conn.close()
        self._lifeline.close()
        self.process.close()

    def _death(self) -> tuple[str, Any]:
        self.process.join(5)
        code = self.process.exitcode
        if code == -signal.SIGKILL:  # the kernel's OOM killer, most likely
            return ("memory", "it was killed (SIGKILL)")
        if code is not None and code < 0:
            return ("crashed", f"it died of signal {signal.Signals(-code).name}")
        return ("crashed", f"it exited with status {code}")


def _unpack(outcome: tuple[str, Any], limits: Limits) -> Any:
    kind, payload = outcome
    if kind == "ok":
        return payload
    if kind == "loom":
        raise _rebuild(payload)
    if kind == "error":
        name, text = payload
        log.error("job work failed in its child process: %s", text)
        raise WorkFailed(name)
    if kind == "timeout":
        raise JobTimedOut(
            f"the work ran past the time limit of {limits.timeout_s:g} s "
            "(LOOM_JOB_TIMEOUT_S) and was stopped"
        )
    if kind == "memory":
        how = f" ({payload})" if payload else ""
        raise JobOutOfMemory(
            f"the work needed more memory than the limit of {limits.memory_mb} MiB "
            f"(LOOM_JOB_MEMORY_MB){how}"
        )
    raise JobCrashed(
        f"the process running the work stopped: {payload}; the input cannot be processed "
        f"(limits: LOOM_JOB_MEMORY_MB={limits.memory_mb}, LOOM_JOB_TIMEOUT_S={limits.timeout_s:g})"
    )


def _rebuild(packed: tuple[str, str, tuple[Any, ...], dict[str, Any], int, str]) -> LoomError:
    """The child's Loom error as the same class with the same fields."""
    module, qualname, args, state, status, title = packed
    try:
        cls: Any = importlib.import_module(module)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        if not (isinstance(cls, type) and issubclass(cls, LoomError)):
            raise TypeError(qualname)
    except (ImportError, AttributeError, TypeError):
        cls = LoomError
    error: LoomError = cls.__new__(cls)
    error.args = args
    error.__dict__.update(state)
    if cls is LoomError:
        error.status, error.title = status, title
    return error


# --------------------------------------------------------------------------- #
# Child side


def _child_main(conn: Connection, lifeline: Connection) -> None:
    """Run tasks from ``conn`` until the service closes it (or dies)."""
    threading.Thread(target=_exit_with_parent, args=(lifeline,), daemon=True).start()
    conn.send(_READY)
    while True:
        try:
            data = conn.recv_bytes()
        except (EOFError, OSError):
            return
        outcome = _run_task(data)
        del data
        try:
            conn.send(outcome)
        except MemoryError:
            conn.send(("memory", "its result did not fit"))
        except Exception as exc:  # a result that does not pickle: a bug of the work
            conn.send(("error", _described(exc)))
        del outcome


def _run_task(data: bytes) -> tuple[str, Any]:
    """One task's outcome: ``ok``, ``loom`` (a Loom error), ``memory`` or ``error``."""
    try:
        fn, args, kwargs, memory_mb = pickle.loads(data)
        _limit_memory(memory_mb)
        return ("ok", fn(*args, **kwargs))
    except LoomError as exc:
        return ("loom", _pack(exc))
    except MemoryError:
        return ("memory", None)
    except Exception as exc:
        return ("error", _described(exc))


def _described(exc: Exception) -> tuple[str, str]:
    return type(exc).__name__, "".join(traceback.format_exception(exc))


def _limit_memory(memory_mb: int) -> None:
    """Lower (or raise back) the soft address-space limit of this process."""
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    soft = memory_mb * 2**20
    if hard != resource.RLIM_INFINITY:
        soft = min(soft, hard)
    resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _pack(exc: LoomError) -> tuple[str, str, tuple[Any, ...], dict[str, Any], int, str]:
    """A Loom error as plain data (its class by name, its arguments and fields)."""
    state = {}
    for key, value in vars(exc).items():
        try:
            pickle.dumps(value)
        except Exception:
            value = str(value)
        state[key] = value
    args = tuple(a if isinstance(a, str | int | float) else str(a) for a in exc.args)
    cls = type(exc)
    return (cls.__module__, cls.__qualname__, args, state, exc.status, exc.title)


def _exit_with_parent(lifeline: Connection) -> None:
    """Block on the lifeline; the service closing it (by dying) ends this process."""
    with contextlib.suppress(EOFError, OSError):
        lifeline.recv_bytes()
    os._exit(0)
