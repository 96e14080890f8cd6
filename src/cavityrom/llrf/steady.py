"""The static Lorentz-detuned resonance curve of a generator-driven cavity (CW, no feedback).

With a static Lorentz coefficient K_L (Hz/(MV/m)²), the detuning of the cavity in steady state is
``Δf = Δf0 + K_L Eacc²``. In the units ``x = Δf0/f½``, ``y = |V|²/V₀²`` (V₀ the on-resonance
voltage of the same drive, ``V₀ = |2 V_fwd − R_L I_b|``) and ``κ = K_L E₀²/f½`` (E₀ = V₀/L in
MV/m), the steady state of :mod:`cavityrom.llrf.cavity` is the cubic::

    y (1 + (x + κ y)²) = 1

It has three real roots for some x (a bistable, fold-over resonance) iff ``|κ| > 8/(3√3)``. The
turning points (where dx/dy = 0 along the curve) solve ``4 κ² y³ (1 − y) = 1`` with
``x = −κ y − sign(κ) √(1/y − 1)``.

Examples
--------
>>> round(BISTABILITY_THRESHOLD, 6)
1.539601
>>> c = resonance_curve(-3.0, [2.8])
>>> bool(c.bistable), int(c.n_roots[0])
(True, 3)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .cavity import CavityParameters

__all__ = ["BISTABILITY_THRESHOLD", "ResonanceCurve", "lorentz_kappa", "cubic_roots",
           "turning_points", "resonance_curve"]

log = logging.getLogger(__name__)

#: |κ| above which the Lorentz-detuned resonance is bistable: 8/(3√3)
BISTABILITY_THRESHOLD = 8.0 / (3.0 * math.sqrt(3.0))


def lorentz_kappa(params: CavityParameters, lorentz_hz_per_mv2: float, eacc0_mv_m: float) -> float:
    """κ = K_L E₀²/f½.

    Parameters
    ----------
    params : CavityParameters
    lorentz_hz_per_mv2 : float
        Static Lorentz coefficient K_L (Hz/(MV/m)²), usually < 0.
    eacc0_mv_m : float
        E₀, the on-resonance gradient of the drive (MV/m).

    Returns
    -------
    float
    """
    return float(lorentz_hz_per_mv2) * float(eacc0_mv_m) ** 2 / params.half_bandwidth_hz


def cubic_roots(kappa: float, x: float) -> np.ndarray:
    """The real roots y ∈ (0, 1] of ``y (1 + (x + κ y)²) = 1``, ascending.

    Parameters
    ----------
    kappa : float
    x : float

    Returns
    -------
    numpy.ndarray
        One or three roots (two coincide at a turning point).
    """
    k = float(kappa)
    x = float(x)
    if k == 0.0:
        return np.array([1.0 / (1.0 + x * x)])
    r = np.roots([k * k, 2.0 * x * k, 1.0 + x * x, -1.0])
    scale = max(1.0, float(np.max(np.abs(r))))
    y = np.sort(r[np.abs(r.imag) <= 1e-7 * scale].real)
    y = y[(y > 0) & (y <= 1.0 + 1e-9)]
    # one Newton step each against the rounding of np.roots
    f = y * (1 + (x + k * y) ** 2) - 1
    df = 1 + (x + k * y) ** 2 + 2 * k * y * (x + k * y)
    ok = np.abs(df) > 1e-8
    y[ok] -= f[ok] / df[ok]
    return y


def turning_points(kappa: float) -> np.ndarray:
    """The turning points (x, y) of the resonance curve (none unless |κ| > 8/(3√3)).

    Parameters
    ----------
    kappa : float

    Returns
    -------
    numpy.ndarray, shape (m, 2)
        Rows (x, y), ascending in y (m = 0 or 2; 1 exactly at the threshold).
    """
    k = float(kappa)
    if k == 0.0:
        return np.zeros((0, 2))
    r = np.roots([-4 * k * k, 4 * k * k, 0.0, 0.0, -1.0])
    y = np.sort(r[np.abs(r.imag) <= 1e-9].real)
    y = y[(y > 0) & (y < 1)]
    if y.size == 0:
        return np.zeros((0, 2))
    x = -k * y - math.copysign(1.0, k) * np.sqrt(1.0 / y - 1.0)
    return np.column_stack([x, y])


@dataclass(frozen=True)
class ResonanceCurve:
    """The Lorentz-detuned resonance curve on a grid of x.

    Attributes
    ----------
    kappa : float
    x : numpy.ndarray, shape (m,)
        Δf0/f½.
    roots : numpy.ndarray, shape (m, 3)
        The real roots y per x, ascending, NaN where fewer than three.
    n_roots : numpy.ndarray, shape (m,)
    turning_points : numpy.ndarray, shape (t, 2)
        (x, y) of the fold.
    bistable : bool
        Three real roots somewhere on the grid.
    threshold : float
        8/(3√3).
    """

    kappa: float
    x: np.ndarray
    roots: np.ndarray
    n_roots: np.ndarray
    turning_points: np.ndarray
    bistable: bool
    threshold: float = BISTABILITY_THRESHOLD

    @property
    def upper(self) -> np.ndarray:
        """The largest root per x."""
        return np.nanmax(self.roots, axis=1)

    @property
    def lower(self) -> np.ndarray:
        """The smallest root per x."""
        return np.nanmin(self.roots, axis=1)


def resonance_curve(kappa: float, x) -> ResonanceCurve:
    """All real roots of the cubic on a grid of x, the turning points and the bistability flag.

    Parameters
    ----------
    kappa : float
        κ = K_L E₀²/f½ (see :func:`lorentz_kappa`).
    x : array_like
        Δf0/f½ values.

    Returns
    -------
    ResonanceCurve
    """
    k = float(kappa)
    if not math.isfinite(k):
        raise InputError("kappa", f"must be finite, got {kappa!r}")
    xs = np.atleast_1d(np.asarray(x, dtype=float))
    roots = np.full((xs.size, 3), np.nan)
    n = np.zeros(xs.size, int)
    for i, xi in enumerate(xs):
        y = cubic_roots(k, xi)
        roots[i, :y.size] = y
        n[i] = y.size
    tp = turning_points(k)
    bistable = bool(np.any(n == 3))
    log.debug("resonance curve kappa=%g: %d turning points, bistable=%s", k, len(tp), bistable)
    return ResonanceCurve(k, xs, roots, n, tp, bistable)
