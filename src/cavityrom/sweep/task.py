"""The task of one sample: a pure function from a config to a row (runs on a Dask worker).

:func:`evaluate` rebuilds and validates the config, evaluates the stages its outputs need through
the stage graph (:func:`cavityrom.graph.evaluate`, in memory, with the stage options the outputs
ask for: :func:`~cavityrom.sweep.outputs.stage_wants`) with BLAS pinned to one thread, and returns
the outputs. The geometry stage's artifact (the mesh) is kept per worker process, keyed by the
geometry stage's digest, so a worker meshes each distinct geometry once however many materials
it sees.
"""

from __future__ import annotations

import os
import socket
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

__all__ = ["evaluate", "clear_cache", "sample_row", "LRUCache", "MESH_CACHE_SIZE"]

#: geometries kept per worker process
MESH_CACHE_SIZE = 16


class LRUCache(OrderedDict):
    """Key -> artifact kept per worker process, the least recently used dropped beyond ``size``."""

    def __init__(self, size: int):
        super().__init__()
        self.size = size

    def __getitem__(self, key):
        self.move_to_end(key)
        return super().__getitem__(key)

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        while len(self) > self.size:
            self.popitem(last=False)


#: geometry stage digest -> its artifact
_MESHES = LRUCache(MESH_CACHE_SIZE)


def clear_cache() -> None:
    """Forget the cached meshes of this process."""
    _MESHES.clear()


def sample_row(config: dict[str, Any], outputs: Sequence[str], artifacts_of: Any,
               defaults: dict[str, Any]) -> dict[str, Any]:
    """The row of one sample: ``artifacts_of(cfg)`` gives the stage artifacts and the row's extra
    fields (``defaults`` when it raised), the outputs are computed from them, BLAS pinned to one
    thread; a :class:`~cavityrom.errors.SolverError` or :class:`~cavityrom.errors.InputError`
    gives ``"error"`` and no outputs (the sample is recorded as failed, not retried)."""
    from threadpoolctl import threadpool_limits

    from ..config import config_from_dict
    from ..errors import InputError, SolverError
    from ..stage import source_digest
    from .outputs import OUTPUTS

    t0 = time.perf_counter()
    cfg = config_from_dict(config)
    row: dict[str, Any] = {}
    extra, error = dict(defaults), None
    with threadpool_limits(1):
        try:
            artifacts, found = artifacts_of(cfg)
            extra.update(found)
            for name in outputs:
                row.update(OUTPUTS[name].compute(artifacts, cfg))
        except (SolverError, InputError) as exc:
            error, row = str(exc), {}
    return {"outputs": row, "error": error, "code": source_digest(),
            "elapsed_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}", **extra}


def evaluate(config: dict[str, Any], outputs: Sequence[str]) -> dict[str, Any]:
    """The row of one sample.

    Parameters
    ----------
    config : dict
        The sample's whole config (``Config.to_dict()``), validated again here.
    outputs : sequence of str
        Output names of :data:`~cavityrom.sweep.outputs.OUTPUTS`.

    Returns
    -------
    dict
        ``{"outputs": {column: float or None}, "code": source digest, "elapsed_s",
        "mesh_reused", "worker"}``; a :class:`~cavityrom.errors.SolverError` gives
        ``"error"`` and no outputs (the sample is recorded as failed, not retried).
    """
    from ..graph import evaluate as evaluate_stages
    from .outputs import stage_wants

    def artifacts_of(cfg):
        artifacts, from_memo = evaluate_stages(cfg, stage_wants(outputs), memo=_MESHES,
                                               memo_stages=("geometry",))
        return artifacts, {"mesh_reused": "geometry" in from_memo}

    return sample_row(config, outputs, artifacts_of, {"mesh_reused": False})
