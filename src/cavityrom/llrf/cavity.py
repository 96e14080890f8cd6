"""The RF cavity's accelerating mode in baseband: parameters, steady state, powers.

Convention (the one used by every module of :mod:`cavityrom.llrf`)
--------------------------------------------------------------------
- ``V(t)`` is the complex accelerating voltage (V) in the frame rotating at the drive frequency
  ``ω_rf``; at the setpoint V is real and positive.
- Linac convention ``R/Q = V²/(ω U)`` (Ω); loaded shunt impedance ``R_L = (R/Q)·Q_L``; half
  bandwidth ``ω½ = ω0/(2 Q_L)`` (rad/s), ``f½ = f0/(2 Q_L)`` (Hz).
- Detuning ``Δω(t) = 2π (f_cavity(t) − f_rf) = 2π Δf(t)``: a cavity above the drive has Δf > 0.
- Envelope equation::

      dV/dt = −(ω½ − iΔω) V + 2 ω½ V_fwd − ω½ R_L I_b

  with ``V_fwd`` the forward wave referred to the cavity voltage and ``I_b = I₀ e^{−iφ_b}`` (I₀ the
  DC beam current, φ_b the beam phase from crest; on crest, φ_b = 0, the beam takes the most
  energy).
- ``P_fwd = |V_fwd|²/R_L``, ``V_refl = V − V_fwd``, ``P_refl = |V − V_fwd|²/R_L``; in steady state
  ``P_fwd − P_refl = Re(V I_b*) = V I₀ cos φ_b`` (the beam power; wall losses neglected, Q0 ≫ Q_L).
- Steady state ``V (1 − iΔf/f½) = 2 V_fwd − R_L I_b``: a cavity above the drive (Δf > 0) leads
  the drive by ``atan(Δf/f½)``.
- ``Eacc = |V|/L_active``; the Lorentz input of the mechanics is Eacc² in (MV/m)².

Examples
--------
>>> p = CavityParameters(1.3e9, 1036.0, 3e6, 1.038)
>>> round(p.half_bandwidth_hz, 3), round(optimal_loaded_q(1036.0, 25e6 * 1.038, 0.009, 0.0))
(216.667, 2783140)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = [
    "MAX_T_OMEGA_HALF",
    "CavityParameters",
    "beam_current",
    "steady_state_voltage",
    "drive_for",
    "forward_power_w",
    "reflected_power_w",
    "optimal_loaded_q",
    "optimal_detuning_hz",
]

log = logging.getLogger(__name__)

#: the largest sample time allowed, as T·ω½ (the ZOH drive and the midpoint detuning hold)
MAX_T_OMEGA_HALF = 0.1


def _positive(name: str, value: float, unit: str = "") -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise InputError(name, f"must be a finite number > 0{unit}, got {value!r}")
    return value


@dataclass(frozen=True)
class CavityParameters:
    """The accelerating mode of a cavity.

    Parameters
    ----------
    frequency_hz : float
        Resonance frequency f0 (Hz).
    r_over_q_ohm : float
        R/Q in the linac convention V²/(ωU) (Ω).
    loaded_q : float
        Loaded quality factor Q_L.
    active_length_m : float
        Active length L (m): Eacc = |V|/L.
    """

    frequency_hz: float
    r_over_q_ohm: float
    loaded_q: float
    active_length_m: float

    def __post_init__(self):
        for name, unit in (("frequency_hz", " Hz"), ("r_over_q_ohm", " Ohm"), ("loaded_q", ""),
                           ("active_length_m", " m")):
            object.__setattr__(self, name, _positive(name, getattr(self, name), unit))

    @property
    def half_bandwidth_hz(self) -> float:
        """f½ = f0/(2 Q_L) (Hz)."""
        return self.frequency_hz / (2.0 * self.loaded_q)

    @property
    def omega_half(self) -> float:
        """ω½ = ω0/(2 Q_L) (rad/s)."""
        return 2.0 * math.pi * self.half_bandwidth_hz

    @property
    def loaded_resistance_ohm(self) -> float:
        """R_L = (R/Q)·Q_L (Ω)."""
        return self.r_over_q_ohm * self.loaded_q

    @property
    def eacc2_per_v2(self) -> float:
        """Factor from |V|² (V²) to Eacc² in (MV/m)²: 1/(L·1e6)²."""
        return 1.0 / (self.active_length_m * 1e6) ** 2

    def voltage_for_eacc(self, eacc_mv_m: float) -> float:
        """|V| (V) of an accelerating gradient (MV/m)."""
        return float(eacc_mv_m) * 1e6 * self.active_length_m


def beam_current(current_a, phase_rad=0.0):
    """The complex beam current I_b = I₀ e^{−iφ_b} of the envelope equation.

    Parameters
    ----------
    current_a : float or array_like
        DC beam current I₀ (A), ≥ 0.
    phase_rad : float or array_like
        Beam phase φ_b from crest (rad).

    Returns
    -------
    complex or numpy.ndarray
    """
    i0 = np.asarray(current_a, dtype=float)
    if np.any(i0 < 0) or not np.all(np.isfinite(i0)):
        raise InputError("beam_current_a", f"must be finite and >= 0 A, got {current_a!r}")
    out = i0 * np.exp(-1j * np.asarray(phase_rad, dtype=float))
    return complex(out) if out.ndim == 0 else out


def steady_state_voltage(params: CavityParameters, v_fwd, detuning_hz=0.0, beam_current_a=0.0,
                         beam_phase_rad=0.0):
    """Steady-state cavity voltage of a constant drive: V = (2V_fwd − R_L I_b)/(1 − iΔf/f½).

    Parameters
    ----------
    params : CavityParameters
    v_fwd : complex or array_like
        Forward wave referred to the cavity voltage (V).
    detuning_hz : float or array_like
        Δf = f_cavity − f_rf (Hz).
    beam_current_a, beam_phase_rad : float or array_like
        I₀ (A) and φ_b (rad) of the beam.

    Returns
    -------
    complex or numpy.ndarray
        V (V, complex, in the drive's frame).
    """
    delta = np.asarray(detuning_hz, dtype=float) / params.half_bandwidth_hz
    ib = beam_current(beam_current_a, beam_phase_rad)
    v = (2.0 * np.asarray(v_fwd, dtype=complex) - params.loaded_resistance_ohm * ib) / (1.0 - 1j * delta)
    return complex(v) if np.ndim(v) == 0 else v


def drive_for(params: CavityParameters, voltage_v, detuning_hz=0.0, beam_current_a=0.0,
              beam_phase_rad=0.0):
    """The forward wave that holds a voltage in steady state: V_fwd = (V(1 − iΔf/f½) + R_L I_b)/2.

    Parameters
    ----------
    params : CavityParameters
    voltage_v : complex or array_like
        Cavity voltage to hold (V; real for the usual setpoint).
    detuning_hz, beam_current_a, beam_phase_rad : float or array_like
        As in :func:`steady_state_voltage`.

    Returns
    -------
    complex or numpy.ndarray
        V_fwd (V).
    """
    delta = np.asarray(detuning_hz, dtype=float) / params.half_bandwidth_hz
    ib = beam_current(beam_current_a, beam_phase_rad)
    vf = 0.5 * (np.asarray(voltage_v, dtype=complex) * (1.0 - 1j * delta)
                + params.loaded_resistance_ohm * ib)
    return complex(vf) if np.ndim(vf) == 0 else vf


def forward_power_w(params: CavityParameters, voltage_v, detuning_hz=0.0, beam_current_a=0.0,
                    beam_phase_rad=0.0):
    """Steady-state forward power (W) that holds a real voltage V (closed form).

    ``P_fwd = V²/(4 R_L) [(1 + R_L I₀ cos φ_b/V)² + (Δf/f½ + R_L I₀ sin φ_b/V)²]``.

    Parameters
    ----------
    params : CavityParameters
    voltage_v : float or array_like
        |V| (V), > 0.
    detuning_hz, beam_current_a, beam_phase_rad : float or array_like
        As in :func:`steady_state_voltage`.

    Returns
    -------
    float or numpy.ndarray
    """
    v = np.asarray(voltage_v, dtype=float)
    if np.any(v <= 0):
        raise InputError("voltage_v", f"must be > 0 V, got {voltage_v!r}")
    rl = params.loaded_resistance_ohm
    i0 = np.asarray(beam_current_a, dtype=float)
    phi = np.asarray(beam_phase_rad, dtype=float)
    delta = np.asarray(detuning_hz, dtype=float) / params.half_bandwidth_hz
    p = v**2 / (4.0 * rl) * ((1.0 + rl * i0 * np.cos(phi) / v) ** 2
                             + (delta + rl * i0 * np.sin(phi) / v) ** 2)
    return float(p) if np.ndim(p) == 0 else p


def reflected_power_w(params: CavityParameters, voltage_v, detuning_hz=0.0, beam_current_a=0.0,
                      beam_phase_rad=0.0):
    """Steady-state reflected power (W) while holding V: |V − V_fwd|²/R_L.

    Parameters
    ----------
    params : CavityParameters
    voltage_v : complex or array_like
        Cavity voltage (V).
    detuning_hz, beam_current_a, beam_phase_rad : float or array_like
        As in :func:`steady_state_voltage`.

    Returns
    -------
    float or numpy.ndarray
    """
    vf = drive_for(params, voltage_v, detuning_hz, beam_current_a, beam_phase_rad)
    p = np.abs(np.asarray(voltage_v, dtype=complex) - vf) ** 2 / params.loaded_resistance_ohm
    return float(p) if np.ndim(p) == 0 else p


def optimal_loaded_q(r_over_q_ohm: float, voltage_v: float, beam_current_a: float,
                     beam_phase_rad: float = 0.0) -> float:
    """The matched loaded Q: Q_L = V/((R/Q) I₀ cos φ_b) (no reflection at optimal detuning).

    Parameters
    ----------
    r_over_q_ohm : float
        R/Q (Ω), > 0.
    voltage_v : float
        |V| (V), > 0.
    beam_current_a : float
        I₀ (A), > 0.
    beam_phase_rad : float
        φ_b (rad), |φ_b| < π/2.

    Returns
    -------
    float
    """
    _positive("r_over_q_ohm", r_over_q_ohm, " Ohm")
    _positive("voltage_v", voltage_v, " V")
    _positive("beam_current_a", beam_current_a, " A")
    c = math.cos(beam_phase_rad)
    if c <= 0:
        raise InputError("beam_phase_rad", f"must lie in (-pi/2, pi/2) for an accelerating beam, "
                         f"got {beam_phase_rad!r}")
    return float(voltage_v) / (float(r_over_q_ohm) * float(beam_current_a) * c)


def optimal_detuning_hz(params: CavityParameters, voltage_v: float, beam_current_a: float,
                        beam_phase_rad: float = 0.0) -> float:
    """The detuning that cancels the reactive beam loading: Δf = −f½ R_L I₀ sin φ_b / V.

    Parameters
    ----------
    params : CavityParameters
    voltage_v : float
        |V| (V), > 0.
    beam_current_a, beam_phase_rad : float
        I₀ (A) and φ_b (rad).

    Returns
    -------
    float
        Δf (Hz).
    """
    _positive("voltage_v", voltage_v, " V")
    return (-params.half_bandwidth_hz * params.loaded_resistance_ohm * float(beam_current_a)
            * math.sin(beam_phase_rad) / float(voltage_v))
