"""The least-squares driver: bounded Gauss-Newton (trust-region reflective) on FE re-solves.

minimise ½ Σ_i w_i ln²(f_model,i(p) / f_target,i) over lo <= p <= hi

with :func:`scipy.optimize.least_squares` (``method="trf"``) in the scaled parameters
x = (p − lo)/(hi − lo) ∈ [0, 1]. The Jacobian column of a parameter is

- exact for Young's modulus, d r_i/d x = sqrt(w_i) · span / (2E), and for the density when there
  is no end mass, −sqrt(w_i) · span / (2ρ) (:mod:`cavityrom.calibrate.model`);
- otherwise a central difference [r(x + h e_j) − r(x − h e_j)] / (2h) (one-sided at a bound) of
  FE re-solves of the *same* modes (assignment frozen at the centre), all columns' solves at once
  on the evaluator (serial, or parallel on Dask). The untied targets are re-assigned one-to-one at
  every new centre.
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
from .model import SerialEvaluator, scales_with_density
from .parameters import Parameter, apply_values, config_with
from .residuals import ModeRef, assign, frequencies_of, residuals
from .targets import Target

__all__ = ["CalibrationResult", "calibrate", "DEFAULT_STEP", "DEFAULT_MAX_ITERATIONS"]

logger = logging.getLogger(__name__)

#: central-difference step in scaled units (a fraction of each parameter's range)
DEFAULT_STEP = 0.01
DEFAULT_MAX_ITERATIONS = 30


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
    solves: int
    status: int
    message: str
    elapsed_s: float
    config: Config
    at_bound: list[bool] = field(default_factory=list)

    @property
    def fitted_config(self) -> Config:
        return config_with(self.config, self.parameters, self.values)


def _analytic_slope(p: Parameter, data: dict) -> float | None:
    """d ln f / d p when it is exact and the same for every mode (E; ρ without end mass)."""
    if p.key == E_KEY:
        return 0.5 / data["material"]["youngs_modulus_gpa"]
    if p.key == RHO_KEY and scales_with_density(data):
        return -0.5 / data["material"]["density_kg_m3"]
    return None


def calibrate(config: Config, targets: Sequence[Target], parameters: Sequence[Parameter],
              evaluator: Any = None, step: float = DEFAULT_STEP,
              max_iterations: int = DEFAULT_MAX_ITERATIONS, tol: float = 1e-8) -> CalibrationResult:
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
        At most this many Jacobian evaluations (Gauss-Newton iterations).
    tol : float
        ``ftol`` = ``xtol`` = ``gtol`` of :func:`scipy.optimize.least_squares`.

    Returns
    -------
    CalibrationResult
    """
    t0 = time.perf_counter()
    ev = SerialEvaluator() if evaluator is None else evaluator
    targets, parameters = list(targets), list(parameters)
    supports = list(dict.fromkeys(t.support for t in targets))
    counter = {"solves": 0}
    cache: dict[bytes, tuple] = {}

    def values(x):
        return [p.value(float(xi)) for p, xi in zip(parameters, x)]

    def listings(xs):
        datas = [apply_values(config, parameters, values(x)) for x in xs]
        counter["solves"] += len(datas)
        return datas, ev.map(datas, supports)

    def centre(x):
        key = np.asarray(x, float).tobytes()
        if key not in cache:
            (data,), (listing,) = listings([x])
            refs = assign(targets, listing)
            f = np.array([r.frequency_hz for r in refs])
            cache.clear()
            cache[key] = (data, listing, refs, f, residuals(targets, f))
        return cache[key]

    iterations: list[dict] = []

    def fun(x):
        return centre(x)[4]

    def jac(x):
        data, listing, refs, f0, r0 = centre(x)
        w = np.sqrt([t.weight for t in targets])
        J = np.zeros((len(targets), len(parameters)))
        points, cols = [], []
        for j, p in enumerate(parameters):
            slope = _analytic_slope(p, data)
            if slope is not None:
                J[:, j] = w * slope * p.span
                continue
            xp, xm = np.array(x, float), np.array(x, float)
            xp[j], xm[j] = min(x[j] + step, 1.0), max(x[j] - step, 0.0)
            points += [xp, xm]
            cols.append((j, xp[j] - xm[j]))
        if points:
            _, lists = listings(points)
            for k, (j, dx) in enumerate(cols):
                fp = frequencies_of(refs, lists[2 * k])
                fm = frequencies_of(refs, lists[2 * k + 1])
                J[:, j] = w * (np.log(fp) - np.log(fm)) / dx
        iterations.append({"iteration": len(iterations) + 1, "values": values(x),
                           "cost": float(0.5 * r0 @ r0),
                           "rms_log_residual": float(np.sqrt(np.mean(r0 ** 2)))})
        logger.info("calibrate: iteration %d, rms log residual %.4g, %s", len(iterations),
                    iterations[-1]["rms_log_residual"],
                    ", ".join(f"{p.label} = {v:.6g}" for p, v in zip(parameters, values(x))))
        return J

    x0 = np.array([p.scaled(p.start) for p in parameters])
    _, _, refs0, f_before, r_before = centre(x0)
    res = least_squares(fun, x0, jac=jac, bounds=(0.0, 1.0), method="trf", x_scale=1.0,
                        ftol=tol, xtol=tol, gtol=tol, max_nfev=4 * max_iterations)
    x = res.x
    _, _, refs, f_after, r_after = centre(x)
    J = np.asarray(res.jac)  # at res.x: TRF evaluates the Jacobian at every accepted point
    vals = values(x)
    ident = analyse_identifiability(np.asarray(J), r_after, parameters, vals)
    return CalibrationResult(
        parameters=parameters, targets=targets, start=[p.start for p in parameters], values=vals,
        model_before_hz=[float(v) for v in f_before], model_after_hz=[float(v) for v in f_after],
        residuals_before=[float(v) for v in r_before], residuals_after=[float(v) for v in r_after],
        assignment_before=refs0, assignment_after=refs, jacobian=np.asarray(J),
        identifiability=ident, iterations=iterations, nfev=int(res.nfev),
        njev=int(res.njev or 0), solves=counter["solves"], status=int(res.status),
        message=str(res.message), elapsed_s=time.perf_counter() - t0, config=config,
        at_bound=[bool(xi <= 1e-9 or xi >= 1 - 1e-9) for xi in x])
