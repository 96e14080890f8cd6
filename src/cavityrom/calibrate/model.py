"""The model side of a calibration: a config -> the 3-D mode listing of the target supports.

:func:`evaluate` is a pure function of a config dict (so it runs on a Dask worker as well as
here). Every solve is the modes stage itself, evaluated through the stage graph
(:func:`cavityrom.graph.evaluate`) on the geometry stage's artifact, so whatever the stage reads
applies, with three exact shortcuts, each checked
against the plain stage by the tests:

- The stiffness is linear in Young's modulus at a fixed Poisson ratio and the volume mass is
  linear in the density, so λ = ω² scales exactly with E/ρ: the FE solve is done at a canonical
  E (not with an elastic end support, whose stiffness does not scale with E) and ρ (not with
  end masses, which do not scale with ρ), and the frequencies are scaled by
  sqrt(E/E_ref · ρ_ref/ρ). An E (or ρ) change therefore costs no solve at all, and
  d ln f / d ln E = 1/2, d ln f / d ln ρ = −1/2 exactly (the eigenvalue derivative
  dλ = φᵀ(dK − λ dM)φ with dK = K/E dE, dM = M/ρ dρ).
- The mesh (Gmsh) depends on ``[geometry]`` without the end masses and on ``[mesh]``: it is
  cached per process and shared by every end mass and material.
- Solves are cached per process, keyed by the canonical model.
- The perturbed solves of a finite-difference Jacobian (``reference`` = the centre's config) do
  not remesh: the centre's mesh is moved onto the perturbed geometry
  (:func:`cavityrom.geometry.morph.morph_mesh`, same topology), so the difference quotient is the
  derivative of one discrete model, free of the jumps of a fresh mesh (its topology may change
  with a geometric parameter). Without stiffening rings; with rings, fresh meshes.

:class:`SerialEvaluator` runs the configs in this process; :class:`DaskEvaluator` maps them on
the sweep engine's Dask client (:func:`cavityrom.sweep.engine.connect`: a LocalCluster or an
existing scheduler).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import logging
import math
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from typing import Any

__all__ = ["Entry", "evaluate", "model_listing", "SerialEvaluator", "DaskEvaluator",
           "ReducedEvaluator", "E_REF_GPA",
           "RHO_REF_KG_M3", "scales_with_density", "scales_with_modulus", "model_sections",
           "clear_caches", "reference_cavity", "MODEL_SECTIONS"]

logger = logging.getLogger(__name__)

#: canonical Young's modulus and density of the cached solves
E_REF_GPA = 100.0
RHO_REF_KG_M3 = 8000.0
#: the config sections the model reads (the geometry and modes stages' declared reads)
MODEL_SECTIONS = ("geometry", "mesh", "material", "modes")
_CACHE_SIZE = 32
_MESHES: "OrderedDict[str, Any]" = OrderedDict()
_SOLVES: "OrderedDict[str, Any]" = OrderedDict()

#: one listed elastic mode: (frequency_hz, family, harmonic, index, copy)
Entry = tuple


def clear_caches() -> None:
    """Forget the meshes and solves cached in this process."""
    _MESHES.clear()
    _SOLVES.clear()


def _cached(cache: OrderedDict, key: str, make) -> tuple[Any, bool]:
    """(value, made): the cached value of ``key``, or ``make()`` remembered (LRU)."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key], False
    cache[key] = value = make()
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)
    return value, True


def scales_with_density(config: dict) -> bool:
    """True when every mass is volume mass (no end mass), so that f ∝ 1/sqrt(ρ) exactly."""
    return not any(config["geometry"].get("end_mass_kg", (0.0, 0.0)))


def _key(data: Any) -> str:
    return json.dumps(data, sort_keys=True)


def _geometry_key(config: dict) -> str:
    """What the mesh depends on: ``[geometry]`` without the end masses, and ``[mesh]``."""
    geometry = {k: v for k, v in config["geometry"].items() if k != "end_mass_kg"}
    return _key([geometry, config["mesh"]])


def model_sections(config: dict) -> list[str]:
    """The sections behind the frequencies: :data:`MODEL_SECTIONS`, and ``[supports]`` where the
    config has it (elastic end supports)."""
    return [s for s in (*MODEL_SECTIONS, "supports") if s in config]


def scales_with_modulus(config: dict) -> bool:
    """True when every stiffness is the material's (no elastic end support), so f ∝ sqrt(E)."""
    return not config.get("supports", {}).get("end_spring", False)


def _cavity(config: dict, work: dict, given: Any = None):
    """The geometry stage's Cavity of ``config`` (cached by :func:`_geometry_key`; ``given``: the
    Cavity of this config made elsewhere, e.g. shipped to a Dask worker with its task)."""
    from ..config import config_from_dict
    from ..geometry import build

    make = (lambda: given) if given is not None else (lambda: build(config_from_dict(config)))
    cavity, made = _cached(_MESHES, _geometry_key(config), make)
    work["meshes"] += int(made and given is None)
    return cavity


def reference_cavity(reference: dict) -> Any:
    """The Cavity of ``reference`` from this process's cache (meshed if absent), to ship."""
    return _cavity(reference, {"meshes": 0})


def evaluate(config: dict, supports: Sequence[str], threads: int | None = None,
             reference: dict | None = None, reference_mesh: Any = None
             ) -> tuple[dict[str, list[Entry]], dict[str, int]]:
    """The 3-D listing (:func:`cavityrom.compare.listing.listing_3d`) of every support.

    Parameters
    ----------
    config : dict
        A whole config (``Config.to_dict()``), validated here.
    supports : sequence of str
        Supports to solve (``modes.harmonics`` and ``modes.count`` of the config apply).
    threads : int, optional
        Threads of the (harmonic, support) solves (:func:`cavityrom.fem.solve`).
    reference : dict, optional
        A config whose mesh is moved onto this config's geometry instead of a fresh mesh
        (the centre of a finite-difference Jacobian; module docstring).
    reference_mesh : Cavity, optional
        The geometry stage's artifact of ``reference``, when it was made elsewhere.

    Returns
    -------
    listing : dict
        support -> elastic entries ``(frequency_hz, family, harmonic, index, copy)``, sorted by
        frequency; f = f_ref · sqrt((E/E_ref)(ρ_ref/ρ)) (module docstring).
    work : dict
        ``meshes``, ``morphs``, ``solves``: what this call did (0: cached).
    """
    from ..config import config_from_dict
    from ..executor import ProcessExecutor, current, use
    from ..geometry import build_geometry
    from ..geometry.morph import can_morph, morph_mesh
    from ..graph import evaluate as evaluate_stages

    cfg = config_from_dict(config)
    sections = model_sections(config)
    canon = {s: copy.deepcopy(config[s]) for s in sections}
    factor = 1.0
    if scales_with_modulus(config):
        canon["material"]["youngs_modulus_gpa"] = E_REF_GPA
        factor = cfg.material.youngs_modulus_gpa / E_REF_GPA
    if scales_with_density(config):
        canon["material"]["density_kg_m3"] = RHO_REF_KG_M3
        factor *= RHO_REF_KG_M3 / cfg.material.density_kg_m3
    canon["modes"]["supports"] = list(supports)
    work = {"meshes": 0, "morphs": 0, "solves": 0}
    gkey = _geometry_key(canon)
    source = gkey
    if reference is not None:
        if _geometry_key(reference) != gkey and reference["mesh"] == canon["mesh"]:
            source = _geometry_key(reference)
    if source != gkey:
        ref_cavity = _cavity(reference, work, reference_mesh)
        new_geometry = build_geometry(cfg.geometry)
        if not can_morph(ref_cavity.geometry, new_geometry):
            source = gkey
    canon["mesh_source"] = source

    def solve():
        ccfg = config_from_dict({**config, **{s: canon[s] for s in sections}})
        if source == gkey:
            cavity = _cavity(config, work)
        else:  # the centre's artifact with the moved mesh (its mass fields are not read)
            moved = morph_mesh(ref_cavity.mesh, ref_cavity.geometry, new_geometry)
            work["morphs"] += 1
            cavity = dataclasses.replace(ref_cavity, geometry=new_geometry, mesh=moved)
        # the modes stage itself, on a cavity whose geometry section is this config's (the mesh
        # is shared by every end mass; the stage reads the end masses from the geometry)
        cavity = dataclasses.replace(cavity, geometry=dataclasses.replace(cavity.geometry,
                                                                         config=ccfg.geometry))
        # the modes stage through the stage graph, on this geometry artifact
        with use(current() if threads is None else ProcessExecutor(threads)):
            result = evaluate_stages(ccfg, {"modes": {}}, given={"geometry": cavity})[0]["modes"]
        work["solves"] = 1
        return elastic_listing(result.modes, supports)

    listing, _ = _cached(_SOLVES, _key(canon), solve)
    s = math.sqrt(factor)
    return {bc: [(f * s, *rest) for f, *rest in rows] for bc, rows in listing.items()}, work


def elastic_listing(modes: Sequence[Any], supports: Sequence[str]) -> dict[str, list[Entry]]:
    """support -> the elastic entries of the 3-D listing (:func:`cavityrom.compare.listing.listing_3d`)
    of the modes stage's rows ``modes``, as :func:`evaluate` returns them."""
    from ..compare.listing import listing_3d

    return {bc: [(e.frequency_hz, e.family, e.harmonic, e.index, e.copy)
                 for e in listing_3d(modes, bc) if not e.is_rigid] for bc in supports}


def model_listing(config: dict, supports: Sequence[str]) -> dict[str, list[Entry]]:
    """The listing of :func:`evaluate` alone."""
    return evaluate(config, supports)[0]


def _pinned(config: dict, supports: Sequence[str], reference: dict | None = None,
            reference_mesh: Any = None):
    """:func:`evaluate` on a Dask worker: one thread, BLAS single-threaded."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return evaluate(config, supports, threads=1, reference=reference,
                        reference_mesh=reference_mesh)


class _Counting:
    """The work counters of an evaluator (summed over its evaluations)."""

    def __init__(self) -> None:
        self.work = {"evaluations": 0, "meshes": 0, "morphs": 0, "solves": 0}

    def _count(self, results: list) -> list[dict]:
        for _, w in results:
            self.work["evaluations"] += 1
            for k, v in w.items():
                self.work[k] += v
        return [listing for listing, _ in results]


class SerialEvaluator(_Counting):
    """Evaluate configs one after the other in this process (the solves of one config share
    the cores as threads, :func:`cavityrom.fem.compute_modes`)."""

    workers = 1

    def map(self, configs: Sequence[dict], supports: Sequence[str],
            reference: dict | None = None) -> list[dict]:
        return self._count([evaluate(c, supports, reference=reference) for c in configs])


class DaskEvaluator(_Counting):
    """Evaluate configs in parallel on a Dask client (the sweep engine's cluster), one config
    per task; a single config runs here (no transfer; this process's caches serve it)."""

    def __init__(self, client: Any):
        super().__init__()
        self.client = client
        self.workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))

    @classmethod
    @contextlib.contextmanager
    def connect(cls, workers: int | None = None, scheduler: str | None = None
                ) -> Iterator["DaskEvaluator"]:
        from ..sweep.engine import connect

        with connect(workers, scheduler) as client:
            yield cls(client)

    def map(self, configs: Sequence[dict], supports: Sequence[str],
            reference: dict | None = None) -> list[dict]:
        if len(configs) == 1:
            return self._count([evaluate(configs[0], supports, reference=reference)])
        mesh = None
        if reference is not None:  # the centre's mesh goes with the tasks: no Gmsh on the workers
            mesh = self.client.scatter(reference_cavity(reference), broadcast=True)
        futures = [self.client.submit(_pinned, c, list(supports), reference, mesh, pure=False)
                   for c in configs]
        try:
            return self._count(self.client.gather(futures))
        finally:
            for f in futures:
                f.release()


class ReducedEvaluator(_Counting):
    """Evaluate configs on a certified reduced-basis model of the calibration box
    (:func:`cavityrom.rb.build_reduced_model`): each evaluation solves the projected
    eigenproblems (mesh-free inside a separable box, else on the nominal mesh moved onto the
    config's geometry, counted in ``morphs``); a config whose error estimate exceeds the model's
    tolerance is solved in full and enriches the basis (counted in ``solves``). ``reference`` is
    not needed: every evaluation is on the one moved mesh, so the finite differences are those
    of one discrete model already."""

    workers = 1

    def __init__(self, model: Any):
        super().__init__()
        self.model = model
        self.work["reduced"] = 0
        self.work["error_estimate_max"] = 0.0

    def map(self, configs: Sequence[dict], supports: Sequence[str],
            reference: dict | None = None) -> list[dict]:
        from ..config import config_from_dict

        out = []
        for data in configs:
            data = copy.deepcopy(data)
            data["modes"]["supports"] = list(supports)
            before = self.model.full_solves
            sol = self.model.solve(config_from_dict(data))
            self.work["evaluations"] += 1
            self.work["morphs"] += not sol.mesh_free  # a mesh-free solve moves no mesh
            self.work["solves"] += self.model.full_solves - before
            self.work["reduced"] += sol.method == "reduced"
            self.work["error_estimate_max"] = max(self.work["error_estimate_max"],
                                                  sol.error_estimate)
            out.append(elastic_listing(sol.modal.modes, supports))
        return out
