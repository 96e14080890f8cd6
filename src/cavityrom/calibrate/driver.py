"""The least-squares driver: bounded Gauss-Newton (trust-region reflective) on FE re-solves.

minimise ½ Σ_i w_i ln²(f_model,i(p) / f_target,i) over lo <= p <= hi

with :func:`scipy.optimize.least_squares` (``method="trf"``) in the scaled parameters
x = (p − lo)/(hi − lo) ∈ [0, 1]. The Jacobian column of a parameter is

- exact for Young's modulus, d r_i/d x = sqrt(w_i) · span / (2E) (without an elastic end
  support), and for the density, −sqrt(w_i) · span / (2ρ) (without end masses)
  (:mod:`cavityrom.calibrate.model`);
- otherwise a central difference [r(x + h e_j) − r(x − h e_j)] / (2h) (one-sided at a bound) of
  FE re-solves of the *same* modes (assignment frozen at the centre), all columns' solves at once
  on the evaluator (serial, or parallel on Dask). A geometric parameter moves the centre's mesh
  (:func:`cavityrom.geometry.morph.morph_mesh`) instead of remeshing, so the quotient is the
  derivative of one discrete model (a fresh mesh of x ± h may change its topology and jump).

Every residual itself is the plain model at x (a fresh mesh, what ``cavityrom modes`` computes
for the same config). The untied targets are re-assigned one-to-one at every new centre.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..config import Config
from .identifiability import E_KEY, RHO_KEY, Identifiability, analyse_identifiability
from .model import SerialEvaluator, scales_with_density, scales_with_modulus
from .parameters import Parameter, apply_values, config_with
from .residuals import ModeRef, assign, frequencies_of, residuals
from .targets import Target

__all__ = ["CalibrationResult", "Problem", "calibrate", "DEFAULT_STEP", "DEFAULT_MAX_ITERATIONS",
           "DEFAULT_TOL"]

logger = logging.getLogger(__name__)

#: central-difference step in scaled units (a fraction of each parameter's range)
DEFAULT_STEP = 0.01
DEFAULT_MAX_ITERATIONS = 30
#: a fitted value within this fraction of its range from a bound is reported as at the bound
#: (the trust-region iterates stay strictly inside)
AT_BOUND = 1e-3
#: ftol = xtol = gtol of least_squares: a relative cost change of 1e-6 is far below any
#: measurement error, and 1e-6 of a range far below any standard error
DEFAULT_TOL = 1e-6


@dataclass
class CalibrationResult:
    """A finished calibration (plain data; the report is made from it)."""

    parameters: list[Parameter]
    targets: list[Target]
    start: list[float]
    values: list[float]
    model_before_hz: list[float]
    model_after_hz: list[float]
    residuals_before: list[float]
    residuals_after: list[float]
    assignment_before: list[ModeRef]
    assignment_after: list[ModeRef]
    jacobian: np.ndarray
    identifiability: Identifiability
    iterations: list[dict]
    nfev: int
    njev: int
    work: dict
    status: int
    message: str
    elapsed_s: float
    config: Config
    at_bound: list[bool] = field(default_factory=list)

    @property
    def fitted_config(self) -> Config:
        return config_with(self.config, self.parameters, self.values)


def _analytic_slope(p: Parameter, data: dict) -> float | None:
    """d ln f / d p when it is exact and the same for every mode (E without an elastic end
    support; ρ without end masses)."""
    if p.key == E_KEY and scales_with_modulus(data):
        return 0.5 / data["material"]["youngs_modulus_gpa"]
    if p.key == RHO_KEY and scales_with_density(data):
        return -0.5 / data["material"]["density_kg_m3"]
    return None


class Problem:
    """The residuals and the Jacobian of a calibration in the scaled parameters x ∈ [0, 1].

    ``residual(x)`` solves the model at x, assigns the targets to its modes and returns the
    weighted log residuals; ``jacobian(x)`` differentiates them with the assignment of x frozen
    (module docstring). The last centre is cached, so ``jacobian(x)`` after ``residual(x)``
    costs only the perturbed solves, all handed to the evaluator at once.
    """

    def __init__(self, config: Config, targets: Sequence[Target], parameters: Sequence[Parameter],
                 evaluator: Any = None, step: float = DEFAULT_STEP):
        self.config = config
        self.targets = list(targets)
        self.parameters = list(parameters)
        self.evaluator = SerialEvaluator() if evaluator is None else evaluator
        self.step = float(step)
        self.supports = list(dict.fromkeys(t.support for t in self.targets))
        self.weights = np.sqrt([t.weight for t in self.targets])
        self._cache: dict[bytes, tuple] = {}

    def values(self, x) -> list[float]:
        """Physical values of the scaled x."""
        return [p.value(float(xi)) for p, xi in zip(self.parameters, x)]

    def _listings(self, xs, reference: dict | None = None) -> tuple[list[dict], list[dict]]:
        datas = [apply_values(self.config, self.parameters, self.values(x)) for x in xs]
        return datas, self.evaluator.map(datas, self.supports, reference=reference)

    def centre(self, x) -> tuple[dict, dict, list[ModeRef], np.ndarray, np.ndarray]:
        """(config dict, listing, assignment, model frequencies, residuals) at x."""
        key = np.asarray(x, float).tobytes()
        if key not in self._cache:
            (data,), (listing,) = self._listings([x])
            refs = assign(self.targets, listing)
            f = np.array([r.frequency_hz for r in refs])
            self._cache.clear()
            self._cache[key] = (data, listing, refs, f, residuals(self.targets, f))
        return self._cache[key]

    def residual(self, x) -> np.ndarray:
        """r_i = sqrt(w_i) ln(f_model,i / f_target,i) at x."""
        return self.centre(x)[4]

    def jacobian(self, x) -> np.ndarray:
        """d r / d x (m targets x p parameters): exact columns for E (and ρ), else central
        differences of step ``step`` (one-sided at a bound) on the modes assigned at x."""
        data, _, refs, _, _ = self.centre(x)
        J = np.zeros((len(self.targets), len(self.parameters)))
        points, cols = [], []
        for j, p in enumerate(self.parameters):
            slope = _analytic_slope(p, data)
            if slope is not None:
                J[:, j] = self.weights * slope * p.span
                continue
            xp, xm = np.array(x, float), np.array(x, float)
            xp[j], xm[j] = min(x[j] + self.step, 1.0), max(x[j] - self.step, 0.0)
            points += [xp, xm]
            cols.append((j, xp[j] - xm[j]))
        if points:
            _, lists = self._listings(points, reference=data)
            for k, (j, dx) in enumerate(cols):
                fp = frequencies_of(refs, lists[2 * k])
                fm = frequencies_of(refs, lists[2 * k + 1])
                J[:, j] = self.weights * (np.log(fp) - np.log(fm)) / dx
        return J


def calibrate(config: Config, targets: Sequence[Target], parameters: Sequence[Parameter],
              evaluator: Any = None, step: float = DEFAULT_STEP,
              max_iterations: int = DEFAULT_MAX_ITERATIONS, tol: float = DEFAULT_TOL) -> CalibrationResult:
    """Fit ``parameters`` of ``config`` to ``targets`` (module docstring).

    Parameters
    ----------
    config : Config
        The starting model (parameters at their ``start`` values).
    targets : sequence of Target
        Checked against ``config.modes`` (:func:`~cavityrom.calibrate.targets.check_targets`).
    parameters : sequence of Parameter
    evaluator : SerialEvaluator or DaskEvaluator, optional
        Where the FE solves run (default: this process).
    step : float
        Central-difference step, as a fraction of each range.
    max_iterations : int
        At most this many trust-region steps (residual evaluations after the start; each
        accepted step is followed by one Jacobian evaluation).
    tol : float
        ``ftol`` = ``xtol`` = ``gtol`` of :func:`scipy.optimize.least_squares`.

    Returns
    -------
    CalibrationResult
    """
    t0 = time.perf_counter()
    problem = Problem(config, targets, parameters, evaluator, step)
    ev, targets, parameters = problem.evaluator, problem.targets, problem.parameters
    work0 = dict(getattr(ev, "work", {}))
    iterations: list[dict] = []

    def jac(x):
        J = problem.jacobian(x)
        r0 = problem.residual(x)
        vals = problem.values(x)
        iterations.append({"iteration": len(iterations) + 1, "values": vals,
                           "cost": float(0.5 * r0 @ r0),
                           "rms_log_residual": float(np.sqrt(np.mean(r0 ** 2))),
                           "elapsed_s": time.perf_counter() - t0})
        logger.info("calibrate: iteration %d, rms log residual %.4g, %s", len(iterations),
                    iterations[-1]["rms_log_residual"],
                    ", ".join(f"{p.label} = {v:.6g}" for p, v in zip(parameters, vals)))
        return J

    x0 = np.array([p.scaled(p.start) for p in parameters])
    _, _, refs0, f_before, r_before = problem.centre(x0)
    res = least_squares(problem.residual, x0, jac=jac, bounds=(0.0, 1.0), method="trf",
                        x_scale=1.0, ftol=tol, xtol=tol, gtol=tol, max_nfev=max_iterations + 1)
    x = res.x
    _, _, refs, f_after, r_after = problem.centre(x)
    J = np.asarray(res.jac)  # at res.x: TRF evaluates the Jacobian at every accepted point
    vals = problem.values(x)
    ident = analyse_identifiability(J, r_after, parameters, vals)
    return CalibrationResult(
        parameters=parameters, targets=targets, start=[p.start for p in parameters], values=vals,
        model_before_hz=[float(v) for v in f_before], model_after_hz=[float(v) for v in f_after],
        residuals_before=[float(v) for v in r_before], residuals_after=[float(v) for v in r_after],
        assignment_before=refs0, assignment_after=refs, jacobian=J,
        identifiability=ident, iterations=iterations, nfev=int(res.nfev),
        njev=int(res.njev or 0),
        work={k: v - work0.get(k, 0) for k, v in getattr(ev, "work", {}).items()},
        status=int(res.status), message=str(res.message), elapsed_s=time.perf_counter() - t0,
        config=config, at_bound=[bool(xi <= AT_BOUND or xi >= 1 - AT_BOUND) for xi in x])
