"""The microphonic disturbance: the lines measured on the TRIUMF nine-cell cavity.

Frequencies from the paper, Section 5 and Figure 4 ("Modelling and Control of Longitudinal
Vibrations in a Radio Frequency Cavity": 20.332, 40.698, 46.077, 60.012, 124.664, 137.843 and
300.088 Hz), as transcribed in :data:`cavityrom.paper.MEASURED_LINES_HZ`. The paper
gives no amplitudes; each line gets the same force amplitude (``control.disturbance_force_n``).

The disturbance acts through the end flanges (beam-pipe supports, helium-vessel bellows) as axial
forces at the ends with the tuner's spatial distribution, so its modal force is b d(t), like
b u(t). Phases are spread deterministically (golden-angle sequence) so that the lines do not all
peak at t = 0 and a rerun gives identical files.

Examples
--------
>>> import numpy as np
>>> d = microphonic_force(np.array([0.0]), 1.0)
>>> round(float(d[0]), 6) == round(float(np.sin(LINE_PHASES_RAD).sum()), 6)
True
"""

from __future__ import annotations

import numpy as np

from ..paper import MEASURED_LINES_HZ as _LINES

__all__ = ["MEASURED_LINES_HZ", "LINE_PHASES_RAD", "microphonic_force", "sine_force",
           "golden_angle_phases"]

#: Measured microphonic lines, Hz (paper Section 5, Figure 4).
MEASURED_LINES_HZ: np.ndarray = np.asarray(_LINES, dtype=float)
def golden_angle_phases(count: int) -> np.ndarray:
    """j · 2π(1 − 1/φ) mod 2π for j = 0 ... count − 1 (rad): deterministic, well spread phases."""
    return (np.arange(count) * 2 * np.pi * (1 - 2 / (1 + np.sqrt(5)))) % (2 * np.pi)


#: Phase of each line: golden-angle sequence j * 2 pi (1 - 1/phi), rad.
LINE_PHASES_RAD: np.ndarray = golden_angle_phases(MEASURED_LINES_HZ.size)


def microphonic_force(t: np.ndarray, amplitude_n: float,
                      lines_hz: np.ndarray | None = None,
                      phases_rad: np.ndarray | None = None) -> np.ndarray:
    """d(t) = A Σ_j sin(2π f_j t + φ_j) in N, by default over the measured lines."""
    f = MEASURED_LINES_HZ if lines_hz is None else np.asarray(lines_hz, dtype=float)
    ph = (LINE_PHASES_RAD if lines_hz is None else np.zeros(f.size)) if phases_rad is None \
        else np.asarray(phases_rad, dtype=float)
    t = np.asarray(t, dtype=float)
    return amplitude_n * np.sin(2 * np.pi * f[:, None] * t[None, :] + ph[:, None]).sum(axis=0)


def sine_force(t: np.ndarray, frequency_hz: float, amplitude_n: float = 1.0) -> np.ndarray:
    """A single line A sin(2π f t), N."""
    return amplitude_n * np.sin(2 * np.pi * frequency_hz * np.asarray(t, dtype=float))
