"""Piezo feedforward against the pulsed Lorentz detuning: a half-sine tuner-force pulse, its
start and width chosen on a grid and its amplitude by least squares, so that the detuning it
causes cancels the Lorentz detuning over the flat top.

The mechanical plant is linear, so the detuning of the pulse is its amplitude times the response
h(t) of a unit pulse (tuner force → detuning row of the ROM); for each (start, width) the best
amplitude is A = −⟨h, Δf⟩ / ⟨h, h⟩ over the flat top, and the pair with the smallest remaining
rms detuning wins (ties: the earliest start, then the shortest width). The fit uses the flat-top
detuning of the pulse simulated without feedforward (with the RF feedback closed the field,
hence the Lorentz force, is nearly the same with it); the stage then simulates the pulse with the
fitted feedforward and reports what is left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..errors import InputError

__all__ = ["PiezoPulse", "half_sine_pulse", "fit_piezo_feedforward", "tuner_detuning_response"]


@dataclass(frozen=True)
class PiezoPulse:
    """A half-sine tuner-force pulse: ``amplitude_n`` sin(π (t − start)/width) on [start, start + width]."""

    start_s: float
    width_s: float
    amplitude_n: float
    residual_rms_hz: float = float("nan")
    uncorrected_rms_hz: float = float("nan")

    def force_n(self, t: np.ndarray) -> np.ndarray:
        """The pulse on the times ``t`` (s), N."""
        return self.amplitude_n * half_sine_pulse(t, self.start_s, self.width_s)

    def to_dict(self) -> dict:
        return {"shape": "half-sine", "start_ms": self.start_s * 1e3, "width_ms": self.width_s * 1e3,
                "amplitude_n": self.amplitude_n, "flattop_detuning_rms_hz_fit": self.residual_rms_hz,
                "flattop_detuning_rms_hz_without": self.uncorrected_rms_hz}


def half_sine_pulse(t: np.ndarray, start_s: float, width_s: float) -> np.ndarray:
    """sin(π (t − start)/width) on [start, start + width], 0 elsewhere."""
    t = np.asarray(t, dtype=float)
    x = (t - start_s) / width_s
    return np.where((x >= 0) & (x <= 1), np.sin(np.pi * np.clip(x, 0, 1)), 0.0)


def tuner_detuning_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                            t: np.ndarray, force_n: np.ndarray) -> np.ndarray:
    """Detuning (Hz) of the plant's tuner input alone: input column 0, output row 1 (the ROM's
    ``io_matrices`` layout), exact for a piecewise-linear force (``scipy.signal.lsim``)."""
    if A.shape[0] == 0:
        return D[1, 0] * np.asarray(force_n, dtype=float)
    _, y, _ = scipy.signal.lsim((A, B[:, :1], C[1:2], D[1:2, :1]), force_n, t)
    return np.asarray(y, dtype=float).ravel()


def fit_piezo_feedforward(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                          t: np.ndarray, detuning_hz: np.ndarray, flattop: np.ndarray,
                          starts_s: np.ndarray, widths_s: np.ndarray) -> PiezoPulse:
    """The half-sine pulse that best cancels ``detuning_hz`` where ``flattop`` is True.

    Parameters
    ----------
    A, B, C, D : arrays
        The mechanical plant (:meth:`cavityrom.rom.model.ModalROM.io_matrices`).
    t : (n,) array
        Uniform times (s) from 0, the grid of the fit.
    detuning_hz : (n,) array
        The detuning to cancel (the Lorentz detuning of the pulse without feedforward, minus
        its mean over the flat top when a static offset is left to the predetuning).
    flattop : (n,) bool array
        The samples that count.
    starts_s, widths_s : arrays
        The grid of pulse starts and widths (s); a start is rounded to the grid of ``t``.

    Returns
    -------
    PiezoPulse
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(flattop, dtype=bool)
    if not w.any():
        raise InputError("llrf.flattop_ms", "the flat top holds no sample of the fit's grid")
    target = np.asarray(detuning_hz, dtype=float)[w]
    before = float(np.sqrt(np.mean(target**2)))
    dt = float(t[1] - t[0])
    best = None
    for width in np.sort(np.asarray(widths_s, dtype=float)):
        # LTI from rest: a later start is the same response shifted by whole samples
        h0 = tuner_detuning_response(A, B, C, D, t, half_sine_pulse(t, 0.0, width))
        for start in np.sort(np.asarray(starts_s, dtype=float)):
            k = int(round(start / dt))
            h = np.concatenate([np.zeros(k), h0[:t.size - k]])[w]
            hh = float(h @ h)
            if hh <= 0:
                continue
            amp = -float(h @ target) / hh
            rms = float(np.sqrt(np.mean((target + amp * h) ** 2)))
            if best is None or rms < best[0] * (1 - 1e-9):
                best = (rms, k * dt, width, amp)
    if best is None:
        raise InputError("piezo feedforward", "no pulse of the grid moves the flat-top detuning")
    rms, start, width, amp = best
    return PiezoPulse(start_s=float(start), width_s=float(width), amplitude_n=float(amp),
                      residual_rms_hz=rms, uncorrected_rms_hz=before)
