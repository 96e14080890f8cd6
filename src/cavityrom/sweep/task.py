"""The task of one sample: a pure function from a config to a row (runs on a Dask worker).

:func:`evaluate` rebuilds and validates the config, runs the stages the outputs need through
:data:`~cavityrom.sweep.outputs.STEPS` (each with its registry stage's config part) with BLAS
pinned to one thread, and returns the outputs. The geometry stage's artifact (the mesh) is cached
per worker process, keyed by the geometry stage's digest, so a worker meshes each distinct geometry
once however many materials it sees.
"""

from __future__ import annotations

import os
import socket
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

__all__ = ["evaluate", "clear_cache", "MESH_CACHE_SIZE"]

#: geometries kept per worker process
MESH_CACHE_SIZE = 16

_MESHES: "OrderedDict[str, Any]" = OrderedDict()


def clear_cache() -> None:
    """Forget the cached meshes of this process."""
    _MESHES.clear()


def _cavity(part: Any, digest: str) -> tuple[Any, bool]:
    from .outputs import STEPS

    if digest in _MESHES:
        _MESHES.move_to_end(digest)
        return _MESHES[digest], True
    cavity = STEPS["geometry"]({}, part)
    _MESHES[digest] = cavity
    while len(_MESHES) > MESH_CACHE_SIZE:
        _MESHES.popitem(last=False)
    return cavity, False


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
        "mesh_reused", "worker"}``; a :class:`~cavityrom.errors.SolverError`, or an
        :class:`~cavityrom.errors.InputError` that only the computation finds (e.g. no TM010
        passband below the pipe's cut-off at this point; every cheap check ran on every point
        before the sweep started), gives ``"error"`` and no outputs (the sample is recorded
        as failed, not retried, and the other points go on).
    """
    from threadpoolctl import threadpool_limits

    from ..config import config_from_dict
    from ..errors import InputError, SolverError
    from ..registry import stage_named
    from ..stage import source_digest, stage_digest
    from .outputs import OUTPUTS, STEPS, stages_needed

    t0 = time.perf_counter()
    cfg = config_from_dict(config)
    stages = stages_needed(outputs)
    direct = {s for name in outputs for s in OUTPUTS[name].needs}
    artifacts: dict[str, Any] = {}
    reused = False
    row: dict[str, Any] = {}
    error = None
    with threadpool_limits(1):
        try:
            for name in stages:
                st = stage_named(name)
                part = st.part(cfg)
                inputs = {u: artifacts[u] for u in st.upstream if u in artifacts}  # optional ones
                if name == "geometry":
                    artifacts[name], reused = _cavity(part, stage_digest(st, cfg, {}))
                elif name == "modes":  # eigen solves only when an output reads the modes
                    artifacts[name] = STEPS[name](inputs, part, solve="modes" in direct)
                else:
                    artifacts[name] = STEPS[name](inputs, part)
            for name in outputs:
                row.update(OUTPUTS[name].compute(artifacts, cfg))
        except (SolverError, InputError) as exc:
            error, row = str(exc), {}
    return {"outputs": row, "error": error, "code": source_digest(),
            "elapsed_s": time.perf_counter() - t0, "mesh_reused": reused,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
