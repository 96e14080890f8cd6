"""Ponderomotive (Lorentz-force) stability of a generator-driven cavity and its mechanics.

The open-loop cavity (constant V_fwd, constant beam) coupled to the mechanics through the
Lorentz force, state ``ξ = [Re V, Im V, x]`` (x the n mechanical states)::

    dV/dt = −(ω½ − iΔω) V + W,   W = 2 V_fwd − R_L I_b
    dx/dt = A x + B[:, 1] s|V|²,   Δω = 2π (Δf0 + C_det x + D_det,1 s|V|²),   s = 1/(L·1e6)²

is linearised about each steady state (the roots of the cubic of :mod:`cavityrom.llrf.steady`);
the eigenvalues of the real Jacobian give the growth (Re λ > 0) or decay rate of a small
perturbation, the margin is −max Re λ (1/s).

Examples
--------
>>> from cavityrom.llrf.cavity import CavityParameters
>>> from cavityrom.llrf.mechanics import plant_from_modes
>>> p = CavityParameters(1.3e9, 1036.0, 3e6, 1.038)
>>> w = 2 * 3.141592653589793 * 200
>>> plant = plant_from_modes([200.0], 0.01, 1.0, [[0, -w**2, 0]], [0.0], [1.0])
>>> [round(op.eacc_mv_m, 3) for op in operating_points(p, plant, 7.785e6, 0.0)]
[12.299]
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .cavity import CavityParameters
from .mechanics import MechanicalPlant, steady_state
from .steady import cubic_roots

__all__ = ["OperatingPoint", "StabilityMap", "operating_points", "jacobian", "eigenvalues",
           "stability_margin", "stability_map"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OperatingPoint:
    """A steady state of the open-loop cavity with the mechanics.

    Attributes
    ----------
    voltage : complex
        V (V, in the drive's frame).
    detuning_hz : float
        Total static detuning Δf = Δf0 + K_L Eacc² (Hz).
    state : numpy.ndarray, shape (n,)
        Mechanical equilibrium state.
    eacc_mv_m : float
    offset_hz : float
        Δf0 (Hz).
    """

    voltage: complex
    detuning_hz: float
    state: np.ndarray
    eacc_mv_m: float
    offset_hz: float


def _drive_term(params: CavityParameters, drive, beam_current) -> complex:
    return 2.0 * complex(drive) - params.loaded_resistance_ohm * complex(beam_current)


def operating_points(params: CavityParameters, plant: MechanicalPlant, drive: complex,
                     detuning_offset_hz: float = 0.0, beam_current: complex = 0.0) -> list[OperatingPoint]:
    """All steady states of a constant drive (one, or three on the bistable part).

    Parameters
    ----------
    params : CavityParameters
    plant : MechanicalPlant
        A must be invertible (no rigid-body mode) when n > 0.
    drive : complex
        V_fwd (V).
    detuning_offset_hz : float
        Δf0 (Hz): the detuning at zero field.
    beam_current : complex
        I_b = I₀ e^{−iφ_b} (A).

    Returns
    -------
    list of OperatingPoint
        Ascending in |V|.
    """
    w = _drive_term(params, drive, beam_current)
    if w == 0:
        raise InputError("drive", "the drive and beam give no field (2 V_fwd - R_L I_b = 0)")
    s = params.eacc2_per_v2
    k_l = plant.static_lorentz_hz_per_mv2
    f_half = params.half_bandwidth_hz
    kappa = k_l * abs(w) ** 2 * s / f_half
    out = []
    for y in cubic_roots(kappa, detuning_offset_hz / f_half):
        e2 = y * abs(w) ** 2 * s
        df = detuning_offset_hz + k_l * e2
        v = w / (1.0 - 1j * df / f_half)
        out.append(OperatingPoint(complex(v), float(df), steady_state(plant, [0.0, e2, 0.0]),
                                  math.sqrt(e2), float(detuning_offset_hz)))
    return out


def jacobian(params: CavityParameters, plant: MechanicalPlant, point: OperatingPoint) -> np.ndarray:
    """The real Jacobian of ``[Re V, Im V, x]`` at an operating point.

    Parameters
    ----------
    params : CavityParameters
    plant : MechanicalPlant
    point : OperatingPoint

    Returns
    -------
    numpy.ndarray, shape (n + 2, n + 2)
    """
    n = plant.n_states
    wh = params.omega_half
    s = params.eacc2_per_v2
    p, q = point.voltage.real, point.voltage.imag
    dw = 2 * math.pi * point.detuning_hz
    k_s = plant.d[1, 1]
    # ∂Δω/∂(p, q, x)
    gp = 2 * math.pi * k_s * s * 2 * p
    gq = 2 * math.pi * k_s * s * 2 * q
    gx = 2 * math.pi * plant.c[1]
    jac = np.zeros((n + 2, n + 2))
    jac[0, 0] = -wh - q * gp
    jac[0, 1] = -dw - q * gq
    jac[0, 2:] = -q * gx
    jac[1, 0] = dw + p * gp
    jac[1, 1] = -wh + p * gq
    jac[1, 2:] = p * gx
    if n:
        jac[2:, 0] = plant.b[:, 1] * s * 2 * p
        jac[2:, 1] = plant.b[:, 1] * s * 2 * q
        jac[2:, 2:] = plant.a
    return jac


def eigenvalues(params: CavityParameters, plant: MechanicalPlant, point: OperatingPoint) -> np.ndarray:
    """Eigenvalues (1/s) of :func:`jacobian`, sorted by descending real part.

    Parameters
    ----------
    params : CavityParameters
    plant : MechanicalPlant
    point : OperatingPoint

    Returns
    -------
    numpy.ndarray, complex
    """
    lam = np.linalg.eigvals(jacobian(params, plant, point))
    return lam[np.argsort(-lam.real, kind="stable")]


def stability_margin(params: CavityParameters, plant: MechanicalPlant, point: OperatingPoint) -> float:
    """−max Re λ (1/s): > 0 stable, < 0 the growth rate of the fastest unstable perturbation.

    Parameters
    ----------
    params : CavityParameters
    plant : MechanicalPlant
    point : OperatingPoint

    Returns
    -------
    float
    """
    return float(-eigenvalues(params, plant, point)[0].real)


@dataclass(frozen=True)
class StabilityMap:
    """max Re λ over a sweep of the static detuning offset.

    Attributes
    ----------
    offsets_hz : numpy.ndarray, shape (m,)
    eacc_mv_m : numpy.ndarray, shape (m, 3)
        Gradient of each steady state, ascending, NaN where fewer than three.
    max_real_per_s : numpy.ndarray, shape (m, 3)
        max Re λ of each steady state (1/s).
    """

    offsets_hz: np.ndarray
    eacc_mv_m: np.ndarray
    max_real_per_s: np.ndarray

    @property
    def upper_max_real_per_s(self) -> np.ndarray:
        """max Re λ of the highest-field steady state per offset."""
        idx = np.sum(~np.isnan(self.eacc_mv_m), axis=1) - 1
        return self.max_real_per_s[np.arange(len(idx)), idx]

    @property
    def margin_per_s(self) -> np.ndarray:
        """−max Re λ of the highest-field steady state per offset."""
        return -self.upper_max_real_per_s


def stability_map(params: CavityParameters, plant: MechanicalPlant, drive: complex,
                  detuning_offsets_hz, beam_current: complex = 0.0) -> StabilityMap:
    """max Re λ of every steady state per static detuning offset.

    Parameters
    ----------
    params : CavityParameters
    plant : MechanicalPlant
    drive : complex
        V_fwd (V).
    detuning_offsets_hz : array_like
        Δf0 values (Hz).
    beam_current : complex
        I_b (A).

    Returns
    -------
    StabilityMap
    """
    offs = np.atleast_1d(np.asarray(detuning_offsets_hz, dtype=float))
    e = np.full((offs.size, 3), np.nan)
    r = np.full((offs.size, 3), np.nan)
    for i, off in enumerate(offs):
        for j, op in enumerate(operating_points(params, plant, drive, off, beam_current)):
            e[i, j] = op.eacc_mv_m
            r[i, j] = eigenvalues(params, plant, op)[0].real
    return StabilityMap(offs, e, r)
