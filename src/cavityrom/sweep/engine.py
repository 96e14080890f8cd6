"""Running sample tasks on dask.distributed: a LocalCluster by default, or an existing scheduler.

:func:`connect` gives a ``Client``: a ``LocalCluster`` of ``workers`` processes with one thread
each (Dask's nanny starts them with ``OMP_NUM_THREADS=1`` and friends; the task also pins BLAS with
``threadpoolctl``), or a client of the scheduler at ``tcp://HOST:PORT`` after a quick reachability
check (an unreachable address is an :class:`~cavityrom.errors.InputError` within seconds).
:func:`run_tasks` submits one task per sample (key = the sample's hash, ``retries`` for a task
that raised; tasks of a worker that died are rerun by the scheduler) and hands each row to a
callback as it finishes, logging done/total, the rate and an ETA.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any
from urllib.parse import urlparse

from .._environ import environment
from ..errors import InputError

__all__ = ["check_scheduler", "check_scheduler_address", "check_workers", "max_workers", "connect",
           "run_tasks", "Progress", "CONNECT_TIMEOUT_S", "WORKER_WAIT_S", "WORKERS_PER_CORE"]

logger = logging.getLogger(__name__)

#: seconds to reach a --scheduler address
CONNECT_TIMEOUT_S = 5.0
#: seconds to wait for a first worker of an existing cluster
WORKER_WAIT_S = 60.0
#: most local worker processes per core (``--workers``): more only share the cores and the memory
WORKERS_PER_CORE = 4
#: BLAS/OpenMP thread variables pinned to 1 in worker processes
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def max_workers() -> int:
    """The largest ``--workers``: :data:`WORKERS_PER_CORE` times ``os.cpu_count()``."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def check_workers(value: Any, parameter: str = "--workers", minimum: int = 1) -> int | None:
    """``value`` as a worker count in ``[minimum, max_workers()]`` (None stays None: the default).

    Parameters
    ----------
    value : int or str or None
        As given on the command line or to the library.
    parameter : str
        The option named in a refusal.
    minimum : int
        The smallest count allowed (0 where 0 means "no cluster").

    Returns
    -------
    int or None

    Raises
    ------
    InputError
        Not an integer, or outside the range (each worker is a process with its own FE
        solves: far more than the cores only share them and multiply the memory).
    """
    if value is None:
        return None
    hi = max_workers()
    allowed = (f"an integer in [{minimum}, {hi}] ({WORKERS_PER_CORE} per core of the "
               f"{os.cpu_count() or 1} here)")
    n = None
    if not isinstance(value, bool):
        try:
            n = int(str(value).strip())  # "2.5", "two" and 2.5 are refused
        except ValueError:
            n = None
    if n is None or not minimum <= n <= hi:
        raise InputError(parameter, f"must be {allowed}, got {value!r}")
    return n


def check_scheduler_address(address: Any, parameter: str = "--scheduler") -> tuple[str, int]:
    """(host, port) of a ``tcp://HOST:PORT`` address, checked without connecting.

    Raises
    ------
    InputError
        Not a string, another scheme, no host, or a port that is not an integer in [1, 65535].

    Examples
    --------
    >>> check_scheduler_address("tcp://127.0.0.1:8786")
    ('127.0.0.1', 8786)
    >>> check_scheduler_address("tcp://127.0.0.1:99999")
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: --scheduler: must be tcp://HOST:PORT with a port in [1, 65535], got 'tcp://127.0.0.1:99999'
    """
    text = address.strip() if isinstance(address, str) else ""
    form = f"must be tcp://HOST:PORT with a port in [1, 65535], got {address!r}"
    if not text or any(c.isspace() for c in text):
        raise InputError(parameter, form)
    url = urlparse(text if "://" in text else f"tcp://{text}")
    try:
        port = url.port
    except ValueError:  # not an integer, or out of 0-65535
        raise InputError(parameter, form) from None
    if url.scheme != "tcp" or not url.hostname or port is None or not 1 <= port <= 65535 \
            or url.path not in ("", "/") or url.query or url.fragment:
        raise InputError(parameter, form)
    return url.hostname, port


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT_S) -> str:
    """``address`` (``tcp://HOST:PORT``) if a TCP connection to it opens within ``timeout`` s."""
    host, port = check_scheduler_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except (OSError, UnicodeError) as exc:
        raise InputError("--scheduler", f"no Dask scheduler reachable at {address} ({exc}); "
                                        "start one with `dask scheduler` or leave out --scheduler "
                                        "for a local cluster") from None
    return f"tcp://{host}:{port}"


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: of a new LocalCluster, or of the scheduler at ``scheduler``, or,
    when neither is asked for and the run's executor is a Dask one
    (:func:`cavityrom.executor.current`), that executor's client. While it is open, the run's
    executor is that client (:class:`~cavityrom.executor.DaskExecutor`)."""
    from ..executor import DaskExecutor, current, use

    chosen = current()
    if workers is None and scheduler is None and isinstance(chosen, DaskExecutor):
        yield chosen.client
        return
    with _client(workers, scheduler) as client, use(DaskExecutor(client)):
        yield client


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        address = check_scheduler(scheduler)
        with Client(address, timeout=f"{CONNECT_TIMEOUT_S:g}s") as client:
            try:
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise InputError("--scheduler", f"no worker joined {address} within "
                                                f"{WORKER_WAIT_S:g} s; start one with "
                                                f"`dask worker {address}`") from None
            logger.info("sweep: scheduler %s, %d workers", address,
                        len(client.scheduler_info(n_workers=-1)["workers"]))
            yield client
        return
    n = workers or os.cpu_count() or 1
    # one BLAS thread per worker: the worker processes inherit the variables
    with environment({k: "1" for k in _THREAD_VARS}), \
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                         dashboard_address=":0", host="127.0.0.1") as cluster, \
            Client(cluster) as client:
        logger.info("sweep: local cluster of %d workers (1 thread each)", n)
        yield client


class Progress:
    """done/total with the rate and an ETA, logged at most every ``every_s`` seconds."""

    def __init__(self, total: int, skipped: int = 0, every_s: float = 2.0):
        self.total, self.skipped, self.every_s = total, skipped, every_s
        self.done, self.t0, self._last = 0, time.perf_counter(), -1e9

    def update(self, n: int = 1) -> None:
        self.done += n
        now = time.perf_counter()
        if now - self._last < self.every_s and self.done < self.total:
            return
        self._last = now
        elapsed = now - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        width = 24
        filled = int(width * (self.done + self.skipped) / max(self.total + self.skipped, 1))
        logger.info("sweep: [%s%s] %d/%d samples, %.1f per min, ETA %s", "#" * filled,
                    "." * (width - filled), self.done + self.skipped, self.total + self.skipped,
                    60 * rate, "-" if eta == float("inf") else f"{eta:.0f} s")


def run_tasks(client: Any, func: Callable[..., dict], tasks: Sequence[tuple[str, tuple]],
              on_result: Callable[[str, dict], None], retries: int = 2,
              skipped: int = 0) -> None:
    """Run ``func(*args)`` for every ``(key, args)`` on ``client``; ``on_result(key, row)`` as
    each finishes (in completion order). A task that still fails after ``retries`` reruns raises."""
    from distributed import as_completed

    progress = Progress(len(tasks), skipped)
    futures = [client.submit(func, *args, key=f"cavityrom-sample-{key}", retries=retries,
                             pure=False) for key, args in tasks]
    names = {f.key: key for f, (key, _) in zip(futures, tasks)}
    try:
        for future in as_completed(futures):
            row = future.result()
            on_result(names[future.key], row)
            progress.update()
    finally:
        for f in futures:
            f.release()
