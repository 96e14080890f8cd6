"""``cavityrom sweep --method reduced``: the samples of a study from one reduced-basis model.

:func:`reduced_model` builds the model of a spec (:func:`cavityrom.rb.build_reduced_model`) over
the spec's box: a grid axis spans its values, a sampled key its distribution cut at the
:data:`BOX_QUANTILE` quantiles (uniform: its bounds). :func:`evaluate_reduced` is the task of one
sample: the modes from the model (:meth:`cavityrom.rb.ReducedModel.solve`, with its error
estimate; a full solve where the estimate exceeds the tolerance). Outputs that need the modes'
rows alone (:data:`MESH_FREE_OUTPUTS`) come from the mesh-free online phase; for the others,
every other stage the outputs need runs through the stage graph on the moved mesh, exactly as a
full sample: the static
figures (stiffness, df/dL, K_L, df/dp) are full FE static solves on the moved mesh (one
factorisation per clamp set and sample), and the RF π mode a full solve per distinct inner
contour (kept per worker: wall thickness, material and end masses do not change it).

On Dask, the model is scattered to every worker once (``broadcast``) and each task receives a
reference to it; a worker's enrichments stay in its copy.
"""

from __future__ import annotations

import logging
import typing
from collections.abc import Sequence
from typing import Any

from ..config import Config
from ..errors import InputError
from .task import LRUCache

__all__ = ["MESH_FREE_OUTPUTS", "BOX_QUANTILE", "box_parameters", "check_reduced_spec", "reduced_model",
           "evaluate_reduced", "METHODS", "check_method"]

logger = logging.getLogger(__name__)

#: the box of a sampled key: its distribution between these quantiles (normal: ±3.29 sd)
BOX_QUANTILE = 0.0005
#: ``--method`` values
METHODS = ("full", "reduced")
#: outputs a sample computes from the reduced rows alone (the mesh-free online phase of
#: :mod:`cavityrom.rb.model`; ``mass`` moves the mesh, which costs no assembly)
MESH_FREE_OUTPUTS = ("lowest", "mass")
#: RF results kept per worker process, by inner contour
RF_CACHE_SIZE = 8
_RF = LRUCache(RF_CACHE_SIZE)


def check_method(value: Any, parameter: str = "--method") -> str:
    """``value`` if it is one of :data:`METHODS`."""
    if value not in METHODS:
        raise InputError(parameter, f"must be one of {', '.join(METHODS)}, got {value!r}")
    return value


def check_reduced_spec(spec: Any, base: Config) -> None:
    """Every varied key must keep the mesh topology (:func:`cavityrom.rb.model.check_varied_key`)
    and take numbers; the base config must be one a reduced model stands for.

    Raises
    ------
    InputError
        Naming ``--method`` and the key.
    """
    from ..rb.model import check_reduced_config, check_varied_key

    for key in spec.keys:
        check_varied_key(key)
    for axis in spec.axes:
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in axis.values):
            raise InputError("--method", f"reduced: {axis.key} takes non-numeric values; use "
                                         "--method full")
    check_reduced_config(base)


def box_parameters(spec: Any, base: Config, quantile: float = BOX_QUANTILE) -> tuple:
    """The box of ``spec`` as calibration parameters (key, item, lo, hi; module docstring)."""
    from ..calibrate.parameters import Parameter, current_value
    from ..config import key_spec
    from .points import split_item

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
        name, item = split_item(key)
        spec_ = key_spec(name)
        start = current_value(data, name, item)
        out.append(Parameter(name, item, lo, hi, min(max(start, lo), hi), spec_.bound.unit,
                             typing.get_origin(spec_.type) is tuple))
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
        ``training``, ``max_snapshots``, ``seed``, ``statics`` of
        :func:`cavityrom.rb.build_reduced_model` (``statics`` by default when the outputs hold
        ``stiffness`` or ``tuning`` and the box separates: :mod:`cavityrom.rb.statics`).

    Returns
    -------
    ReducedModel
    """
    from ..rb import DEFAULT_TOLERANCE, build_reduced_model
    from ..rb.affine import is_affine
    from ..rb.statics import STATIC_OUTPUTS

    check_reduced_spec(spec, base)
    params = box_parameters(spec, base)
    options.setdefault("statics", bool(set(spec.outputs) & set(STATIC_OUTPUTS)) and is_affine(params))
    return build_reduced_model(base, params, DEFAULT_TOLERANCE if tolerance is None else tolerance,
                               **options)


def _inner_contour_key(config: Config) -> str:
    import json

    data = config.to_dict()
    geometry = {k: v for k, v in data["geometry"].items()
                if k not in ("wall_thickness_mm", "end_mass_kg", "stiffening_rings")}
    return json.dumps([geometry, data.get("rf")], sort_keys=True)


def evaluate_reduced(model: Any, config: dict[str, Any], outputs: Sequence[str]) -> dict[str, Any]:
    """The row of one sample from the reduced ``model``: the row of
    :func:`cavityrom.sweep.task.evaluate` (:func:`~cavityrom.sweep.task.sample_row`), plus
    ``method`` and ``error_estimate``."""
    from ..graph import evaluate as evaluate_stages
    from ..rb.statics import STATIC_OUTPUTS
    from .outputs import stage_wants, stages_needed
    from .task import sample_row

    def artifacts_of(cfg):
        wanted = set(outputs)
        statics = wanted & set(STATIC_OUTPUTS)
        free = set(MESH_FREE_OUTPUTS) | (set(STATIC_OUTPUTS) if model.statics is not None else set())
        solution = model.solve(cfg, mesh_free=wanted <= free)
        found = {"method": solution.method, "error_estimate": solution.error_estimate}
        # rows alone (mesh-free, or the basis on the moved mesh where the mesh-free estimate
        # was too large): the statics from the reduced static basis where it holds
        if wanted <= free and solution.method == "reduced":
            artifacts = {"modes": solution.modal}
            if "mass" in wanted:
                artifacts["geometry"] = model.moved_cavity(cfg) if solution.mesh_free \
                    else solution.modal.cavity
            figures = model.solve_statics(cfg) if statics else None
            galerkin = max((figures.galerkin[o] for o in statics), default=0.0) if figures else 0.0
            if not statics or (figures is not None and galerkin <= model.tolerance):
                if figures is not None:
                    artifacts["detuning"] = figures
                    found["error_estimate"] = max([found["error_estimate"]] +
                                                  [figures.estimates[o] for o in statics])
                return artifacts, found
            logger.info("reduced statics: estimate %.2e > tolerance %.1e: the full statics on "
                        "the moved mesh", galerkin, model.tolerance)
            if solution.mesh_free:
                solution = model.solve(cfg, mesh_free=False)
                found = {"method": solution.method, "error_estimate": solution.error_estimate}
        given = {"geometry": solution.modal.cavity, "modes": solution.modal}
        if "rf" in stages_needed(outputs):
            key = _inner_contour_key(cfg)
            if key not in _RF:
                _RF[key] = evaluate_stages(cfg, {"rf": {}},
                                           given={"geometry": given["geometry"]})[0]["rf"]
            given["rf"] = _RF[key]
        artifacts, _ = evaluate_stages(cfg, stage_wants(outputs), given=given)
        return artifacts, found

    return sample_row(config, outputs, artifacts_of,
                      {"mesh_reused": True, "method": "reduced", "error_estimate": None})
