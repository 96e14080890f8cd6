"""Linear analysis of the sampled RF loop: sensitivity, margins, default PI gains.

The loop of :func:`cavityrom.llrf.timestep.simulate`, linearised on resonance::

    G(z) = 2 (1 − p)/(z − p),  p = e^{−ω½ T}      cavity, V_fwd held over T (ZOH)
    C(z) = K_p + K_i T z/(z − 1)                    PI on the error (the sum includes e_k)
    L(z) = C(z) G(z) z^{−d},   S = 1/(1 + L)        d samples of loop delay

A small detuning line ``A sin(2π f_m t)`` enters as a phase disturbance at the cavity input; open
loop the cavity's phase answers with ``(A/f½) ω½/|jω_m + ω½|`` rad, closed loop with |S| times that.

Examples
--------
>>> from cavityrom.llrf.cavity import CavityParameters
>>> p = CavityParameters(1.3e9, 1036.0, 1e6, 1.038)
>>> d = default_gains(p, 1e-6, 1)
>>> round(d.phase_margin_deg, 1), d.gain_margin_db > 6
(60.0, True)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from .cavity import CavityParameters

__all__ = ["LoopDesign", "loop_transfer", "sensitivity", "open_loop_phase_response_rad",
           "predicted_phase_error_deg", "margins", "default_gains"]

log = logging.getLogger(__name__)


def _check(params: CavityParameters, sample_time_s: float, delay_samples: int) -> tuple[float, int]:
    t_s = float(sample_time_s)
    if not (math.isfinite(t_s) and t_s > 0):
        raise InputError("sample_time_s", f"must be > 0 s, got {sample_time_s!r}")
    d = int(delay_samples)
    if d < 0 or d != delay_samples:
        raise InputError("delay_samples", f"must be an integer >= 0, got {delay_samples!r}")
    return t_s, d


def loop_transfer(params: CavityParameters, kp: float, ki_per_s: float, sample_time_s: float,
                  delay_samples: int, frequencies_hz) -> np.ndarray:
    """The open-loop transfer L(e^{jωT}) of the sampled loop.

    Parameters
    ----------
    params : CavityParameters
    kp : float
        Proportional gain.
    ki_per_s : float
        Integral gain (1/s).
    sample_time_s : float
        T (s).
    delay_samples : int
        d.
    frequencies_hz : array_like
        Frequencies (Hz), 0 < f < 1/(2T).

    Returns
    -------
    numpy.ndarray, complex
    """
    t_s, d = _check(params, sample_time_s, delay_samples)
    f = np.asarray(frequencies_hz, dtype=float)
    z = np.exp(1j * 2 * math.pi * f * t_s)
    p = math.exp(-params.omega_half * t_s)
    g = 2.0 * (1.0 - p) / (z - p)
    c = kp + ki_per_s * t_s * z / (z - 1.0)
    return c * g * z ** (-d)


def sensitivity(params: CavityParameters, kp: float, ki_per_s: float, sample_time_s: float,
                delay_samples: int, frequencies_hz) -> np.ndarray:
    """S(e^{jωT}) = 1/(1 + L): the closed-loop share of an input disturbance's open-loop effect.

    Parameters
    ----------
    params : CavityParameters
    kp, ki_per_s : float
        PI gains (dimensionless, 1/s).
    sample_time_s : float
        T (s).
    delay_samples : int
        d.
    frequencies_hz : array_like
        Frequencies (Hz).

    Returns
    -------
    numpy.ndarray, complex
    """
    return 1.0 / (1.0 + loop_transfer(params, kp, ki_per_s, sample_time_s, delay_samples,
                                      frequencies_hz))


def open_loop_phase_response_rad(params: CavityParameters, amplitude_hz: float, frequency_hz):
    """Phase amplitude (rad) of the open-loop cavity for a detuning line A sin(2π f_m t).

    Parameters
    ----------
    params : CavityParameters
    amplitude_hz : float
        A (Hz).
    frequency_hz : float or array_like
        f_m (Hz).

    Returns
    -------
    float or numpy.ndarray
        ``(A/f½) ω½ / |jω_m + ω½|``.
    """
    wm = 2 * math.pi * np.asarray(frequency_hz, dtype=float)
    wh = params.omega_half
    return amplitude_hz / params.half_bandwidth_hz * wh / np.abs(1j * wm + wh)


def predicted_phase_error_deg(params: CavityParameters, kp: float, ki_per_s: float,
                              sample_time_s: float, delay_samples: int, amplitude_hz: float,
                              frequency_hz):
    """Closed-loop phase error amplitude (deg) for a detuning line: |S| times the open-loop one.

    Parameters
    ----------
    params : CavityParameters
    kp, ki_per_s : float
    sample_time_s : float
    delay_samples : int
    amplitude_hz : float
        A (Hz).
    frequency_hz : float or array_like
        f_m (Hz).

    Returns
    -------
    float or numpy.ndarray
    """
    s = np.abs(sensitivity(params, kp, ki_per_s, sample_time_s, delay_samples, frequency_hz))
    return np.degrees(s * open_loop_phase_response_rad(params, amplitude_hz, frequency_hz))


@dataclass(frozen=True)
class LoopDesign:
    """PI gains and the margins of the sampled loop.

    Attributes
    ----------
    kp, ki_per_s : float
    sample_time_s : float
    delay_samples : int
    gain_margin_db : float
        −20 log10 |L| where ∠L = −180° (inf if never).
    phase_margin_deg : float
        180° + ∠L where |L| = 1.
    crossover_hz, phase_crossover_hz : float
        Gain and phase crossover frequencies (Hz).
    peak_sensitivity : float
        max |S| (Nyquist frequency included).
    """

    kp: float
    ki_per_s: float
    sample_time_s: float
    delay_samples: int
    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    phase_crossover_hz: float
    peak_sensitivity: float


def margins(params: CavityParameters, kp: float, ki_per_s: float, sample_time_s: float,
            delay_samples: int) -> LoopDesign:
    """Gain and phase margins of the sampled loop, from L on a dense grid refined by root finding.

    Parameters
    ----------
    params : CavityParameters
    kp, ki_per_s : float
    sample_time_s : float
    delay_samples : int

    Returns
    -------
    LoopDesign
    """
    t_s, d = _check(params, sample_time_s, delay_samples)
    nyq = 0.5 / t_s
    f = np.geomspace(params.half_bandwidth_hz * 1e-3, nyq * (1 - 1e-9), 20000)
    lf = loop_transfer(params, kp, ki_per_s, t_s, d, f)
    mag = np.abs(lf)
    ph = np.unwrap(np.angle(lf))

    def phase_at(x):
        # continuous phase, anchored to the grid's unwrapped phase
        i = min(np.searchsorted(f, x), f.size - 1)
        a = np.angle(loop_transfer(params, kp, ki_per_s, t_s, d, x))
        return a + 2 * math.pi * round((ph[i] - a) / (2 * math.pi))

    pm, fc = math.nan, math.nan
    i = np.nonzero((mag[:-1] >= 1) & (mag[1:] < 1))[0]
    if i.size:
        fc = brentq(lambda x: abs(loop_transfer(params, kp, ki_per_s, t_s, d, x)) - 1.0,
                    f[i[0]], f[i[0] + 1], xtol=1e-12 * f[i[0]])
        pm = math.degrees(math.pi + phase_at(fc))
    gm, f180 = math.inf, math.nan
    j = np.nonzero((ph[:-1] > -math.pi) & (ph[1:] <= -math.pi))[0]
    if j.size:
        f180 = brentq(lambda x: phase_at(x) + math.pi, f[j[0]], f[j[0] + 1], xtol=1e-12 * f[j[0]])
        gm = -20 * math.log10(abs(loop_transfer(params, kp, ki_per_s, t_s, d, f180)))
    peak = float(np.max(1.0 / np.abs(1.0 + lf)))
    return LoopDesign(float(kp), float(ki_per_s), t_s, d, float(gm), float(pm), float(fc),
                      float(f180), peak)


def default_gains(params: CavityParameters, sample_time_s: float, delay_samples: int,
                  target_phase_margin_deg: float = 60.0) -> LoopDesign:
    """A robust PI: the integral zero on the cavity pole (K_i = ω½ K_p), K_p for a phase margin.

    With the zero on the pole the loop is an integrator with delay, ``L ≈ 2ω½K_p e^{−sτ}/s``,
    ``τ = (d + ½) T``; K_p is solved for the target phase margin (60° gives about 9.5 dB of gain
    margin and a crossover near 1/(12 τ) Hz).

    Parameters
    ----------
    params : CavityParameters
    sample_time_s : float
        T (s).
    delay_samples : int
        d.
    target_phase_margin_deg : float
        In (10, 85) degrees.

    Returns
    -------
    LoopDesign
    """
    t_s, d = _check(params, sample_time_s, delay_samples)
    if not 10.0 < target_phase_margin_deg < 85.0:
        raise InputError("target_phase_margin_deg", f"must lie in (10, 85), got {target_phase_margin_deg!r}")
    wh = params.omega_half
    tau = (d + 0.5) * t_s
    kp0 = (math.pi / 2 - math.radians(target_phase_margin_deg)) / tau / (2 * wh)

    def pm_minus_target(log_kp):
        m = margins(params, math.exp(log_kp), wh * math.exp(log_kp), t_s, d)
        return m.phase_margin_deg - target_phase_margin_deg

    lo, hi = math.log(kp0) - 1.0, math.log(kp0) + 1.0
    while pm_minus_target(lo) < 0:
        lo -= 1.0
    while pm_minus_target(hi) > 0:
        hi += 1.0
    kp = math.exp(brentq(pm_minus_target, lo, hi, xtol=1e-10))
    design = margins(params, kp, wh * kp, t_s, d)
    log.info("default RF gains: kp %.4g, ki %.4g /s, GM %.2f dB, PM %.2f deg, crossover %.4g Hz",
             design.kp, design.ki_per_s, design.gain_margin_db, design.phase_margin_deg,
             design.crossover_hz)
    return design
