"""What the targets identify: singular values, standard errors, correlations, null directions.

At the solution, with J the Jacobian of the weighted residuals with respect to the scaled
parameters x ∈ [0, 1] (m targets, p parameters) and J = U S Vᵀ its SVD:

- a singular value s_k < RCOND · s_max is an *unidentifiable direction* v_k: moving the
  parameters along v_k changes no frequency (to first order);
- the residual variance is σ² = ‖r‖² / (m − rank) and the covariance of x is the pseudo-inverse
  C_x = σ² V₊ S₊⁻² V₊ᵀ over the identifiable directions (Gauss-Newton, Bates & Watts 1988);
  parameter i has the standard error span_i sqrt(C_x,ii) and the 95 % interval ± t(0.975, m −
  rank) · SE;
- a parameter with a component > NULL_TOL on a null direction gets **no** standard error and
  no correlation (they would be false precision); the sentence for the direction says which
  combination is identified instead. E and ρ enter only through E/ρ: their identified
  combination, the bar wave speed c = sqrt(E/ρ), is reported with its error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .parameters import Parameter

__all__ = ["Identifiability", "analyse_identifiability", "RCOND", "NULL_TOL", "E_KEY", "RHO_KEY"]

#: singular values below RCOND * s_max are unidentifiable directions
RCOND = 1e-6
#: a parameter with a larger component on a null direction is not identifiable
NULL_TOL = 1e-3
E_KEY = "material.youngs_modulus_gpa"
RHO_KEY = "material.density_kg_m3"


@dataclass
class Identifiability:
    """Result of :func:`analyse_identifiability`; ``None`` entries = not identifiable/defined."""

    singular_values: list[float]
    rank: int
    dof: int
    sigma: float | None
    identifiable: list[bool]
    standard_errors: list[float | None]
    ci95: list[float | None]
    correlation: list[list[float | None]]
    null_directions: list[list[float]]
    sentences: list[str] = field(default_factory=list)
    combinations: list[dict] = field(default_factory=list)


def _wave_speed(parameters, values, C, sigma_ok):
    """c = sqrt(E/ρ) (m/s) and its standard error from C_x, when E and ρ are both varied."""
    keys = [p.key for p in parameters]
    iE, iR = keys.index(E_KEY), keys.index(RHO_KEY)
    E, rho = values[iE], values[iR]
    c = math.sqrt(E * 1e9 / rho)
    g = np.zeros(len(parameters))
    g[iE] = parameters[iE].span / E
    g[iR] = -parameters[iR].span / rho
    se = 0.5 * c * math.sqrt(max(float(g @ C @ g), 0.0)) if sigma_ok else None
    return {"name": "bar wave speed sqrt(E/rho)", "unit": "m/s", "value": c,
            "standard_error": se, "E_over_rho_value": E / rho,
            "E_over_rho_standard_error": None if se is None else 2 * (E / rho) * se / c}


def analyse_identifiability(J: np.ndarray, r: np.ndarray, parameters: Sequence[Parameter],
                            values: Sequence[float]) -> Identifiability:
    """Identifiability of the parameters from J (m x p, scaled x) and r at the solution.

    Parameters
    ----------
    J : ndarray (m, p)
        d r / d x at the solution, x scaled to the bounds.
    r : ndarray (m,)
        Weighted log residuals at the solution.
    parameters, values
        The parameters and their fitted values (physical units).

    Returns
    -------
    Identifiability
        See the module docstring for the equations.
    """
    J = np.asarray(J, float)
    m, p = J.shape
    U, s, Vt = np.linalg.svd(J, full_matrices=True)
    s_full = np.zeros(p)
    s_full[: s.size] = s
    smax = float(s_full.max()) if p else 0.0
    keep = s_full > RCOND * smax if smax > 0 else np.zeros(p, bool)
    rank = int(keep.sum())
    V = Vt.T
    Vn = V[:, ~keep]
    identifiable = [bool(np.all(np.abs(Vn[i]) < NULL_TOL)) for i in range(p)]
    dof = m - rank
    sigma = math.sqrt(float(r @ r) / dof) if dof > 0 else None
    C = np.zeros((p, p))
    if rank:
        Vk = V[:, keep]
        C = (Vk / s_full[keep] ** 2) @ Vk.T * (sigma ** 2 if sigma is not None else 0.0)
    t = float(stats.t.ppf(0.975, dof)) if dof > 0 else None
    se: list[float | None] = []
    ci: list[float | None] = []
    for i, par in enumerate(parameters):
        if identifiable[i] and sigma is not None:
            se.append(par.span * math.sqrt(max(C[i, i], 0.0)))
            ci.append(t * se[-1])
        else:
            se.append(None)
            ci.append(None)
    corr: list[list[float | None]] = []
    for i in range(p):
        row = []
        for j in range(p):
            ok = identifiable[i] and identifiable[j] and sigma is not None and C[i, i] > 0 \
                and C[j, j] > 0
            row.append(float(C[i, j] / math.sqrt(C[i, i] * C[j, j])) if ok else None)
        corr.append(row)
    sentences, combos = [], []
    for k in range(Vn.shape[1]):
        v = Vn[:, k]
        v = v * np.sign(v[np.argmax(np.abs(v))])
        involved = [i for i in range(p) if abs(v[i]) > 0.05]
        names = [parameters[i].label for i in involved]
        keys = {parameters[i].key for i in involved}
        if keys == {E_KEY, RHO_KEY}:
            combo = _wave_speed(parameters, values, C, sigma is not None)
            combos.append(combo)
            err = "" if combo["standard_error"] is None else f" ± {combo['standard_error']:.3g}"
            sentences.append(
                "Young's modulus and density change every frequency only through E/ρ: only "
                "their ratio is identified, as the bar wave speed sqrt(E/ρ) = "
                f"{combo['value']:.5g}{err} m/s; E and ρ alone are not identified (no error "
                "is given for them).")
        elif len(involved) == 1:
            sentences.append(f"{names[0]} changes no target frequency: it is not identified "
                             "by these targets (no error is given for it).")
        else:
            mix = ", ".join(f"{v[i]:+.2f} × range of {parameters[i].label}" for i in involved)
            sentences.append(f"Moving {', '.join(names)} together ({mix}) changes no target "
                             "frequency: the targets identify only a combination of them; "
                             "their separate values are not identified (no error is given).")
    return Identifiability(
        singular_values=[float(x) for x in s_full], rank=rank, dof=dof, sigma=sigma,
        identifiable=identifiable, standard_errors=se, ci95=ci, correlation=corr,
        null_directions=[[float(x) for x in Vn[:, k]] for k in range(Vn.shape[1])],
        sentences=sentences, combinations=combos)
