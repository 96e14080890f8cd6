"""The observer-based controller as a state-space compensator y -> u (paper eqs. 71-77).

With the observer Δ̂' = AΔ̂ + Bu + L(y − CΔ̂ − Du) and the Lyapunov law u = −F Δ̂ = −γ bᵀ δ̂',

    Δ̂' = (A − B F − L C + L D F) Δ̂ + L y,     u = −F Δ̂,

which is eq. (74)-(76) with the paper's l = −L and, as in eq. (75), the *velocity* estimate fed
back (eq. 72 prints δ̂). The compensator is kept in state-space form; its transfer function U/Y
(eq. 77) is for display only: the polynomial form of a 2k-th order lightly damped system loses
most digits.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> from cavityrom.control.observer import place_observer, default_observer_poles
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[100.0],
...                modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.5], c=[0.25])
>>> k = observer_based_controller(rom, 100.0, place_observer(rom, default_observer_poles(rom)))
>>> k.A.shape, k.B.shape, k.C.shape
((2, 2), (2, 1), (1, 2))
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..rom.model import ModalROM
from .lyapunov import velocity_feedback_gain
from .observer import Observer
from .statespace import frequency_response, plant_matrices

__all__ = ["Compensator", "ObserverBasedController", "observer_based_controller", "with_rolloff"]


@dataclass
class Compensator:
    """A linear compensator u = K(s) y in state-space form (A, B, C, D); positive feedback sign."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    description: str = ""

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    def to_statespace(self):
        """python-control ``StateSpace`` with input ``y`` and output ``u``."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, inputs=["y"], outputs=["u"])

    def frequency_response(self, frequencies_hz) -> np.ndarray:
        """Complex U/Y (N/m) at the given frequencies."""
        return frequency_response(self.A, self.B, self.C, self.D, frequencies_hz)

    def transfer_function(self):
        """U(s)/Y(s) as a python-control ``TransferFunction`` (eq. 77) — for display only."""
        import control

        return control.ss2tf(self.to_statespace())

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def to_dict(self) -> dict:
        return {"A": self.A, "B": self.B, "C": self.C, "D": self.D, "description": self.description}


@dataclass
class ObserverBasedController(Compensator):
    """Compensator built from the Lyapunov gain F = [0, γ bᵀ] and the observer gain L."""

    gamma: float = 0.0
    #: the state feedback gain (1, 2m) and the observer gain (2m, 1)
    F: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))
    L: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))


def observer_based_controller(rom: ModalROM, gamma: float, observer: Observer,
                              use_feedthrough: bool = False) -> ObserverBasedController:
    """Eqs. (71)-(76) corrected: A_k = A − BF − LC + LDF, B_k = L, C_k = −F, D_k = 0.

    By default the observer's internal model leaves out the ROM's static correction D (the
    residual flexibility of the omitted modes): it is right below the omitted modes but not
    above them, and an observer that subtracts D u feeds its high-frequency gain straight into
    those modes - on an 11-mode rod the loop then grows at 1e3-1e6 1/s, against a stable loop
    without it. The plant keeps its D in every closed loop.
    """
    A, B, C, D = plant_matrices(rom)
    if not use_feedthrough:
        D = np.zeros_like(D)
    F = velocity_feedback_gain(rom, gamma)
    L = observer.gain
    Ak = A - B @ F - L @ C + L @ D @ F
    return ObserverBasedController(
        A=Ak, B=L.copy(), C=-F, D=np.zeros((1, 1)),
        description=f"observer-based Lyapunov controller, gamma = {gamma:.6g} N s/m, "
                    f"{observer.kind} observer",
        gamma=float(gamma), F=F, L=L.copy())


def with_rolloff(k: Compensator, cutoff_hz: float, damping_ratio: float = 0.7) -> Compensator:
    """Compensator followed by a second-order low-pass ω_c²/(s² + 2ζω_c s + ω_c²) on u."""
    wc = 2 * np.pi * cutoff_hz
    Af = np.array([[0.0, 1.0], [-wc**2, -2 * damping_ratio * wc]])
    Bf = np.array([[0.0], [wc**2]])
    Cf = np.array([[1.0, 0.0]])
    n = k.n_states
    A = np.block([[k.A, np.zeros((n, 2))], [Bf @ k.C, Af]])
    B = np.vstack([k.B, Bf @ k.D])
    C = np.hstack([np.zeros((1, n)), Cf])
    return Compensator(A=A, B=B, C=C, D=np.zeros((1, 1)),
                       description=f"{k.description}, low-pass roll-off at {cutoff_hz:.4g} Hz")
