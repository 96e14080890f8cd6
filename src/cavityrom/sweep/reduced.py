"""``cavityrom sweep --method reduced``: the samples of a study from one reduced-basis model.

:func:`reduced_model` builds the model of a spec (:func:`cavityrom.rb.build_reduced_model`) over
the spec's box: a grid axis spans its values, a sampled key its distribution cut at the
:data:`BOX_QUANTILE` quantiles (uniform: its bounds). :func:`evaluate_reduced` is the task of one
sample: the modes from the model (:meth:`cavityrom.rb.ReducedModel.solve`, with its error
estimate; a full solve where the estimate exceeds the tolerance), then every other stage the
outputs need through the stage graph on the moved mesh, exactly as a full sample: the static
figures (stiffness, df/dL, K_L, df/dp) are full FE static solves on the moved mesh (one
factorisation per clamp set and sample), and the RF π mode a full solve per distinct inner
contour (kept per worker: wall thickness, material and end masses do not change it).

On Dask, the model is scattered to every worker once (``broadcast``) and each task receives a
reference to it; a worker's enrichments stay in its copy.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

from ..config import Config
from ..errors import InputError

__all__ = ["BOX_QUANTILE", "box_parameters", "check_reduced_spec", "reduced_model",
           "evaluate_reduced", "METHODS", "check_method"]

logger = logging.getLogger(__name__)

#: the box of a sampled key: its distribution between these quantiles (normal: ±3.29 sd)
BOX_QUANTILE = 0.0005
#: ``--method`` values
METHODS = ("full", "reduced")
#: config sections a reduced study may vary (the moved mesh follows them)
VARIABLE_SECTIONS = ("geometry", "material")
#: RF results kept per worker process, by inner contour
RF_CACHE_SIZE = 8
_RF: "OrderedDict[str, Any]" = OrderedDict()


def check_method(value: Any, parameter: str = "--method") -> str:
    """``value`` if it is one of :data:`METHODS`."""
    if value not in METHODS:
        raise InputError(parameter, f"must be one of {', '.join(METHODS)}, got {value!r}")
    return value


def _split_key(key: str) -> tuple[str, int | None]:
    if key.endswith("]") and "[" in key:
        name, item = key[:-1].split("[", 1)
        return name, int(item)
    return key, None


def check_reduced_spec(spec: Any, base: Config) -> None:
    """Every varied key must keep the mesh topology (geometry and material keys, not the cells
    or the rings), and be real-valued.

    Raises
    ------
    InputError
        Naming ``--method`` and the key.
    """
    from ..rb.model import TOPOLOGY_KEYS

    for key in spec.keys:
        name, _ = _split_key(key)
        section = name.split(".")[0]
        if any(name == k or name.startswith(k + ".") for k in TOPOLOGY_KEYS):
            raise InputError("--method", f"reduced: {key} changes the mesh topology (cells, "
                                         "rings), so one moved mesh cannot follow it; use "
                                         "--method full")
        if section not in VARIABLE_SECTIONS:
            raise InputError("--method", f"reduced: {key} is not a geometry or material key; "
                                         "the reduced model varies only those (use --method full)")
    for axis in spec.axes:
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in axis.values):
            raise InputError("--method", f"reduced: {axis.key} takes non-numeric values; use "
                                         "--method full")
    if base.supports.end_spring:
        raise InputError("--method", "reduced: the elastic end support (supports.end_spring) is "
                                     "not part of the reduced model; use --method full")


def box_parameters(spec: Any, base: Config, quantile: float = BOX_QUANTILE) -> tuple:
    """The box of ``spec`` as calibration parameters (key, item, lo, hi; module docstring)."""
    from ..calibrate.parameters import Parameter
    from ..config import key_spec

    params = []
    for axis in spec.axes:
        lo, hi = float(min(axis.values)), float(max(axis.values))
        params.append((axis.key, lo, hi))
    for dist in spec.distributions:
        lo, hi = (float(v) for v in dist.from_unit([quantile, 1.0 - quantile])) \
            if dist.kind == "normal" else (dist.a, dist.b)
        params.append((dist.key, lo, hi))
    out = []
    data = base.to_dict()
    for key, lo, hi in params:
        name, item = _split_key(key)
        node: Any = data
        for part in name.split("."):
            node = node[part]
        is_list = isinstance(node, (list, tuple))
        start = float(node[item] if item is not None else
                      (sum(node) / len(node) if is_list else node))
        if hi <= lo:   # a one-value axis: a box of zero width around it
            hi = lo
        out.append(Parameter(name, item, lo, hi, min(max(start, lo), hi),
                             key_spec(name).bound.unit, is_list))
    return tuple(out)


def reduced_model(spec: Any, base: Config, tolerance: float | None = None, **options: Any):
    """The offline phase of a reduced study: :func:`cavityrom.rb.build_reduced_model` over the box
    of ``spec`` around ``base``.

    Parameters
    ----------
    spec : SweepSpec
    base : Config
    tolerance : float, optional
        Relative frequency error (default :data:`cavityrom.rb.DEFAULT_TOLERANCE`).
    **options
        ``training``, ``max_snapshots``, ``seed`` of :func:`cavityrom.rb.build_reduced_model`.

    Returns
    -------
    ReducedModel
    """
    from ..rb import DEFAULT_TOLERANCE, build_reduced_model

    check_reduced_spec(spec, base)
    return build_reduced_model(base, box_parameters(spec, base),
                               DEFAULT_TOLERANCE if tolerance is None else tolerance, **options)


def _inner_contour_key(config: Config) -> str:
    import json

    data = config.to_dict()
    geometry = {k: v for k, v in data["geometry"].items()
                if k not in ("wall_thickness_mm", "end_mass_kg", "stiffening_rings")}
    return json.dumps([geometry, data.get("rf")], sort_keys=True)


def evaluate_reduced(model: Any, config: dict[str, Any], outputs: Sequence[str]) -> dict[str, Any]:
    """The row of one sample from the reduced ``model`` (the reduced twin of
    :func:`cavityrom.sweep.task.evaluate`, same keys, plus ``method`` and ``error_estimate``)."""
    from threadpoolctl import threadpool_limits

    from ..config import config_from_dict
    from ..errors import SolverError
    from ..graph import evaluate as evaluate_stages
    from ..stage import source_digest
    from .outputs import OUTPUTS, stage_wants

    t0 = time.perf_counter()
    cfg = config_from_dict(config)
    row: dict[str, Any] = {}
    error, method, estimate = None, "reduced", None
    with threadpool_limits(1):
        try:
            solution = model.solve(cfg)
            method = solution.method
            estimate = solution.error_estimate
            given = {"geometry": solution.modal.cavity, "modes": solution.modal}
            wants = stage_wants(outputs)
            if "rf" in _needed(wants):
                key = _inner_contour_key(cfg)
                if key not in _RF:
                    _RF[key] = evaluate_stages(cfg, {"rf": {}},
                                               given={"geometry": given["geometry"]})[0]["rf"]
                    while len(_RF) > RF_CACHE_SIZE:
                        _RF.popitem(last=False)
                given["rf"] = _RF[key]
            artifacts, _ = evaluate_stages(cfg, wants, given=given)
            for name in outputs:
                row.update(OUTPUTS[name].compute(artifacts, cfg))
        except (SolverError, InputError) as exc:
            error, row = str(exc), {}
    return {"outputs": row, "error": error, "code": source_digest(),
            "elapsed_s": time.perf_counter() - t0, "mesh_reused": True,
            "worker": f"{socket.gethostname()}:{os.getpid()}", "method": method,
            "error_estimate": estimate}


def _needed(wants: dict) -> set[str]:
    from ..graph import wanted_stages

    return {st.name for st in wanted_stages(wants)}
