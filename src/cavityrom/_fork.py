"""Work in a forked child process, with its exception carried back to the parent.

The pipeline (:func:`cavityrom.pipeline.run_pipeline`) uses this to write a stage's files and
figures while the next stage computes, and to compute a side stage (one the next stages do not
wait for) beside them. A forked child starts with the parent's memory, so it takes the artifacts
as they are, without pickling or reloading them.

Forking is used only where it is safe: on Linux, from a process whose only Python thread is the
main one (:func:`can_fork`); a child dies with its parent (``PR_SET_PDEATHSIG``), so a killed run
leaves no writer behind.
"""

from __future__ import annotations

import ctypes
import logging
import os
import pickle
import signal
import struct
import sys
import threading
from collections.abc import Callable, Sequence
from typing import TypeVar

__all__ = ["can_fork", "ForkedTask", "join_all", "in_parallel", "BACKGROUND_NICENESS"]

T = TypeVar("T")

logger = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1
#: niceness of work nothing waits for until the end (files and figures, a stage no other needs):
#: it yields the cores to the chain of stages that every later one waits for
BACKGROUND_NICENESS = 10


def can_fork() -> bool:
    """True when work may be forked here: Linux, and no Python thread but the main one (a fork
    from a multi-threaded process, a Dask worker say, can deadlock in the child)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") \
        and threading.active_count() == 1


def _die_with_parent(parent: int) -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the child may outlive a killed parent
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _frame(kind: str, value: object, what: str) -> bytes:
    """One message of a child: its length, then the pickled (kind, value)."""
    try:
        payload = pickle.dumps((kind, value))
        if kind == "error":
            pickle.loads(payload)
    except Exception:  # an exception (or value) that does not survive pickling
        payload = pickle.dumps(("error", RuntimeError(f"{what}: {type(value).__name__}: {value}")))
    return struct.pack("<Q", len(payload)) + payload


class ForkedTask:
    """Run ``fn()`` in a forked child process; :meth:`join` waits, and returns its (picklable)
    result or re-raises its exception.

    Parameters
    ----------
    fn : callable
        Work without arguments; with ``early``, it takes one: a function ``send(value)`` that
        hands ``value`` to the parent before the work ends (:meth:`early_result`).
    what : str
        Name of the work for messages (``"stage rf"``).
    niceness : int
        Added to the child's nice value: work nobody waits for yields the cores to the work
        that the next steps wait for (:data:`BACKGROUND_NICENESS`).
    early : bool
        ``fn`` sends a first result early (see ``fn``).
    """

    def __init__(self, fn: Callable[..., object], what: str, niceness: int = 0,
                 early: bool = False):
        self.what, self.early = what, early
        parent = os.getpid()
        read, write = os.pipe()
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        self.pid = os.fork()
        if self.pid == 0:  # the child
            os.close(read)
            code = 0
            out = os.fdopen(write, "wb")

            def send(value: object) -> None:
                out.write(_frame("early", value, what))
                out.flush()

            try:
                _die_with_parent(parent)
                if niceness:
                    os.nice(niceness)
                message = _frame("done", fn(send) if early else fn(), what)
            except BaseException as exc:  # noqa: BLE001 -- carried to the parent, which raises it
                code = 1
                message = _frame("error", exc, what)
            try:
                out.write(message)
                out.close()
            finally:
                for stream in (sys.stdout, sys.stderr):
                    try:
                        stream.flush()
                    except Exception:  # noqa: BLE001
                        pass
                os._exit(code)
        os.close(write)
        self._pipe = os.fdopen(read, "rb")
        self._joined = False
        self._early: list = []
        self._final: tuple[str, object] | None = None   # a last message read by early_result
        self._value: object = None

    def _next(self) -> tuple[str, object] | None:
        head = self._pipe.read(8)
        if len(head) < 8:
            return None
        return pickle.loads(self._pipe.read(struct.unpack("<Q", head)[0]))

    def early_result(self) -> object:
        """The value the child sent early (waiting for it); its exception if it failed first."""
        if not self._early:
            message = self._next() if not self._joined else None
            if message is not None and message[0] == "early":
                self._early.append(message[1])
            else:   # it ended (or failed) without sending one: join reports how
                self._final = message
                self.join()
                raise RuntimeError(f"{self.what}: ended without an early result")
        return self._early[0]

    def terminate(self) -> None:
        """Stop the child (SIGTERM) if it is still running; :meth:`join` then reports it."""
        if not self._joined:
            try:
                os.kill(self.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass

    def join(self) -> object:
        """Wait for the child; return its result, or raise its exception (the first call; later
        calls return the result again, or None after a failure)."""
        if self._joined:
            return self._value
        self._joined = True
        message = self._final or self._next()
        while message is not None and message[0] == "early":
            self._early.append(message[1])
            message = self._next()
        self._pipe.close()
        _, status = os.waitpid(self.pid, 0)
        if message is not None:
            kind, value = message
            if kind == "error":
                raise value
            self._value = value
            return value
        code = os.waitstatus_to_exitcode(status)
        raise RuntimeError(f"{self.what}: its process ended with "
                           + (f"signal {-code}" if code < 0 else f"exit code {code}"))


def join_all(tasks: Sequence[ForkedTask], failure: BaseException | None = None,
             quiet: bool = False) -> list:
    """Join every task, in order, and return their results; then raise ``failure`` or else the
    first task's exception, once all have ended (``quiet``: log each failure instead of raising,
    when another failure is already on its way up)."""
    results = []
    for task in tasks:
        try:
            results.append(task.join())
        except BaseException as exc:  # noqa: BLE001 -- raised below, after the others
            if quiet:
                logger.warning("%s: %s", task.what, exc)
            failure = failure or exc
            results.append(None)
    if failure is not None and not quiet:
        raise failure
    return results


def in_parallel(jobs: Sequence[Callable[[], T]], what: str = "work",
                processes: int | None = None) -> list[T]:
    """Results of ``jobs`` (callables without arguments), in order, from ``processes`` processes
    at once: this one and forked children, each taking every ``processes``-th job in turn
    (default: one process per core, at most one per job). In turn here when :func:`can_fork` is
    False or there is one core.

    Meant for independent work, such as the figures or the supports of one stage: more
    processes than cores only make memory-bound solves wait for each other. A failed job raises
    its exception after every process has ended.
    """
    cores = os.cpu_count() or 1
    processes = min(len(jobs), cores if processes is None else max(1, int(processes)))
    if processes < 2 or not can_fork():
        return [job() for job in jobs]
    groups = [list(jobs[i::processes]) for i in range(processes)]
    tasks = [ForkedTask(lambda group=group: [job() for job in group], f"{what} ({i + 1})")
             for i, group in enumerate(groups[1:], start=1)]
    here, failure = None, None
    try:
        here = [job() for job in groups[0]]
    except BaseException as exc:  # noqa: BLE001 -- raised by join_all, after the children
        failure = exc
    parts = [here, *join_all(tasks, failure)]
    results: list = [None] * len(jobs)
    for i, part in enumerate(parts):
        results[i::processes] = part
    return results
