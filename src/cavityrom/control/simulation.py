"""Time simulation of the loops, steady-state amplitudes and the actuator demand.

Simulation is python-control's ``forced_response`` algorithm, compiled
(:func:`cavityrom.lti.forced_response`: exact discretisation of the linear system for an input
that is linear between samples), so lightly damped modes above the sample rate are
integrated exactly; the sample rate only has to resolve the disturbance and the kept modes.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0, 1, 2001)
>>> round(steady_state_amplitude(t, 3 * np.sin(2 * np.pi * 50 * t + 0.3), 50.0), 9)
3.0
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from .closed_loop import ClosedLoop

__all__ = ["SAMPLES_PER_PERIOD", "MAX_SAMPLES", "time_grid", "auto_duration", "max_duration_s",
           "simulate", "Response", "steady_state_amplitude",
           "simulated_attenuation_db", "ActuatorDemand", "actuator_demand"]

logger = logging.getLogger(__name__)

SAMPLES_PER_PERIOD = 20
MAX_SAMPLES = 400_000


def max_duration_s(highest_hz: float, samples_per_period: int = SAMPLES_PER_PERIOD) -> float:
    """Longest simulation whose grid of at most :data:`MAX_SAMPLES` points still gives
    ``samples_per_period`` samples per period of ``highest_hz``: ``MAX_SAMPLES / (f s)``.

    The bound of ``control.duration_s`` (60 s) lies below this for the top measured line
    (300.088 Hz: 66.6 s): a longer run would alias the disturbance (a 10^6 s run had 2.5 s steps
    against 20-300 Hz lines) and write a response.csv of ~100 MB. Modes above the lines are
    integrated exactly by the discretisation whatever the step.

    Examples
    --------
    >>> round(max_duration_s(300.088), 1)
    66.6
    """
    return MAX_SAMPLES / (float(highest_hz) * samples_per_period)


def auto_duration(decay_rate: float, lowest_hz: float, time_constants: float = 8.0,
                  periods: float = 10.0, cap_s: float = 60.0) -> float:
    """Long enough for ``time_constants`` of the slowest transient and ``periods`` of the lowest line."""
    t = periods / lowest_hz
    if decay_rate > 0:
        t = max(t, time_constants / decay_rate)
    return float(min(t, cap_s))


def time_grid(duration_s: float, highest_hz: float,
              samples_per_period: int = SAMPLES_PER_PERIOD) -> np.ndarray:
    """Uniform grid from 0 to ``duration_s`` resolving ``highest_hz`` (at most MAX_SAMPLES points)."""
    n = int(np.ceil(duration_s * highest_hz * samples_per_period)) + 1
    if n > MAX_SAMPLES:
        logger.warning("time grid capped at %d samples: %.3g s at %.4g Hz would need %d", MAX_SAMPLES,
                       duration_s, highest_hz, n)
    n = int(min(max(n, 16), MAX_SAMPLES))
    return np.linspace(0.0, duration_s, n)


@dataclass
class Response:
    """Outputs of one simulation: end displacement y (m), tuner force u (N), stroke (m), states."""

    t: np.ndarray
    d: np.ndarray
    y: np.ndarray
    u: np.ndarray
    stroke: np.ndarray
    states: np.ndarray


def simulate(loop: ClosedLoop, t: np.ndarray, d: np.ndarray | None = None,
             x0: np.ndarray | None = None) -> Response:
    """The loop's response to the disturbance ``d(t)`` from state ``x0``: python-control's
    ``forced_response`` algorithm, compiled (:func:`cavityrom.lti.forced_response`)."""
    from ..lti import forced_response

    n = loop.A.shape[0]
    d = np.zeros_like(t) if d is None else np.asarray(d, dtype=float)
    x0 = np.zeros(n) if x0 is None else np.concatenate([np.asarray(x0, float),
                                                        np.zeros(n - np.size(x0))])
    states, out = forced_response(loop.A, loop.B, loop.C, loop.D, t, d, x0)
    return Response(t=t, d=d, y=out[0], u=out[1], stroke=out[2], states=states)


def steady_state_amplitude(t: np.ndarray, signal: np.ndarray, frequency_hz: float,
                           periods: float = 10.0) -> float:
    """Amplitude of the ``frequency_hz`` component over the last ``periods`` periods (least squares)."""
    sel = t >= t[-1] - periods / frequency_hz
    w = 2 * np.pi * frequency_hz
    tt = t[sel]
    G = np.column_stack([np.sin(w * tt), np.cos(w * tt), np.ones_like(tt)])
    coef, *_ = np.linalg.lstsq(G, signal[sel], rcond=None)
    return float(np.hypot(coef[0], coef[1]))


def simulated_attenuation_db(open_: ClosedLoop, closed: ClosedLoop, frequency_hz: float,
                             time_constants: float = 12.0, samples_per_period: int = 40) -> float:
    """Attenuation at one frequency from two time simulations (sine from rest to steady state).

    Each loop is run for ``time_constants`` of its own slowest pole, so the transient has decayed
    to e^(-12) ≈ 6e-6 of its start, and the amplitude is fitted over the last ten periods. An
    undamped open loop never reaches a steady state at its resonance: ``inf``.
    """
    if not open_.is_stable:
        return float("inf")        # undamped open loop: its resonance amplitude grows without bound
    amps = []
    for loop in (open_, closed):
        rate = -loop.spectral_abscissa
        T = max(time_constants / rate, 20 / frequency_hz)
        t = time_grid(T, frequency_hz, samples_per_period)
        r = simulate(loop, t, np.sin(2 * np.pi * frequency_hz * t))
        amps.append(steady_state_amplitude(t, r.y, frequency_hz))
    return float(20 * np.log10(amps[0] / amps[1]))


@dataclass
class ActuatorDemand:
    """What the tuner must deliver in a simulation (peak and rms over the whole run)."""

    force_peak_n: float
    force_rms_n: float
    stroke_peak_m: float
    stroke_rate_peak_m_per_s: float
    power_peak_w: float

    def to_dict(self) -> dict:
        return dict(vars(self))


def actuator_demand(r: Response) -> ActuatorDemand:
    """Peak/rms tuner force, peak stroke bᵀδ, stroke rate and mechanical power |u ṡ|."""
    rate = np.gradient(r.stroke, r.t)
    return ActuatorDemand(
        force_peak_n=float(np.max(np.abs(r.u))),
        force_rms_n=float(np.sqrt(np.mean(r.u**2))),
        stroke_peak_m=float(np.max(np.abs(r.stroke))),
        stroke_rate_peak_m_per_s=float(np.max(np.abs(rate))),
        power_peak_w=float(np.max(np.abs(r.u * rate))),
    )
