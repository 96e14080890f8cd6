"""The reduced-basis modal model of a cavity over a parameter box (issue 22).

Offline (:func:`build_reduced_model`): the cavity at the box's centre is meshed once (Gmsh); for
every (support, harmonic) an M-orthonormal basis is built from snapshot modes — the
``modes.count`` + :data:`SNAPSHOT_MARGIN` lowest elastic modes of full FE solves — at parameter
points chosen greedily: the training point whose largest error estimate is worst is solved next,
until every training point is below the tolerance (or :data:`MAX_SNAPSHOTS`).

Online (:meth:`ReducedModel.solve`), per sample: the nominal mesh is moved onto the sample's
geometry (:class:`cavityrom.geometry.morph.MeshMorph`: same nodes, same topology), the Fourier
operators are assembled on it at the sample's material and end masses (reusing the nominal
sparsity pattern), and each pair's basis gives Ritz pairs with an error estimate per mode
(:mod:`cavityrom.rb.pencil`). Where a reported estimate exceeds the tolerance the sample is
solved in full on the moved mesh and its modes enrich the basis: no sample is reported at a
worse estimate than the tolerance.

The *truth* of the reduced model is the FE model on the moved nominal mesh, not a fresh Gmsh mesh
of each sample (which :func:`cavityrom.sweep.run_sweep` uses with ``method="full"``): the two
differ by the discretisation, not by the reduction (measured in ``bench/bench_rb.py``).

Free-free pairs carry the sample's exact rigid-body fields in the trial space, so rigid modes
are exact (frequency 0) and the elastic Ritz vectors are M-orthogonal to them.

**Mesh-free online phase.** When every parameter of the box separates (:mod:`cavityrom.rb.affine`:
wall thickness, pipe lengths, end masses, Young's modulus, density), the operators are a weighted
sum of terms, each projected once on the basis (:mod:`cavityrom.rb.projection`), and a sample
inside the box costs small dense sums and one eigenproblem of the basis size: no morph, no
assembly, no product of the mesh size. Its estimate is the same Kato-Temple/linear estimate with
the residual's dual norm sketched (a probabilistic upper estimate) plus the interpolation error
of the operators, measured against exactly assembled operators at the corners of the box
(:meth:`ReducedModel.measure_interpolation_error`). Free-free bases then hold the rigid-body
fields of every point of the box (they are affine in the node positions, which are affine in
the coordinates). A sample outside the box, or with another key changed, takes the moved mesh.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..config import Config
from ..errors import InputError
from .pencil import eigenvalue_estimates, frequency_estimate, m_orthonormal_extension, ritz_pairs

__all__ = ["ReducedModel", "ReducedSolution", "build_reduced_model", "DEFAULT_TOLERANCE",
           "SNAPSHOT_MARGIN", "MAX_SNAPSHOTS", "TRAINING_POINTS", "check_tolerance",
           "MAX_TOLERANCE", "AFFINE_TRAINING_POINTS", "FLOOR_SAFETY", "FLOOR_LIMIT"]

logger = logging.getLogger(__name__)

#: default ``--rb-tolerance``: relative error of every reported frequency
DEFAULT_TOLERANCE = 1e-6
#: largest tolerance accepted (beyond it a "certified" frequency means little)
MAX_TOLERANCE = 0.1
#: elastic modes per snapshot beyond ``modes.count`` (gaps and the modes just above)
SNAPSHOT_MARGIN = 4
#: most offline snapshots
MAX_SNAPSHOTS = 10
#: training points of the offline greedy (Latin hypercube of the box)
TRAINING_POINTS = 16
#: the shift of the nominal K − σM whose dual norm measures residuals: σ = −(2π·1 Hz)², the
#: eigen solver's, so that free-free is definite
DUAL_SHIFT_HZ = 1.0
_SIGMA = -(2 * np.pi * DUAL_SHIFT_HZ) ** 2
#: the greedy stops when every training estimate is below this fraction of the tolerance
GREEDY_MARGIN = 0.5
#: training points of the greedy when the online phase is mesh-free (each costs milliseconds)
AFFINE_TRAINING_POINTS = 24
#: the measured interpolation error of the operators enters the estimate times this factor
FLOOR_SAFETY = 2.0
#: seed of the residual sketches
SKETCH_SEED = 22
#: :meth:`ReducedModel.refine_interpolation` rebuilds the terms where the interpolation floor
#: (FLOOR_SAFETY times the measured error) exceeds this fraction of the tolerance
FLOOR_LIMIT = 0.3
#: most rebuilds of the terms
REFINE_ROUNDS = 2


def check_tolerance(value: Any, parameter: str = "--rb-tolerance") -> float:
    """``value`` as a float in (0, :data:`MAX_TOLERANCE`), else :class:`InputError`."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(value, bool) or not np.isfinite(x) or not 0.0 < x < MAX_TOLERANCE:
        raise InputError(parameter, f"must be a number in (0, {MAX_TOLERANCE:g}) (a relative "
                                    f"frequency error), got {value!r}")
    return x


@dataclasses.dataclass
class ReducedSolution:
    """The modes of one sample from a reduced model.

    Attributes
    ----------
    modal : ModalResult
        Rows and shapes as the modes stage gives them (``modes.count`` elastic modes per pair),
        on the moved mesh (its ``cavity``), with the assembled operators.
    estimates : dict
        (support, harmonic) -> relative frequency error estimate of each mode of that pair, in
        row order (0 for rigid modes and for a full solve).
    method : str
        ``"reduced"``, or ``"full"`` when the estimate exceeded the tolerance and the sample was
        solved in full (its modes then enrich the basis).
    elapsed_s : float
    mesh_free : bool
        Solved from the projected terms (:mod:`cavityrom.rb.projection`): ``modal`` then holds
        the rows only (no shapes, operators or cavity).
    """

    modal: Any
    estimates: dict
    method: str
    elapsed_s: float
    mesh_free: bool = False

    @property
    def error_estimate(self) -> float:
        """The largest estimate over every reported mode (0 for a full solve)."""
        return max((float(np.max(e, initial=0.0)) for e in self.estimates.values()), default=0.0)


class ReducedModel:
    """Reduced bases of every (support, harmonic) of ``config.modes`` on one nominal mesh.

    Parameters
    ----------
    config : Config
        The nominal (box-centre) config: its geometry is meshed once; ``modes`` sets the supports,
        harmonics and count.
    parameters : sequence of Parameter
        The box (:class:`cavityrom.calibrate.parameters.Parameter`: key, item, lo, hi).
    tolerance : float
        Relative frequency error allowed for every reported mode.
    cavity : Cavity, optional
        The geometry stage's artifact of ``config`` (meshed here if not given).
    """

    def __init__(self, config: Config, parameters: Sequence[Any], tolerance: float = DEFAULT_TOLERANCE,
                 cavity: Any = None):
        from ..geometry import build
        from ..geometry.morph import MeshMorph

        self.config = config
        self.parameters = tuple(parameters)
        self.tolerance = check_tolerance(tolerance)
        self.supports = tuple(config.modes.supports)
        self.harmonics = tuple(config.modes.harmonics)
        self.count = int(config.modes.count)
        self.cavity = build(config) if cavity is None else cavity
        self.morph = MeshMorph(self.cavity.mesh, self.cavity.geometry)
        self._nominal_operators: Any = None
        self._factors: dict = {}
        self.offline_s = 0.0
        self.bases: dict[tuple[str, int], np.ndarray] = {}
        self.snapshots: list[dict[str, float]] = []
        self.full_solves = 0
        from .affine import is_affine

        #: the separable terms (mod:`cavityrom.rb.affine`), built with the first snapshot
        self.affine: Any = None
        self._affine_box = affine_box(self.parameters) if is_affine(self.parameters) else None
        #: (support, harmonic) -> ProjectedPair (mesh-free online phase)
        self.projected: dict = {}
        #: (support, harmonic) -> relative frequency error of the operator interpolation
        self.floor: dict = {}
        #: the reduced stretch case (:mod:`cavityrom.rb.statics`), when built
        self.statics: Any = None
        #: Chebyshev points per coordinate chosen by :meth:`refine_interpolation` (None: the
        #: a-priori :func:`~cavityrom.rb.affine.node_count`)
        self._point_counts: dict[str, int] | None = None

    # ------------------------------------------------------------------ the moved model
    def values(self, config: Config) -> dict[str, float]:
        """The box parameters' values in ``config`` (label -> value)."""
        from ..calibrate.parameters import current_value

        data = config.to_dict()
        return {p.label: current_value(data, p.key, p.item) for p in self.parameters}

    def moved_cavity(self, config: Config) -> Any:
        """The geometry stage's artifact of ``config`` on the nominal mesh moved onto its geometry."""
        from ..geometry import Cavity, build_geometry

        check_same_model(self.config, config)
        geom = build_geometry(config.geometry)
        mesh = self.morph.onto(geom)
        rho = config.material.density_kg_m3
        return Cavity(geometry=geom, mesh=mesh, density_kg_m3=rho, mass_kg=mesh.mass_kg(rho),
                      contour_mass_kg=geom.contour_mass_kg(rho), outer_offset_error=None)

    def __getstate__(self) -> dict:
        """What a Dask worker receives: the bases and the nominal mesh, not the nominal operators
        and factors (rebuilt there on first use, far smaller to send)."""
        state = dict(self.__dict__)
        state["_nominal_operators"], state["_factors"] = None, {}
        return state

    @property
    def nominal_operators(self) -> Any:
        """The Fourier operators of the nominal mesh and config (the template of every sample's
        pattern, and the inner product of the error estimates), built on first use."""
        if self._nominal_operators is None:
            self._nominal_operators = self._assemble(self.config, self.cavity, None)
        return self._nominal_operators

    def operators(self, config: Config, cavity: Any) -> Any:
        """K0, K1, K2, M of ``cavity`` at the material and end masses of ``config``."""
        return self._assemble(config, cavity, self.nominal_operators)

    @staticmethod
    def _assemble(config: Config, cavity: Any, template: Any) -> Any:
        from ..fem.system import FourierOperators

        mesh, facets = cavity.to_skfem()
        left, right = config.geometry.end_mass_kg
        return FourierOperators(mesh, facets, config.material, template=template,
                                end_mass_kg=(float(left), float(right)))

    # ------------------------------------------------------------------ full solves
    def truth(self, config: Config) -> Any:
        """The full FE modes of ``config`` on the moved mesh: ``modes.count`` +
        :data:`SNAPSHOT_MARGIN` elastic modes per pair (a :class:`~cavityrom.fem.ModalResult`)."""
        from ..fem.modal import compute_modes

        cavity = self.moved_cavity(config)
        ops = self.operators(config, cavity)
        mesh, facets = cavity.to_skfem()
        from ..fem.stage import provenance

        result = compute_modes(mesh, facets, config.material, self.harmonics, self.supports,
                               self.count + SNAPSHOT_MARGIN, operators=ops,
                               config=provenance(cavity, config))
        result.cavity = cavity
        self.full_solves += 1
        return result

    def add_snapshot(self, truth: Any, values: dict[str, float] | None = None) -> None:
        """Add the elastic modes of a full solve (:meth:`truth`) to every pair's basis (kept
        M-orthonormal in the nominal mass, old columns unchanged) and to its projections."""
        self._ensure_affine()
        for bc in self.supports:
            for n in self.harmonics:
                X = truth.shapes[(bc, n)]
                rigid = [m.family == "rigid" for m in truth.select(bc=bc, harmonic=n)]
                X = X[:, [i for i, r in enumerate(rigid) if not r]]
                M0 = self.nominal_operators.system(n).M
                pair = self.projected.get((bc, n))
                if pair is not None:
                    pair.extend(m_orthonormal_extension(pair.V, X, M0))
                    self.bases[(bc, n)] = pair.V
                else:
                    V = self.bases.get((bc, n), np.zeros((X.shape[0], 0)))
                    self.bases[(bc, n)] = np.column_stack([V, m_orthonormal_extension(V, X, M0)])
        self.snapshots.append(values or {})

    @property
    def can_enrich(self) -> bool:
        """The model holds what an enrichment updates (a Dask worker's copy of a mesh-free model
        does not hold the terms)."""
        return all(p.V is not None for p in self.projected.values()) and \
            (self.affine is None or self.affine.volume_operators_present)

    # ------------------------------------------------------------------ mesh-free terms
    def _ensure_affine(self) -> None:
        """Build the separable terms and the projected pairs (once, before the first snapshot)."""
        if self._affine_box is None or self.affine is not None:
            return
        from ..fem.supports import rigid_body_fields, rigid_mode_count
        from ..fem.system import HarmonicSystem, harmonic_basis
        from .affine import TARGET_FRACTION, AffineOperators, _moved, _with_geometry
        from .projection import SKETCH_ROWS, ProjectedPair

        factors = {(bc, n): self._dual(bc, n) for bc in self.supports for n in self.harmonics}
        if not all(hasattr(f[0], "whitened_rows") for f in factors.values()):
            logger.info("rb: a nominal factor is not banded; the online phase moves the mesh")
            self._affine_box = None
            return
        t0 = time.perf_counter()
        nominal = self.nominal_operators
        self.affine = AffineOperators(self.config, self.cavity, self.morph, self._affine_box,
                                      TARGET_FRACTION * self.tolerance, nominal, self._point_counts)
        # the rigid fields of every point of the box: affine in the nodes, so in the coordinates
        from ..geometry import build_geometry

        corners = [self.cavity]
        base = self.affine.nominal
        for index, name in enumerate(("wall_thickness_mm", "pipe_left_mm", "pipe_right_mm")):
            if name in self._affine_box:
                x = base[:3].copy()
                x[index] = self._affine_box[name][1]
                corners.append(_moved(self.morph, build_geometry(
                    _with_geometry(self.config, x[0], x[1:3]))))
        corner_bases = [(harmonic_basis(mesh), facets) for mesh, facets in
                        (cav.to_skfem() for cav in corners)] if "free-free" in self.supports else []
        rng = np.random.default_rng(SKETCH_SEED)
        for bc in self.supports:
            for n in self.harmonics:
                system = nominal.system(n)
                factor = factors[(bc, n)][0]
                free = system.free_dofs(bc)
                omega = rng.standard_normal((SKETCH_ROWS, free.size))
                whitened = np.zeros((SKETCH_ROWS, system.ndof))
                whitened[:, free] = factor.whitened_rows(omega)
                pair = ProjectedPair(bc, n, self.affine, free, whitened, system.component_dofs,
                                     system.ndof)
                if rigid_mode_count(bc, n):
                    fields = [rigid_body_fields(HarmonicSystem(harmonic=n, basis=basis, K=None, M=None,
                                                               facets=facets))
                              for basis, facets in corner_bases]
                    R = np.column_stack([fields[0]] + [F - fields[0] for F in fields[1:]])
                    pair.extend(m_orthonormal_extension(np.zeros((system.ndof, 0)), R, system.M))
                self.projected[(bc, n)] = pair
        logger.info("rb: separable terms and sketches built in %.1f s", time.perf_counter() - t0)

    def refresh(self) -> None:
        """Every projected pair's stiffness blocks from the strain energy
        (:meth:`cavityrom.rb.projection.ProjectedPair.refresh`); the greedy adds columns with
        blocks from the assembled K and refreshes once at its end."""
        t0 = time.perf_counter()
        for pair in self.projected.values():
            if not pair.fresh:
                pair.refresh()
        logger.info("rb: stiffness blocks from the strain energy in %.1f s", time.perf_counter() - t0)

    def measure_interpolation_error(self) -> dict:
        """The relative frequency error of the interpolated operators on the current bases, at
        the corners of the box against operators assembled on the moved mesh (their Rayleigh
        quotients of the interpolated Ritz vectors); the estimates add :data:`FLOOR_SAFETY`
        times it (:attr:`floor`).

        Returns
        -------
        dict
            ``"support/n"`` -> the largest relative difference over the corners and modes.
        """
        import itertools

        from ..calibrate.parameters import config_with
        from ..fem.supports import rigid_mode_count
        from .affine import coordinates

        if self.affine is None:
            return {}
        box = self._affine_box or {}
        axes = [(p, (p.lo, p.hi)) for p in self.parameters
                if p.key in ("geometry.wall_thickness_mm", "geometry.beam_pipe_length_mm")]
        worst = {key: 0.0 for key in self.projected}
        if box and axes:
            for corner in itertools.product(*[v for _, v in axes]):
                cfg = config_with(self.config, [p for p, _ in axes], list(corner))
                cavity = self.moved_cavity(cfg)
                ops = self.operators(cfg, cavity)
                wK, wM, wE = self.affine.weights(coordinates(cfg))
                for (bc, n), pair in self.projected.items():
                    nr = rigid_mode_count(bc, n)
                    keep = nr + self.count
                    rz = pair.ritz(wK, np.r_[wM, wE], keep)
                    X = pair.V @ rz.Y[:, nr:keep]
                    system = ops.system(n)
                    # the assembled operators' Rayleigh quotients of the interpolated Ritz
                    # vectors (the strain energy for K: no cancellation)
                    exact = system.stiffness_energy(X) / np.einsum("ik,ik->k", X, system.M @ X)
                    d = np.max(np.abs(np.sqrt(rz.theta[nr:keep] / exact) - 1.0), initial=0.0)
                    worst[(bc, n)] = max(worst[(bc, n)], float(d))
        self.floor = {key: FLOOR_SAFETY * d for key, d in worst.items()}
        logger.info("rb: interpolation error of the operators at the box corners: largest %.2e",
                    max(worst.values(), default=0.0))
        return {f"{bc}/{n}": d for (bc, n), d in worst.items()}

    def refine_interpolation(self, rounds: int = REFINE_ROUNDS) -> bool:
        """Where the measured interpolation error (:attr:`floor`) exceeds
        :data:`FLOOR_LIMIT` times the tolerance, rebuild the separable terms on 2N + 1 Chebyshev
        points per coordinate (at most :data:`~cavityrom.rb.affine.REFINED_MAX_POINTS`), project
        the bases on them again and measure again, up to ``rounds`` times.

        The a-priori count (:func:`~cavityrom.rb.affine.node_count`) assumes the element
        matrices' nearest pole at zero thickness; on a wide box of the nine-cell cavity (the
        calibration's ±20 % of the wall) the measured error is 1e-5 with 9 points, far above it.

        Returns
        -------
        bool
            Whether the terms were rebuilt.
        """
        from .affine import REFINED_MAX_POINTS

        rebuilt = False
        for _ in range(rounds):
            if self.affine is None or max(self.floor.values(), default=0.0) <= FLOOR_LIMIT * self.tolerance:
                break
            counts = {name: int(self.affine.points[name].size) for name in self._affine_box or {}}
            new = {name: min(2 * c + 1, REFINED_MAX_POINTS) for name, c in counts.items()}
            if new == counts:
                break
            logger.info("rb: interpolation error %.2e above %.0e of the tolerance: the terms on %s "
                        "Chebyshev points", max(self.floor.values()) / FLOOR_SAFETY, FLOOR_LIMIT, new)
            old = dict(self.bases)
            self.affine, self.projected, self.floor = None, {}, {}
            self._point_counts = new
            self._ensure_affine()
            for key, pair in self.projected.items():
                M0 = self.nominal_operators.system(key[1]).M
                pair.extend(m_orthonormal_extension(pair.V, old[key], M0))
                self.bases[key] = pair.V
            self.refresh()
            self.measure_interpolation_error()
            rebuilt = True
        return rebuilt

    @property
    def basis_sizes(self) -> dict[str, int]:
        """``"support/n"`` -> basis dimension."""
        return {f"{bc}/{n}": int(V.shape[1]) for (bc, n), V in self.bases.items()}

    # ------------------------------------------------------------------ online
    def solve(self, config: Config, enrich: bool = True, mesh_free: bool = True) -> ReducedSolution:
        """The modes of ``config`` from the reduced bases, with their error estimates.

        Parameters
        ----------
        config : Config
            A sample: the nominal config with box parameters (or others that keep the mesh
            topology: :func:`check_same_model`) changed.
        enrich : bool
            Where an estimate exceeds the tolerance, solve in full, add the modes to the basis and
            return the full solve (``method="full"``); False: return the reduced solution with
            its estimate (the mesh-free one where the sample is mesh-free).
        mesh_free : bool
            Use the projected terms where the sample allows it (:meth:`is_mesh_free`); the
            result then has rows but no shapes (False: always move the mesh).

        Returns
        -------
        ReducedSolution

        Notes
        -----
        A mesh-free estimate above the tolerance is not yet a full solve: the same basis on the
        moved mesh has the exact residual (no sketch factor, no interpolation floor), and only
        where that estimate too exceeds the tolerance is the sample solved in full.
        """
        t0 = time.perf_counter()
        if not self.bases:
            raise InputError("rb", "the reduced model has no basis yet (build_reduced_model)")
        if mesh_free and self.is_mesh_free(config):
            solution = self._solve_projected(config, t0)
            if solution.error_estimate <= self.tolerance or not enrich:
                return solution
            # the sketch's factor and the interpolation floor are what a mesh-free estimate
            # adds: the same basis on the moved mesh, with the exact residual, first
            logger.debug("rb: mesh-free estimate %.2e > tolerance %.1e: the basis on the moved "
                         "mesh", solution.error_estimate, self.tolerance)
        return self._solve_moved(config, enrich, t0)

    def _solve_moved(self, config: Config, enrich: bool, t0: float) -> ReducedSolution:
        """:meth:`solve` on the moved mesh: assembled operators, exact residuals."""
        from ..fem.modal import ModalResult
        from ..fem.stage import provenance

        cavity = self.moved_cavity(config)
        ops = self.operators(config, cavity)
        modes, shapes, estimates = [], {}, {}
        for bc in self.supports:
            for n in self.harmonics:
                rows, X, est = self._pair(ops.system(n), bc, config.material.youngs_modulus_gpa)
                modes += rows
                shapes[(bc, n)] = X
                estimates[(bc, n)] = est
        worst = max(float(np.max(e, initial=0.0)) for e in estimates.values())
        if worst > self.tolerance and enrich:
            return self._full_instead(config, estimates, worst, t0)
        modal = ModalResult(modes=modes, config=provenance(cavity, config), shapes=shapes,
                            systems={n: ops.system(n) for n in self.harmonics}, operators=ops)
        modal.cavity = cavity
        modal.config["fe_mesh"] = {"triangles": int(ops.mesh.t.shape[1]),
                                   "unknowns_per_harmonic": ops.ndof}
        return ReducedSolution(modal, estimates, "reduced", time.perf_counter() - t0)

    def _full_instead(self, config: Config, estimates: dict, worst: float, t0: float) -> ReducedSolution:
        """The full solve of a sample whose estimate exceeded the tolerance, its modes added to
        the bases (where this copy of the model can: :attr:`can_enrich`)."""
        enrich = self.can_enrich
        logger.info("rb: estimate %.2e > tolerance %.1e at %s: full solve%s", worst,
                    self.tolerance, self.values(config), ", basis enriched" if enrich else "")
        truth = self.truth(config)
        if enrich:
            self.add_snapshot(truth, self.values(config))
            self.refresh()
        modal = truncated(truth, self.count)
        return ReducedSolution(modal, {k: np.zeros(len(modal.select(bc=k[0], harmonic=k[1])))
                                       for k in estimates}, "full", time.perf_counter() - t0)

    def build_statics(self, pool: Sequence[Config] = (), margin: float = GREEDY_MARGIN) -> None:
        """The reduced stretch case (:class:`cavityrom.rb.statics.ReducedStatics`): static
        snapshots at the model's snapshot points, then greedily at the worst of ``pool`` until
        every estimate is below ``margin`` times the tolerance, and the error at the box's
        corners measured."""
        from ..calibrate.parameters import config_with
        from .statics import CHECK_POINTS, STATIC_SNAPSHOT_LIMIT, ReducedStatics, static_solution

        if self.affine is None:
            raise InputError("--outputs", "reduced statics need a box of wall thickness, pipe "
                                          "lengths, end masses, modulus and density only")
        t0 = time.perf_counter()
        statics = ReducedStatics(self)
        statics.add(static_solution(self, self.config)[0])
        # the other snapshot points first (the first snapshot is the centre, added above)
        todo = [config_with(self.config, self.parameters, [values[p.label] for p in self.parameters])
                for values in self.snapshots[1:] if values] + list(pool)
        while todo and statics.size < STATIC_SNAPSHOT_LIMIT:
            est = [max(statics.evaluate(c).estimates.values()) for c in todo]
            i = int(np.argmax(est))
            if est[i] <= margin * self.tolerance:
                break
            statics.add(static_solution(self, todo.pop(i))[0])
        params = self.parameters
        rng = np.random.default_rng(SKETCH_SEED)
        checks = [config_with(self.config, params, [p.lo for p in params]),
                  config_with(self.config, params, [p.hi for p in params])] if params else [self.config]
        checks += [config_with(self.config, params, [p.lo + rng.random() * (p.hi - p.lo) for p in params])
                   for _ in range(CHECK_POINTS if params else 0)]
        statics.measure_interpolation_error(self, checks)
        self.statics = statics
        logger.info("rb statics: %d static snapshots in %.1f s", statics.size, time.perf_counter() - t0)

    def solve_statics(self, config: Config) -> Any:
        """The stretch case of ``config`` from :attr:`statics` (None where the sample is not
        mesh-free or no statics were built)."""
        if self.statics is None or not self.is_mesh_free(config):
            return None
        return self.statics.evaluate(config)

    def is_mesh_free(self, config: Config) -> bool:
        """``config`` can be solved from the projected terms: the model has them, the sample's
        geometric coordinates lie in the box and no key outside :data:`~cavityrom.rb.affine.AFFINE_KEYS`
        differs from the nominal config."""
        from .affine import AFFINE_KEYS, coordinates

        if self.affine is None or not self.projected:
            return False
        if not self.affine.contains(coordinates(config)):
            return False
        a, b = self.config.to_dict(), config.to_dict()
        for section in VARIABLE_SECTIONS + FIXED_SECTIONS + ("supports",):
            keys = set(a[section]) | set(b[section])
            for key in keys:
                if f"{section}.{key}" not in AFFINE_KEYS and a[section].get(key) != b[section].get(key):
                    return False
        return True

    def _solve_projected(self, config: Config, t0: float) -> ReducedSolution:
        """:meth:`solve` from the projected terms (module docstring)."""
        from ..fem.modal import ModalResult, mode_rows
        from ..fem.stage import provenance
        from ..fem.supports import rigid_mode_count
        from ..stage import section_dict
        from .affine import coordinates

        wK, wM, wE = self.affine.weights(coordinates(config))
        wm = np.r_[wM, wE]
        scale = float(self.config.material.youngs_modulus_gpa) / float(config.material.youngs_modulus_gpa)
        rows, estimates = [], {}
        for bc in self.supports:
            for n in self.harmonics:
                pair = self.projected[(bc, n)]
                nr = rigid_mode_count(bc, n)
                rz = pair.ritz(wK, wm, nr + self.count)
                k = min(self.count, rz.theta.size - nr)
                el = slice(nr, nr + k)
                theta = rz.theta[el]
                est, eps = _frequency_estimates(theta, rz.theta_all[nr:], rz.dual[el] * scale,
                                                rz.shares_all[nr:, 2] if n == 0 else None)
                est = est + self.floor.get((bc, n), 0.0)
                freqs = np.r_[np.zeros(nr), np.sqrt(np.clip(theta, 0.0, None)) / (2 * np.pi)]
                meff = rz.gamma[:nr + k] ** 2 if rz.gamma is not None else None
                rows += mode_rows(bc, n, freqs, np.r_[np.ones(nr, bool), np.zeros(k, bool)],
                                  rz.shares[:nr + k], meff, np.r_[np.zeros(nr), eps])
                estimates[(bc, n)] = np.r_[np.zeros(nr), est]
        prov = provenance(self.cavity, config)
        prov["geometry"] = section_dict(config.geometry)
        prov["fe_mesh"] = {"triangles": int(self.cavity.mesh.n_elements),
                           "unknowns_per_harmonic": int(3 * self.cavity.mesh.n_nodes)}
        modal = ModalResult(modes=rows, config=prov)
        return ReducedSolution(modal, estimates, "reduced", time.perf_counter() - t0, mesh_free=True)

    def _dual(self, bc: str, n: int):
        """The factor of the nominal K − σM on the free dofs of (bc, n) (σ = the eigen solver's
        shift, so that free-free is definite), made on first use, and its Young's modulus."""
        key = (bc, n)
        if key not in self._factors:
            from ..linalg import factorise

            nominal = self.nominal_operators
            system = nominal.system(n)
            free = system.free_dofs(bc)
            A = (system.K - _SIGMA * system.M)[free][:, free]
            self._factors[key] = (factorise(A.tocsr()), _SIGMA,
                                  float(nominal.material.youngs_modulus_gpa))
        return self._factors[key]

    def _pair(self, system, bc: str, modulus_gpa: float):
        """Rows, shapes and estimates of one (support, harmonic) from its basis."""
        from ..fem.eigen import EigenSolution
        from ..fem.modal import describe_modes
        from ..fem.supports import rigid_body_fields, rigid_mode_count

        n = system.harmonic
        V = self.bases[(bc, n)]
        nr = rigid_mode_count(bc, n)
        R = rigid_body_fields(system) if nr else np.zeros((V.shape[0], 0))
        pairs = ritz_pairs(system.K, system.M, np.column_stack([R, V]), keep=nr + self.count)
        free = system.free_dofs(bc)
        k = min(self.count, pairs.theta.size - nr)
        el = slice(nr, nr + k)
        theta, X = pairs.theta[el], pairs.X[:, el]
        factor, _, e_nom = self._dual(bc, n)
        res = (pairs.KX[:, el] - pairs.MX[:, el] * theta)[free]
        # ‖r‖² in the dual norm of the nominal K − σM, scaled by the modulus (K ∝ E exactly)
        dual = np.einsum("ik,ik->k", res, factor.solve(res)) * (e_nom / modulus_gpa)
        theta_share = pairs.component_share(system.component_dofs["theta"])[nr:] if n == 0 else None
        est, eps = _frequency_estimates(theta, pairs.theta[nr:], dual, theta_share)
        Rn = R / np.sqrt(np.einsum("ik,ik->k", R, system.M @ R)) if nr else R
        shapes = np.column_stack([Rn, X])
        rigid = np.r_[np.ones(nr, bool), np.zeros(k, bool)]
        # the reported ω²: strain energy (summed as non-negative terms) over φᵀMφ, as the full
        # solve reports it; the Ritz value from K cancels to ε‖K‖‖φ‖² (1e-7 relative for the
        # nine-cell cavity's lowest bending mode), below the tolerance but above the truth's
        lam = theta
        if system.strain_operator is not None:
            lam = system.stiffness_energy(X) / np.einsum("ik,ik->k", X, pairs.MX[:, el])
        freqs = np.r_[np.zeros(nr), np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)]
        sol = EigenSolution(freqs, shapes, rigid, np.r_[np.zeros(nr), eps],
                            np.r_[np.zeros(nr), lam], np.r_[np.full(nr, np.nan), eps])
        return describe_modes(system, bc, sol), shapes, np.r_[np.zeros(nr), est]


def _frequency_estimates(theta: np.ndarray, elastic: np.ndarray, dual: np.ndarray,
                         theta_share: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Relative frequency error estimates of the kept elastic Ritz values ``theta`` (ω²) among
    all the basis's elastic Ritz values ``elastic``, from the residuals' squared dual norms
    ``dual`` in the nominal K − σM (:func:`~cavityrom.rb.pencil.eigenvalue_estimates`), and the
    linear bounds ε. At n = 0 (``theta_share`` given: the θ share of every elastic Ritz pair) the
    torsional and the longitudinal/radial fields do not couple, so gaps are taken per block."""
    shifted, others = theta - _SIGMA, elastic - _SIGMA
    block = theta_share > 0.5 if theta_share is not None else np.zeros(others.size, dtype=bool)
    eta, eps = eigenvalue_estimates(dual, shifted, others, block[:theta.size], block)
    return frequency_estimate(eta * shifted / theta), eps


def affine_box(parameters: Sequence[Any]) -> dict[str, tuple[float, float]]:
    """The box of the geometric coordinates (:mod:`cavityrom.rb.affine`) that ``parameters``
    vary: wall thickness and each pipe length (a pipe parameter without an item varies both)."""
    box: dict[str, tuple[float, float]] = {}
    for p in parameters:
        if p.hi <= p.lo:
            continue
        if p.key == "geometry.wall_thickness_mm":
            names = ["wall_thickness_mm"]
        elif p.key == "geometry.beam_pipe_length_mm":
            names = [("pipe_left_mm", "pipe_right_mm")[p.item]] if p.item is not None \
                else ["pipe_left_mm", "pipe_right_mm"]
        else:
            continue
        for name in names:
            lo, hi = box.get(name, (p.lo, p.hi))
            box[name] = (min(lo, p.lo), max(hi, p.hi))
    return box


def truncated(result: Any, count: int) -> Any:
    """``result`` with only its rigid and ``count`` lowest elastic modes per pair (the rows a
    modes stage of ``modes.count = count`` reports)."""
    keep, shapes = [], {}
    for key, X in result.shapes.items():
        rows = result.select(bc=key[0], harmonic=key[1])
        nr = sum(m.family == "rigid" for m in rows)
        rows = rows[:nr + count]
        keep += rows
        shapes[key] = X[:, :len(rows)]
    return dataclasses.replace(result, modes=keep, shapes=shapes)


#: config sections a sample may vary: the moved mesh follows them
VARIABLE_SECTIONS = ("geometry", "material")
#: the other sections the modes depend on (the geometry and modes stages' reads): a sample keeps them
FIXED_SECTIONS = ("mesh", "modes")
#: keys of the variable sections that change the mesh topology (refused)
TOPOLOGY_KEYS = ("geometry.cells", "geometry.stiffening_rings")


def check_varied_key(key: str, parameter: str = "--method") -> None:
    """``key`` (``KEY`` or ``KEY[i]``) may vary in a reduced study: a geometry or material key
    that keeps the mesh topology (not the cells or the rings), else :class:`InputError`."""
    name = key.split("[", 1)[0]
    if any(name == k or name.startswith(k + ".") for k in TOPOLOGY_KEYS):
        raise InputError(parameter, f"reduced: {key} changes the mesh topology (cells, rings), so "
                                    "one moved mesh cannot follow it; use --method full")
    if name.split(".")[0] not in VARIABLE_SECTIONS:
        raise InputError(parameter, f"reduced: {key} is not a geometry or material key; the "
                                    "reduced model varies only those (use --method full)")


def check_reduced_config(config: Config, parameter: str = "--method") -> None:
    """A config a reduced model can stand for: no elastic end support (not part of the model)."""
    if config.supports.end_spring:
        raise InputError(parameter, "reduced: the elastic end support (supports.end_spring) is "
                                    "not part of the reduced model; use --method full")


def check_same_model(nominal: Config, config: Config, parameter: str = "--method") -> None:
    """A sample must differ from the nominal config only where the moved mesh can follow: the
    geometry (not its cells or rings) and the material (:data:`FIXED_SECTIONS` the same)."""
    a, b = nominal.to_dict(), config.to_dict()
    for section in FIXED_SECTIONS:
        if a[section] != b[section]:
            raise InputError(parameter, f"reduced: [{section}] differs from the reduced model's; "
                                        "only geometry and material keys may vary")
    for key in TOPOLOGY_KEYS:
        sec, name = key.split(".")
        if a[sec][name] != b[sec][name]:
            check_varied_key(key, parameter)
    check_reduced_config(config, parameter)


def build_reduced_model(config: Config, parameters: Sequence[Any],
                        tolerance: float = DEFAULT_TOLERANCE, training: int = TRAINING_POINTS,
                        max_snapshots: int = MAX_SNAPSHOTS, seed: int = 0,
                        cavity: Any = None, statics: bool = False) -> ReducedModel:
    """The offline phase: a :class:`ReducedModel` of the box ``parameters`` around ``config``.

    Parameters
    ----------
    config : Config
        The nominal config; the box's centre replaces the parameters' values.
    parameters : sequence of Parameter
        The box (:class:`cavityrom.calibrate.parameters.Parameter`).
    tolerance : float
        Relative frequency error allowed (``--rb-tolerance``).
    training : int
        Latin-hypercube training points of the greedy.
    max_snapshots : int
        Most full solves of the offline phase.
    seed : int
        Seed of the training points.
    cavity : Cavity, optional
        The geometry artifact of the centre config, if already meshed.
    statics : bool
        Also build the reduced stretch case (axial stiffness and df/dL:
        :meth:`ReducedModel.build_statics`); needs a box of separable keys only.

    Returns
    -------
    ReducedModel
    """
    from ..calibrate.parameters import config_with

    tolerance = check_tolerance(tolerance)
    params = tuple(parameters)
    centre = config_with(config, params, [0.5 * (p.lo + p.hi) for p in params]) if params else config
    t0 = time.perf_counter()
    model = ReducedModel(centre, params, tolerance, cavity=cavity)
    model.add_snapshot(model.truth(centre), model.values(centre))
    if model.affine is not None:
        training = max(training, AFFINE_TRAINING_POINTS)
    rng = np.random.default_rng(seed)
    d = len(params)
    u = (rng.permuted(np.tile(np.arange(training), (d, 1)), axis=1).T + rng.random((training, d))) / training
    pool = [config_with(centre, params, [p.lo + x * (p.hi - p.lo) for p, x in zip(params, row)])
            for row in u] if d else []
    while pool and len(model.snapshots) < max_snapshots:
        worst = [model.solve(c, enrich=False).error_estimate for c in pool]
        i = int(np.argmax(worst))
        logger.info("rb offline: %d snapshots, basis %s, worst training estimate %.2e",
                    len(model.snapshots), max(model.basis_sizes.values()), worst[i])
        if worst[i] <= GREEDY_MARGIN * tolerance:
            break
        chosen = pool.pop(i)
        model.add_snapshot(model.truth(chosen), model.values(chosen))
    if model.affine is not None:
        model.refresh()
        model.measure_interpolation_error()
        model.refine_interpolation()
    if statics:
        model.build_statics(pool)
    model.offline_s = time.perf_counter() - t0
    logger.info("rb offline: %d snapshots (full solves) in %.1f s; bases %s", len(model.snapshots),
                model.offline_s, model.basis_sizes)
    return model
