"""Control judged in Hz: the π-mode detuning of the open and the closed loop (issue 13).

A ROM with the detuning row (``c_detuning_hz_per_unit``, from the detuning stage) gives the
detuning of any loop around it: with the plant state δ (the loop's first states), the tuner force
u and the disturbance d (entering like the tuner force),

    Δf = c_det δ + d_det (u + d)           (Hz),

d_det the static correction of the omitted modes. Per measured microphonic line of amplitude F
the steady-state detuning has peak |H_Δf(jω)| F and rms peak/√2; the simulated multi-line
signal gives the total rms and peak. They are set against the half-bandwidth f/(2 Q_L) of the
loaded cavity, with the **assumed** Q_L of ``rf.loaded_q`` (recorded by the ROM's source).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .closed_loop import OUTPUTS, ClosedLoop
from .statespace import frequency_response

__all__ = ["detuning_row", "detuning_response", "detuning_signal", "detuning_summary"]


def detuning_row(loop: ClosedLoop, rom) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) of the detuning output of ``loop`` (Hz per state, Hz per N of disturbance)."""
    n, k = loop.A.shape[0], rom.n_modes
    iu = OUTPUTS.index("u")
    C = np.zeros((1, n))
    C[0, :k] = rom.c_detuning_hz_per_unit
    d = rom.detuning_feedthrough_hz_per_n
    C = C + d * loop.C[iu:iu + 1]
    D = np.array([[d * (loop.D[iu, 0] + 1.0)]])
    return C, D


def detuning_response(loop: ClosedLoop, rom, frequencies_hz) -> np.ndarray:
    """Complex Δf/d (Hz/N) of ``loop`` at the given frequencies."""
    C, D = detuning_row(loop, rom)
    return frequency_response(loop.A, loop.B, C, D, frequencies_hz)


def detuning_signal(loop: ClosedLoop, rom, response) -> np.ndarray:
    """Δf(t) (Hz) of a simulated :class:`~cavityrom.control.simulation.Response` of ``loop``."""
    C, D = detuning_row(loop, rom)
    return (C @ np.asarray(response.states)).ravel() + D[0, 0] * np.asarray(response.d)


def detuning_summary(rom, open_loop: ClosedLoop, closed_loop: ClosedLoop, lines_hz, amplitude_n: float,
                     responses: dict | None = None) -> dict[str, Any] | None:
    """Detuning open and closed loop at each measured line, against the half-bandwidth.

    Returns None for a ROM without the detuning row. ``responses`` (``{"open": Response,
    "closed": Response}``) adds the simulated total rms and peak.
    """
    if not getattr(rom, "has_detuning", False):
        return None
    info = rom.source.get("detuning", {})
    hbw = info.get("half_bandwidth_hz")
    lines_hz = np.asarray(lines_hz, dtype=float)
    rows = []
    for name, loop in (("open", open_loop), ("closed", closed_loop)):
        peak = np.abs(detuning_response(loop, rom, lines_hz)) * amplitude_n
        rows.append((name, peak))
    per_line = [{"frequency_hz": float(f), "open_peak_hz": float(po), "open_rms_hz": float(po / np.sqrt(2)),
                 "closed_peak_hz": float(pc), "closed_rms_hz": float(pc / np.sqrt(2)),
                 "open_over_half_bandwidth": None if not hbw else float(po / hbw),
                 "closed_over_half_bandwidth": None if not hbw else float(pc / hbw)}
                for f, po, pc in zip(lines_hz, rows[0][1], rows[1][1])]
    out: dict[str, Any] = {
        "pi_mode_frequency_hz": info.get("pi_mode_frequency_hz"),
        "loaded_q": info.get("loaded_q"), "half_bandwidth_hz": hbw,
        "assumption": "loaded Q from rf.loaded_q (an assumption, not a computed coupler Q); "
                      "half-bandwidth f/(2 Q_L)",
        "amplitude_n_each": float(amplitude_n), "lines": per_line,
        "lines_rms_total_hz": {k: float(np.sqrt(np.sum((p / np.sqrt(2)) ** 2))) for k, p in rows},
    }
    if responses:
        sig = {k: detuning_signal(open_loop if k == "open" else closed_loop, rom, r)
               for k, r in responses.items() if k in ("open", "closed")}
        out["simulated"] = {k: {"rms_hz": float(np.sqrt(np.mean(s**2))), "peak_hz": float(np.max(np.abs(s)))}
                            for k, s in sig.items()}
    return out
