"""The model side of a calibration: a config -> the 3-D mode listing of the target supports.

:func:`model_listing` is a pure function of a config dict (so it runs on a Dask worker as well
as here). It uses two exact shortcuts:

- The stiffness is linear in Young's modulus at a fixed Poisson ratio and the volume mass is
  linear in the density, so λ = ω² scales exactly with E/ρ: the FE solve is done at a canonical
  E (and ρ, when there is no end mass, which does not scale with ρ) and the frequencies are
  scaled by sqrt(E/E_ref · ρ_ref/ρ). An E (or ρ) change therefore costs no solve at all, and
  d ln f / d ln E = 1/2, d ln f / d ln ρ = −1/2 exactly (the eigenvalue derivative
  dλ = φᵀ(dK − λ dM)φ with dK = K/E dE, dM = M/ρ dρ).
- Meshes (the geometry stage's artifact) and solves are cached per process, keyed by the
  geometry + mesh and by the canonical config.

:class:`SerialEvaluator` runs the configs in this process; :class:`DaskEvaluator` maps them on
the sweep engine's Dask client (:func:`cavityrom.sweep.engine.connect`: a LocalCluster or an
existing scheduler).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from typing import Any

__all__ = ["Entry", "model_listing", "SerialEvaluator", "DaskEvaluator", "E_REF_GPA",
           "RHO_REF_KG_M3", "scales_with_density", "clear_caches"]

logger = logging.getLogger(__name__)

#: canonical Young's modulus and density of the cached solves
E_REF_GPA = 100.0
RHO_REF_KG_M3 = 8000.0
_CACHE_SIZE = 32
_MESHES: "OrderedDict[str, Any]" = OrderedDict()
_SOLVES: "OrderedDict[str, Any]" = OrderedDict()

#: one listed mode: (frequency_hz, family, harmonic, index, copy)
Entry = tuple


def clear_caches() -> None:
    """Forget the meshes and solves cached in this process."""
    _MESHES.clear()
    _SOLVES.clear()


def _remember(cache: OrderedDict, key: str, value: Any) -> Any:
    cache[key] = value
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)
    return value


def scales_with_density(config: dict) -> bool:
    """True when every mass is volume mass (no end mass), so that f ∝ 1/sqrt(ρ) exactly."""
    return not any(config["geometry"].get("end_mass_kg", (0.0, 0.0)))


def model_listing(config: dict, supports: Sequence[str]) -> dict[str, list[Entry]]:
    """The 3-D listing (:func:`cavityrom.compare.listing.listing_3d`) of every support.

    Parameters
    ----------
    config : dict
        A whole config (``Config.to_dict()``), validated here.
    supports : sequence of str
        Supports to solve (``modes.harmonics`` and ``modes.count`` of the config apply).

    Returns
    -------
    dict
        support -> elastic entries ``(frequency_hz, family, harmonic, index, copy)``, sorted by
        frequency; f = f_ref · sqrt((E/E_ref)(ρ_ref/ρ)) (module docstring).
    """
    from ..compare.listing import listing_3d
    from ..config import config_from_dict
    from ..fem import solve
    from ..geometry import build

    cfg = config_from_dict(config)
    canon = json.loads(json.dumps(config))
    canon.pop("limits", None)
    canon["material"]["youngs_modulus_gpa"] = E_REF_GPA
    factor = cfg.material.youngs_modulus_gpa / E_REF_GPA
    if scales_with_density(config):
        canon["material"]["density_kg_m3"] = RHO_REF_KG_M3
        factor *= RHO_REF_KG_M3 / cfg.material.density_kg_m3
    canon["modes"]["supports"] = list(supports)
    key = json.dumps(canon, sort_keys=True)
    if key in _SOLVES:
        _SOLVES.move_to_end(key)
        listing = _SOLVES[key]
    else:
        ccfg = config_from_dict(canon)
        gkey = json.dumps([canon["geometry"], canon["mesh"]], sort_keys=True)
        if gkey in _MESHES:
            cavity = _MESHES[gkey]
        else:
            cavity = _remember(_MESHES, gkey, build(ccfg))
        result = solve(cavity, ccfg)
        listing = {bc: [(e.frequency_hz, e.family, e.harmonic, e.index, e.copy)
                        for e in listing_3d(result.modes, bc) if not e.is_rigid]
                   for bc in supports}
        _remember(_SOLVES, key, listing)
    s = math.sqrt(factor)
    return {bc: [(f * s, *rest) for f, *rest in rows] for bc, rows in listing.items()}


def _pinned(config: dict, supports: Sequence[str]) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return model_listing(config, supports)


class SerialEvaluator:
    """Evaluate configs one after the other in this process."""

    workers = 1

    def map(self, configs: Sequence[dict], supports: Sequence[str]) -> list[dict]:
        return [model_listing(c, supports) for c in configs]


class DaskEvaluator:
    """Evaluate configs in parallel on a Dask client (the sweep engine's cluster)."""

    def __init__(self, client: Any):
        self.client = client
        self.workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))

    @classmethod
    @contextlib.contextmanager
    def connect(cls, workers: int | None = None, scheduler: str | None = None
                ) -> Iterator["DaskEvaluator"]:
        from ..sweep.engine import connect

        with connect(workers, scheduler) as client:
            yield cls(client)

    def map(self, configs: Sequence[dict], supports: Sequence[str]) -> list[dict]:
        if len(configs) == 1:  # one solve: no transfer; the local caches serve the next ones
            return [model_listing(configs[0], supports)]
        futures = [self.client.submit(_pinned, c, list(supports), pure=False) for c in configs]
        try:
            return self.client.gather(futures)
        finally:
            for f in futures:
                f.release()
