"""Reduced statics of a reduced study: the axial stiffness and df/dL of the π mode (issue 22).

The detuning stage's stretch case (:func:`cavityrom.detuning.analysis.analyse_detuning`) is one
n = 0 static solve: the right end clamped, a force F on the left face through its mean axial
displacement a (``face_mean_row``), x = K⁻¹(−F a), ΔL = −aᵀx, k = F/ΔL and df/dL = gᵀx/ΔL with
Slater's vector g of the π mode. :class:`ReducedStatics` solves it on a reduced static basis U
(the static solutions at the model's snapshot points, made orthonormal in the nominal K) with
the terms of :class:`cavityrom.rb.affine.AffineOperators`:

- K(μ) from the same terms as the modes (the n = 0 stiffness, strain-energy blocks);
- a(τ) interpolated at the thickness points (the face's radii move with the wall);
- g(L₀, L₁) ≈ g(L₀, L̄₁) + g(L̄₀, L₁) − g(L̄₀, L̄₁), each interpolated at :data:`SLATER_POINTS`
  Chebyshev points of its pipe length (one RF solve each; the π mode does not depend on the wall
  thickness, the material or the end masses, the inner wall does not move with the thickness,
  and the two pipes, a cavity apart, act on it independently to the accuracy measured).

The RF stage meshes the vacuum afresh for each geometry, so g carries the RF mesh's own noise:
df/dL of the one-cell cavity moves by 1e-6 to 4e-6 between pipe lengths 1 µm and 10 µm apart,
and by up to 2e-5 from a smooth interpolant inside the box (measured), the full method's noise
as much as this interpolation's. The floor of the estimate is measured at two opposite corners
of the box and :data:`CHECK_POINTS` points inside it (one RF solve each), and a sample goes to
the full statics only where the Galerkin part of its estimate exceeds the tolerance: the floor
is in the row's estimate, not a reason to solve again with the same noise.

**Estimates.** ΔL is a compliance: the Galerkin error is ΔL − ΔL_r = ‖x − x_r‖²_K / F =
‖r‖²_{K⁻¹} / F ≥ 0 exactly, with r = f − K x_r; the dual norm is sketched as for the modes
(:mod:`cavityrom.rb.projection`) in the nominal K, scaled by E₀/E. For gᵀx, |gᵀ(x − x_r)| ≤
‖g‖_{K⁻¹} ‖r‖_{K⁻¹} (Cauchy-Schwarz in the energy). Both add the interpolation error of the
terms, measured at the corners of the box against the detuning stage's figures on the moved mesh
(:meth:`ReducedStatics.measure_interpolation_error`).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Any

import numpy as np

from .affine import coordinates, lagrange_weights
from .projection import SKETCH_ROWS, sketch_factor

__all__ = ["ReducedStatics", "StaticFigures", "SLATER_POINTS", "STATIC_SNAPSHOT_LIMIT",
           "truth_statics", "static_solution", "STATIC_OUTPUTS"]

logger = logging.getLogger(__name__)

#: the sweep outputs of the stretch case
STATIC_OUTPUTS = ("stiffness", "tuning")
#: Chebyshev points of Slater's vector per varied pipe length (one RF solve each)
SLATER_POINTS = 3
#: points inside the box where the statics are checked against the truth (one RF solve each)
CHECK_POINTS = 2
#: most static snapshots
STATIC_SNAPSHOT_LIMIT = 30
#: seed of the static residual sketch
SKETCH_SEED = 23
#: the clamped face of the stretch case and the face the force acts on
CLAMPED, LOADED = ("end_right",), "end_left"


class StaticFigures:
    """The stretch case of one sample: ``axial_stiffness_n_per_m``,
    ``tuning_sensitivity_hz_per_m`` and their relative error estimates (as the detuning
    stage's artifact, for the sweep outputs ``stiffness`` and ``tuning``): ``estimates`` the
    whole (Galerkin and measured floor), ``galerkin`` the reduction's part alone."""

    def __init__(self, stiffness: float, tuning: float, galerkin: dict, floor: dict):
        self.axial_stiffness_n_per_m = stiffness
        self.tuning_sensitivity_hz_per_m = tuning
        self.galerkin = dict(galerkin)
        self.estimates = {k: galerkin[k] + floor.get(k, 0.0) for k in galerkin}


def _system(mesh: Any, facets: dict) -> Any:
    """An n = 0 :class:`~cavityrom.fem.system.HarmonicSystem` of ``mesh`` for its surfaces only."""
    from ..fem.system import HarmonicSystem, harmonic_basis

    return HarmonicSystem(harmonic=0, basis=harmonic_basis(mesh), K=None, M=None, facets=facets)


def _rf(config: Any, cavity: Any) -> Any:
    """The rf stage's artifact of ``config`` on ``cavity`` (through the stage graph)."""
    from ..graph import evaluate as evaluate_stages

    return evaluate_stages(config, {"rf": {}}, given={"geometry": cavity})[0]["rf"]


def static_solution(model: Any, config: Any) -> tuple[np.ndarray, float, Any, Any]:
    """The stretch case's x on the moved mesh (one factorisation): (x, ΔL, system, cavity)."""
    from ..detuning.analysis import STRETCH_FORCE_N
    from ..detuning.statics import StaticSolver, clamp_dofs
    from ..fem.surface import face_mean_row

    cavity = model.moved_cavity(config)
    system = model.operators(config, cavity).system(0)
    a = face_mean_row(system, LOADED)
    x = StaticSolver(system, clamp_dofs(system, CLAMPED)).solve(-STRETCH_FORCE_N * a)
    return x, -float(a @ x), system, cavity


def truth_statics(model: Any, config: Any, rf_cache: dict | None = None) -> tuple[np.ndarray, float, float]:
    """The stretch case on the moved mesh (full factorisation, RF solve): (x, k, df/dL).

    ``rf_cache`` keeps the RF artifact per pair of pipe lengths (the π mode depends on nothing
    else the box varies)."""
    from ..detuning.analysis import STRETCH_FORCE_N, wall_operators

    x, dL, system, cavity = static_solution(model, config)
    key = tuple(config.geometry.beam_pipe_length_mm)
    cache = {} if rf_cache is None else rf_cache
    if key not in cache:
        cache[key] = _rf(config, cavity)
    g = wall_operators(system, cache[key]).g
    return x, STRETCH_FORCE_N / dL, float(g @ x) / dL


class ReducedStatics:
    """The stretch case of a :class:`~cavityrom.rb.model.ReducedModel` with separable terms
    (module docstring).

    Parameters
    ----------
    model : ReducedModel
        Its :attr:`~cavityrom.rb.model.ReducedModel.affine` terms are used.
    """

    def __init__(self, model: Any):
        from ..detuning.analysis import wall_operators
        from ..detuning.statics import clamp_dofs
        from ..fem.surface import face_mean_row
        from ..geometry import build_geometry
        from ..linalg import factorise
        from .affine import _moved, _with_geometry, chebyshev_points

        t0 = time.perf_counter()
        self.affine = affine = model.affine
        config = model.config
        system = model.nominal_operators.system(0)
        theta = system.component_dofs["theta"]
        clamped = clamp_dofs(system, CLAMPED)
        self.dofs = np.setdiff1d(np.arange(system.ndof), np.union1d(clamped, theta))
        self.ndof = system.ndof
        self.K0 = system.K
        factor = factorise(system.K[self.dofs][:, self.dofs].tocsr())
        if not hasattr(factor, "whitened_rows"):
            raise ValueError("the nominal static factor is not banded")
        rng = np.random.default_rng(SKETCH_SEED)
        self.whitened = np.zeros((SKETCH_ROWS, system.ndof))
        self.whitened[:, self.dofs] = factor.whitened_rows(rng.standard_normal((SKETCH_ROWS, self.dofs.size)))
        pipes0 = affine.nominal[1:3]
        # the loaded face's mean row at each thickness point
        self.loads = []
        for tau in affine.points["wall_thickness_mm"]:
            cav = _moved(model.morph, build_geometry(_with_geometry(config, tau, pipes0)))
            self.loads.append(face_mean_row(_system(*cav.to_skfem()), LOADED))
        # Slater's vector along each varied pipe length, the other at its nominal value
        # (nominal thickness): g(L₀, L₁) ≈ g(L₀, L̄₁) + g(L̄₀, L₁) − g(L̄₀, L̄₁)
        self.slater_points = []
        for index, name in enumerate(("pipe_left_mm", "pipe_right_mm")):
            if name in affine.box:
                lo, hi = affine.box[name]
                self.slater_points.append(chebyshev_points(lo, hi, SLATER_POINTS))
            else:
                self.slater_points.append(np.zeros(0))
        grid = [(None, pipes0)] + [(side, [x if i == side else pipes0[i] for i in (0, 1)])
                                   for side in (0, 1) for x in self.slater_points[side]]
        self.slater_terms = [side for side, _ in grid]
        # an odd count's middle point is the centre: one RF solve serves all three
        slater: dict = {}
        for _, pipes in grid:
            key = tuple(float(x) for x in pipes)
            if key not in slater:
                cfg = dataclasses.replace(config, geometry=_with_geometry(config, affine.nominal[0], pipes))
                cavity = model.moved_cavity(cfg)
                slater[key] = wall_operators(_system(*cavity.to_skfem()), _rf(cfg, cavity)).g
        self.slater = [slater[tuple(float(x) for x in pipes)] for _, pipes in grid]
        self.U = np.zeros((self.ndof, 0))
        self.KU = np.zeros((len(affine.volume), 0, 0))
        self.aU = np.zeros((len(self.loads), 0))
        self.gU = np.zeros((len(self.slater), 0))
        self.SK = np.zeros((len(affine.volume), SKETCH_ROWS, 0))
        self.Sa = np.array([self.whitened @ a for a in self.loads])          # (J, k)
        self.Sg = np.array([self.whitened @ g for g in self.slater])         # (G, k)
        self.floor = {"stiffness": 0.0, "tuning": 0.0}
        logger.info("rb statics: %d load and %d Slater terms (%d RF solves) in %.1f s",
                    len(self.loads), len(self.slater), len(slater), time.perf_counter() - t0)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.update(U=None, whitened=None, K0=None, loads=None, slater=None)
        return state

    @property
    def size(self) -> int:
        return int(self.U.shape[1]) if self.U is not None else int(self.aU.shape[1])

    def add(self, x: np.ndarray) -> None:
        """Add a static solution (full length, zero on the clamped and θ dofs) to the basis."""
        from .pencil import m_orthonormal_extension

        if self.U is None or self.affine is None or not self.affine.volume_operators_present:
            raise RuntimeError("this copy of the statics cannot be enriched (sent to a worker)")
        W = m_orthonormal_extension(self.U, np.asarray(x, dtype=float).reshape(self.ndof, -1), self.K0)
        s, w = self.U.shape[1], W.shape[1]
        if w == 0:
            return
        KU = np.zeros((self.KU.shape[0], s + w, s + w))
        KU[:, :s, :s] = self.KU
        SK = np.zeros((self.SK.shape[0], SKETCH_ROWS, s + w))
        SK[:, :, :s] = self.SK
        rows: dict = {}       # per element group: its rows of U, W and the sketch, gathered once
        for q, (op, (_, side, _)) in enumerate(self.affine.volume):
            key = (side, op.dofs.size, hash(op.dofs.tobytes()))
            if key not in rows:
                rows[key] = (self.U[op.dofs], W[op.dofs], self.whitened[:, op.dofs])
            Ud, Wd, Wh = rows[key]
            KW = op.stiffness(0) @ Wd
            cross = Ud.T @ KW
            KU[q, :s, s:] = cross
            KU[q, s:, :s] = cross.T
            KU[q, s:, s:] = op.strain_energy.gram(W, 0)
            SK[q, :, s:] = Wh @ KW
        self.U = np.column_stack([self.U, W])
        self.KU, self.SK = KU, SK
        self.aU = np.array([self.U.T @ a for a in self.loads])
        self.gU = np.array([self.U.T @ g for g in self.slater])

    def slater_weights(self, coords: np.ndarray) -> np.ndarray:
        """The weights of the Slater terms at ``coords`` (the additive form above)."""
        parts = {side: lagrange_weights(self.slater_points[side], coords[1 + side])
                 for side in (0, 1) if self.slater_points[side].size}
        count = {side: 0 for side in parts}
        out = np.zeros(len(self.slater_terms))
        for i, side in enumerate(self.slater_terms):
            if side is None:
                out[i] = 1.0 - len(parts)
            else:
                out[i] = parts[side][count[side]]
                count[side] += 1
        return out

    def evaluate(self, config: Any) -> StaticFigures:
        """k and df/dL of ``config`` (in the model's box) with their estimates."""
        from ..detuning.analysis import STRETCH_FORCE_N

        c = coordinates(config)
        wK, _, _ = self.affine.weights(c)
        lt = lagrange_weights(self.affine.points["wall_thickness_mm"], c[0])
        lg = self.slater_weights(c)
        F = STRETCH_FORCE_N
        Kr = np.tensordot(wK, self.KU, axes=1)
        a = lt @ self.aU
        coef = np.linalg.solve(0.5 * (Kr + Kr.T), -F * a)
        dL = -float(a @ coef)
        gx = float((lg @ self.gU) @ coef)
        res = -F * (lt @ self.Sa) - np.tensordot(wK, self.SK, axes=1) @ coef
        scale = self.affine.nominal[3] / c[3]          # the nominal K's dual norm, E₀/E
        factor = sketch_factor(SKETCH_ROWS) / SKETCH_ROWS
        r2 = float(res @ res) * factor * scale
        g2 = float(np.sum((lg @ self.Sg) ** 2)) * factor * scale
        est_k = r2 / (F * dL)
        est_t = np.sqrt(g2 * r2) / abs(gx) + est_k
        return StaticFigures(F / dL, gx / dL, {"stiffness": est_k, "tuning": est_t}, self.floor)

    def measure_interpolation_error(self, model: Any, corners: list) -> dict:
        """The relative error of k and df/dL at ``corners`` (configs: the box's corners and a
        few points inside) against :func:`truth_statics`: the interpolation of the terms and the
        RF mesh's noise in g; :attr:`floor` becomes twice it."""
        worst = {"stiffness": 0.0, "tuning": 0.0}
        rf_cache: dict = {}
        for cfg in corners:
            _, k, t = truth_statics(model, cfg, rf_cache)
            red = self.evaluate(cfg)
            worst["stiffness"] = max(worst["stiffness"], abs(red.axial_stiffness_n_per_m / k - 1))
            worst["tuning"] = max(worst["tuning"], abs(red.tuning_sensitivity_hz_per_m / t - 1))
        self.floor = {key: 2.0 * v for key, v in worst.items()}
        logger.info("rb statics: error at the box corners: stiffness %.2e, df/dL %.2e",
                    worst["stiffness"], worst["tuning"])
        return worst
