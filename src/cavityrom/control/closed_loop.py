"""Closed loops of a modal plant with a compensator, full-state feedback or no control.

Every loop is driven by the disturbance force d, which enters through b like the tuner force
(:func:`cavityrom.control.statespace.plant_matrices`), and has three outputs: the end
displacement y (m), the tuner force u (N) and the actuator stroke s = bᵀδ (m, the displacement
work-conjugate to u: for squeeze actuation the shortening of the cavity).

The plant may be a different (larger) ROM than the one the compensator was designed on: that is
the spillover check.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[100.0],
...                modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.5], c=[0.25])
>>> ol, fs = open_loop(rom), full_state_loop(rom, 100.0)
>>> att = attenuation_db(ol, fs, [100.0])       # ζ: 0.01 -> 0.01 + 0.0199: 20 log10(2.99)
>>> round(float(att[0]), 2)
9.51
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..rom.model import ModalROM
from .compensator import Compensator
from .lyapunov import velocity_feedback_gain
from .statespace import frequency_response, plant_matrices

__all__ = ["ClosedLoop", "open_loop", "full_state_loop", "close_loop", "attenuation_db",
           "damping_ratios"]

OUTPUTS = ("y", "u", "stroke")


def damping_ratios(poles: np.ndarray) -> np.ndarray:
    """ζ = −Re λ / |λ| of each pole (1 for a real stable pole)."""
    p = np.asarray(poles, dtype=complex)
    return -p.real / np.maximum(np.abs(p), np.finfo(float).tiny)


@dataclass
class ClosedLoop:
    """x' = A x + B d; [y, u, stroke] = C x + D d. The first ``n_plant`` states are the plant's."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    n_plant: int
    description: str = ""

    def poles(self) -> np.ndarray:
        p = np.linalg.eigvals(self.A)
        return p[np.lexsort((p.imag, p.real))]

    @property
    def spectral_abscissa(self) -> float:
        """max Re λ (1/s); < 0 means asymptotically stable, −value is the slowest decay rate."""
        return float(np.max(np.linalg.eigvals(self.A).real))

    @property
    def is_stable(self) -> bool:
        return self.spectral_abscissa < 0

    @property
    def min_damping_ratio(self) -> float:
        return float(np.min(damping_ratios(np.linalg.eigvals(self.A))))

    def frequency_response(self, frequencies_hz: Sequence[float] | np.ndarray,
                           output: str = "y") -> np.ndarray:
        """Complex response of ``output`` (y, u or stroke) per newton of disturbance."""
        i = OUTPUTS.index(output)
        return frequency_response(self.A, self.B, self.C[i:i + 1], self.D[i:i + 1], frequencies_hz)

    def to_statespace(self):
        """python-control ``StateSpace``, input ``d``, outputs ``y``, ``u``, ``stroke``."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, inputs=["d"], outputs=list(OUTPUTS))


def _stroke_row(rom: ModalROM) -> np.ndarray:
    return np.concatenate([rom.b, np.zeros(rom.n_modes)])[None, :]


def open_loop(rom: ModalROM) -> ClosedLoop:
    """The uncontrolled plant (u = 0)."""
    A, B, C, D = plant_matrices(rom)
    n = A.shape[0]
    Cout = np.vstack([C, np.zeros((1, n)), _stroke_row(rom)])
    Dout = np.array([[D[0, 0]], [0.0], [0.0]])
    return ClosedLoop(A=A, B=B, C=Cout, D=Dout, n_plant=n, description="open loop")


def full_state_loop(rom: ModalROM, gamma: float) -> ClosedLoop:
    """Lyapunov velocity feedback with the true state: u = −γ bᵀ δ'.

    Closing it on a larger ROM with that ROM's own b is *collocated velocity feedback*
    (u = −γ × stroke rate): passive, stable for every γ > 0 on any model.
    """
    A, B, C, D = plant_matrices(rom)
    F = velocity_feedback_gain(rom, gamma)
    n = A.shape[0]
    Acl = A - B @ F
    Cout = np.vstack([C - D @ F, -F, _stroke_row(rom)])
    Dout = np.array([[D[0, 0]], [0.0], [0.0]])
    return ClosedLoop(A=Acl, B=B, C=Cout, D=Dout, n_plant=n,
                      description=f"full-state velocity feedback, gamma = {gamma:.6g} N s/m")


def close_loop(plant: ModalROM, k: Compensator) -> ClosedLoop:
    """Plant + compensator u = K(s) y (positive sign convention, K includes the minus).

    u = Ck xk + Dk y, y = C x + D(u + d): with Dk D ≠ 0 the algebraic loop is solved exactly.
    """
    A, B, C, D = plant_matrices(plant)
    d = float(D[0, 0])
    dk = float(k.D[0, 0])
    e = 1.0 / (1.0 - dk * d)
    n, m = A.shape[0], k.n_states
    # u = e (Ck xk + dk C x + dk d · dist)
    Ux = e * dk * C
    Uk = e * k.C
    Ud = e * dk * d
    # y = C x + d u + d dist
    Yx = C + d * Ux
    Yk = d * Uk
    Yd = d * Ud + d
    Acl = np.block([[A + B @ Ux, B @ Uk], [k.B @ Yx, k.A + k.B @ Yk]])
    Bcl = np.vstack([B * (1 + Ud), k.B * Yd])
    Cout = np.vstack([np.hstack([Yx, Yk]), np.hstack([Ux, Uk]),
                      np.hstack([_stroke_row(plant), np.zeros((1, m))])])
    Dout = np.array([[Yd], [Ud], [0.0]])
    return ClosedLoop(A=Acl, B=Bcl, C=Cout, D=Dout, n_plant=n, description=k.description)


def attenuation_db(open_: ClosedLoop, closed: ClosedLoop,
                   frequencies_hz: Sequence[float] | np.ndarray) -> np.ndarray:
    """20 log10(|y_open| / |y_closed|) per unit disturbance at each frequency (dB; > 0 = quieter)."""
    yo = np.abs(open_.frequency_response(frequencies_hz, "y"))
    yc = np.abs(closed.frequency_response(frequencies_hz, "y"))
    return 20 * np.log10(yo / yc)
