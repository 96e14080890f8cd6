"""One executor per run: serial, local processes or a Dask client, asked by every parallel place.

A run chooses its executor once (:func:`use`); every place below that runs work in parallel asks
:func:`current`: the stage graph for its stage writers and side stages (:meth:`Executor.spawn`),
the rom stage for its supports, the modes and control stages for their figures, the detuning
stage for its RF re-solves (:meth:`Executor.map`), and the (support, harmonic) eigen solves and
the FE response check for their thread count (:attr:`Executor.threads`, :func:`thread_map`).

- :class:`SerialExecutor`: everything in turn, in this process and thread; no child process.
- :class:`ProcessExecutor` (the default): forked child processes of the standard library
  (``multiprocessing``'s fork context) where forking is safe (:func:`can_fork`), so a child
  starts with this process's memory and takes the artifacts as they are, without pickling;
  elsewhere it works in turn, and says so once.
- :class:`DaskExecutor`: the jobs of :meth:`~Executor.map` on a ``dask.distributed`` client;
  work that writes files here (a stage's writer, figures) stays on this machine.

Every executor gives the same numbers: each job runs the same code on the same inputs.
"""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import logging
import multiprocessing
import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "Task", "current",
           "use", "thread_map", "join_all", "can_fork", "available_cores", "BACKGROUND_NICENESS"]

T = TypeVar("T")

logger = logging.getLogger(__name__)

#: niceness of work nothing waits for until the end (files and figures, a stage no other needs):
#: it yields the cores to the chain of stages that every later one waits for
BACKGROUND_NICENESS = 10

_PR_SET_PDEATHSIG = 1


def can_fork() -> bool:
    """True when work may be forked here: Linux, and no Python thread but the main one (a fork
    from a multi-threaded process, a Dask worker say, can deadlock in the child)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") \
        and threading.active_count() == 1


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


# ------------------------------------------------------------------------------ tasks
class Task:
    """Work that :meth:`Executor.spawn` ran at once, here: its result (or early value) kept.

    Every task has ``what`` (its name for messages), ``early`` (it hands a value over before it
    ends), :meth:`early_result`, :meth:`join` and :meth:`terminate`.
    """

    def __init__(self, what: str, early: bool, value: object = None, sent: Sequence = ()):
        self.what, self.early, self._value, self._sent = what, early, value, list(sent)

    def early_result(self) -> object:
        """The value the work sent early."""
        if not self._sent:
            raise RuntimeError(f"{self.what}: ended without an early result")
        return self._sent[0]

    def join(self) -> object:
        """The work's result."""
        return self._value

    def terminate(self) -> None:
        """Nothing to stop: the work has ended."""


def _die_with_parent(parent: int) -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the child may outlive a killed parent
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _message(kind: str, value: object, what: str) -> bytes:
    """One pickled message of a child: ``(kind, value)``; an exception or value that does not
    survive pickling becomes a RuntimeError naming it."""
    try:
        payload = pickle.dumps((kind, value))
        if kind == "error":
            pickle.loads(payload)
    except Exception:  # noqa: BLE001
        payload = pickle.dumps(("error", RuntimeError(f"{what}: {type(value).__name__}: {value}")))
    return payload


def _child(fn: Callable[..., object], what: str, early: bool, niceness: int, parent: int,
           out: Any) -> None:
    """The body of a forked task: run ``fn`` and send what it gives (or raises) through ``out``."""
    try:
        _die_with_parent(parent)
        if niceness:
            os.nice(niceness)
        value = fn(lambda v: out.send_bytes(_message("early", v, what))) if early else fn()
        out.send_bytes(_message("done", value, what))
    except BaseException as exc:  # noqa: BLE001 -- carried to the parent, which raises it
        out.send_bytes(_message("error", exc, what))
    finally:
        out.close()


class ForkedTask(Task):
    """``fn()`` in a forked child process (``multiprocessing``'s fork context, a ``Pipe`` back):
    :meth:`join` returns its (picklable) result or raises its exception (type and arguments as
    raised: an :class:`~cavityrom.errors.InputError` keeps its parameter).

    Parameters
    ----------
    fn : callable
        Work without arguments; with ``early``, it takes one: a function ``send(value)`` that
        hands ``value`` to the parent before the work ends (:meth:`early_result`).
    what : str
        Name of the work for messages (``"stage rf"``).
    niceness : int
        Added to the child's nice value (:data:`BACKGROUND_NICENESS` for work nobody waits for).
    early : bool
        ``fn`` sends a first result early (see ``fn``).

    Notes
    -----
    The child dies with its parent (``PR_SET_PDEATHSIG``), so a killed run leaves no writer.
    """

    def __init__(self, fn: Callable[..., object], what: str, niceness: int = 0,
                 early: bool = False):
        super().__init__(what, early)
        context = multiprocessing.get_context("fork")
        self._pipe, out = context.Pipe(duplex=False)
        self._process = context.Process(target=_child, name=what,
                                        args=(fn, what, early, niceness, os.getpid(), out))
        self._process.start()
        out.close()
        self._outcome: tuple[str, object] | None = None   # ("done", value) or ("error", exc)

    def _receive(self) -> None:
        """Read the child's next message (its end of a signal or exit code, when none comes)."""
        try:
            kind, value = pickle.loads(self._pipe.recv_bytes())
        except EOFError:
            self._process.join()
            code = self._process.exitcode
            kind, value = "error", RuntimeError(f"{self.what}: its process ended with " + (
                f"signal {-code}" if code < 0 else f"exit code {code}"))
        if kind == "early":
            self._sent.append(value)
        else:
            self._outcome = (kind, value)

    def early_result(self) -> object:
        """The value the child sent early (waiting for it); its exception if it failed first."""
        while not self._sent and self._outcome is None:
            self._receive()
        if not self._sent:   # it ended (or failed) without sending one: join raises how
            self.join()
        return super().early_result()

    def terminate(self) -> None:
        """Stop the child (SIGTERM) if it is still running; :meth:`join` then reports it."""
        self._process.terminate()

    def join(self) -> object:
        """Wait for the child; return its result, or raise its exception (the first call; later
        calls return the result again, or None after a failure)."""
        while self._outcome is None:
            self._receive()
        self._pipe.close()
        self._process.join()
        kind, value = self._outcome
        if kind == "error":
            self._outcome = ("done", None)
            raise value
        return value


def join_all(tasks: Sequence[Task], failure: BaseException | None = None,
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


# ------------------------------------------------------------------------------ executors
class Executor:
    """What every executor offers: :meth:`map`, :meth:`spawn`, :attr:`threads`, :attr:`background`.

    Attributes
    ----------
    threads : int
        How many threads a loop of independent solves here (the (support, harmonic) eigen
        solves) may use: 1 means a plain loop.
    """

    threads: int = 1

    @property
    def background(self) -> bool:
        """True when :meth:`spawn` runs work beside this process (False: at once, here)."""
        return False

    def map(self, jobs: Sequence[Callable[[], T]], what: str = "work",
            local: bool = False) -> list[T]:
        """Results of ``jobs`` (callables without arguments), in order.

        Parameters
        ----------
        jobs : sequence of callable
            Independent work (the supports of one stage, its figures).
        what : str
            Name of the work for messages.
        local : bool
            The jobs write files on this machine (figures): an executor whose workers may be
            elsewhere runs them here.

        Raises
        ------
        Exception
            The first failed job's exception, once every job has ended (in turn: at once).
        """
        return [job() for job in jobs]

    def spawn(self, fn: Callable[..., object], what: str, early: bool = False,
              niceness: int = 0) -> Task:
        """Start ``fn`` as a background task (here: run it at once; its exception is raised).

        Parameters
        ----------
        fn : callable
            Work without arguments; with ``early``, it takes ``send(value)``, which hands a value
            over before the work ends (:meth:`Task.early_result`).
        what : str
            Name of the work for messages (``"stage rf"``).
        early : bool
            ``fn`` sends a first result early.
        niceness : int
            Added to the nice value of a child process that runs it (none here).
        """
        sent: list = []
        value = fn(sent.append) if early else fn()
        return Task(what, early, value, sent)


class SerialExecutor(Executor):
    """Everything in turn, in this process and this thread: no child process, no thread."""


class ProcessExecutor(Executor):
    """Local processes: forked children (``multiprocessing``'s fork context) and ``workers``
    threads for the solve loops.

    Parameters
    ----------
    workers : int, optional
        Processes of :meth:`map` at once (this one included) and threads of a solve loop
        (default: the cores this process may run on). ``1`` starts no child process.

    Notes
    -----
    Where forking is not safe (:func:`can_fork`: not Linux, or another Python thread alive, as in
    a Dask worker) the work runs in turn here, and the first time a log line says so.
    """

    def __init__(self, workers: int | None = None):
        self.workers = available_cores() if workers is None else max(1, int(workers))
        self.threads = self.workers
        self._told = False

    def _forks(self, jobs: int = 2) -> bool:
        if self.workers < 2 or jobs < 2:
            return False
        if can_fork():
            return True
        if not self._told:
            self._told = True
            logger.info("forking is not safe here (%d Python threads): work in turn",
                        threading.active_count())
        return False

    @property
    def background(self) -> bool:
        return self._forks()

    def map(self, jobs: Sequence[Callable[[], T]], what: str = "work",
            local: bool = False) -> list[T]:
        """Results of ``jobs``, in order, from ``workers`` processes at once: this one and forked
        children, each taking every ``workers``-th job in turn (see :meth:`Executor.map`)."""
        processes = min(len(jobs), self.workers)
        if not self._forks(processes):
            return [job() for job in jobs]
        groups = [list(jobs[i::processes]) for i in range(processes)]
        tasks = [ForkedTask(lambda group=group: [job() for job in group], f"{what} ({i})")
                 for i, group in enumerate(groups[1:], start=1)]
        here, failure = None, None
        try:
            here = [job() for job in groups[0]]
        except BaseException as exc:  # noqa: BLE001 -- raised by join_all, after the children
            failure = exc
        results: list = [None] * len(jobs)
        for i, part in enumerate([here, *join_all(tasks, failure)]):
            results[i::processes] = part
        return results

    def spawn(self, fn: Callable[..., object], what: str, early: bool = False,
              niceness: int = 0) -> Task:
        """``fn`` in a forked child (:class:`ForkedTask`), or at once here where that is not
        safe or ``workers`` is 1 (see :meth:`Executor.spawn`)."""
        if not self._forks():
            return super().spawn(fn, what, early)
        return ForkedTask(fn, what, niceness=niceness, early=early)


class DaskExecutor(Executor):
    """The jobs of :meth:`map` on a ``dask.distributed`` client (pickled with cloudpickle).

    Parameters
    ----------
    client : distributed.Client
    threads : int, optional
        Threads of a solve loop in this process (default: its cores).

    Notes
    -----
    Work that writes files here (:meth:`spawn`, ``map(..., local=True)``) runs on this machine,
    through a :class:`ProcessExecutor` (in turn: a client's process has threads).
    """

    def __init__(self, client: Any, threads: int | None = None):
        self.client = client
        self.here = ProcessExecutor(threads)
        self.threads = self.here.threads

    @property
    def background(self) -> bool:
        return self.here.background

    def map(self, jobs: Sequence[Callable[[], T]], what: str = "work",
            local: bool = False) -> list[T]:
        if local:
            return self.here.map(jobs, what)
        from distributed import wait

        futures = [self.client.submit(job, pure=False, key=f"{what}-{i}-{os.urandom(4).hex()}")
                   for i, job in enumerate(jobs)]
        wait(futures)
        failure = next((f.exception() for f in futures if f.status == "error"), None)
        if failure is not None:
            raise failure
        return self.client.gather(futures)

    def spawn(self, fn: Callable[..., object], what: str, early: bool = False,
              niceness: int = 0) -> Task:
        return self.here.spawn(fn, what, early, niceness)


# ------------------------------------------------------------------------------ the current one
_DEFAULT = ProcessExecutor()
_CURRENT: contextvars.ContextVar[Executor | None] = contextvars.ContextVar("cavityrom_executor",
                                                                          default=None)


def current() -> Executor:
    """The executor of this run (:func:`use`); default: a :class:`ProcessExecutor` of every core."""
    return _CURRENT.get() or _DEFAULT


@contextlib.contextmanager
def use(executor: Executor) -> Iterator[Executor]:
    """Make ``executor`` the :func:`current` one inside the ``with`` block (this thread, and the
    child processes forked from it)."""
    token = _CURRENT.set(executor)
    try:
        yield executor
    finally:
        _CURRENT.reset(token)


def thread_map(fn: Callable[[Any], T], items: Iterable[Any], threads: int | None = None) -> list[T]:
    """``[fn(item) for item in items]`` on up to ``threads`` threads (default: the current
    executor's :attr:`~Executor.threads`); one thread is a plain loop here.

    Meant for solves that release the GIL (sparse factorisations, ARPACK).
    """
    items = list(items)
    threads = min(len(items), current().threads if threads is None else max(1, int(threads)))
    if threads <= 1:
        return [fn(item) for item in items]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(fn, items))
