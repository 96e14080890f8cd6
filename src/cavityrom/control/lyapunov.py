"""The Lyapunov controller: velocity feedback u = −γ bᵀ δ' (paper Theorem 1, corrected).

The paper prints u = −γ bᵀ δ (eqs. 46, 52) with V = ½δᵀMδ + ½δᵀKδ (eq. 50). Both are wrong: the
mechanical energy is

    V = ½ δ'ᵀ M δ' + ½ δᵀ K δ,

and along M δ'' + D δ' + K δ = b u,

    V' = δ'ᵀ (M δ'' + K δ) = −δ'ᵀ D δ' + (bᵀ δ') u.

Only feedback of the *velocity* makes this sign-definite: with u = −γ bᵀ δ',

    V' = −δ'ᵀ D δ' − γ (bᵀ δ')² ≤ 0   for every γ > 0,

and the closed loop M δ'' + (D + γ b bᵀ) δ' + K δ = 0 is asymptotically stable (by LaSalle even
for D = 0, if every b_i ≠ 0 and the frequencies are distinct). Displacement feedback −γ bᵀ δ only
stiffens the structure and adds no damping. The paper's own eq. (75) uses the velocity half of the
state, [0, −γ bᵀ] Δ̂, which is what is implemented here. bᵀ δ' is the rate of the actuator's own
stroke (the work-conjugate of u), so the law is a viscous damper acting at the tuner.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[100.0],
...                modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.5], c=[0.25])
>>> velocity_feedback_gain(rom, 10.0)
array([[0., 5.]])
>>> round(float(added_damping_ratio(rom, 10.0)[0]), 5)   # γ b²/(2 m ω)
0.00199
"""

from __future__ import annotations

import numpy as np

from ..config import validate_value
from ..rom.model import ModalROM

__all__ = ["check_gamma", "velocity_feedback_gain", "added_damping_ratio", "lyapunov_function",
           "lyapunov_rate", "full_state_matrix"]


def check_gamma(gamma: float, parameter: str = "control.gamma") -> float:
    """Return an explicit gain γ as float: the rule of ``control.gamma`` without its automatic 0.

    Parameters
    ----------
    gamma : float
        The gain (N s/m).
    parameter : str
        The name the user typed (``--gamma``, ``control.gamma``), named in the refusal.

    Returns
    -------
    float

    Raises
    ------
    InputError
        Not a finite number in the range of ``control.gamma`` or not > 0.
    """
    return validate_value("control.gamma", gamma, parameter, given=True)


def velocity_feedback_gain(rom: ModalROM, gamma: float) -> np.ndarray:
    """Row F (1 × 2k) with u = −F Δ = −γ bᵀ δ' (eq. 75 with the velocity half of the state)."""
    g = check_gamma(gamma)
    return np.concatenate([np.zeros(rom.n_modes), g * rom.b])[None, :]


def added_damping_ratio(rom: ModalROM, gamma: float) -> np.ndarray:
    """First-order estimate of the damping ratio each mode gains: γ b_i² / (2 m_i ω_i).

    Exact for one mode; for several modes the off-diagonal terms of γ b bᵀ couple them, so the
    true closed-loop damping comes from the eigenvalues (:func:`full_state_matrix`).
    """
    g = check_gamma(gamma)
    return g * rom.b**2 / (2 * rom.modal_mass_kg * rom.omega)


def full_state_matrix(rom: ModalROM, gamma: float) -> np.ndarray:
    """Closed-loop A − B F of the full-state Lyapunov feedback."""
    A, B, _, _ = rom.state_matrices()
    return A - B @ velocity_feedback_gain(rom, gamma)


def lyapunov_function(rom: ModalROM, states: np.ndarray) -> np.ndarray:
    """V = ½ δ'ᵀ M δ' + ½ δᵀ K δ (the mechanical energy, J) for states of shape (2k,) or (2k, N)."""
    x = np.asarray(states, dtype=float)
    k = rom.n_modes
    d, v = x[:k], x[k:]
    m = rom.modal_mass_kg.reshape((k,) + (1,) * (x.ndim - 1))
    kk = rom.modal_stiffness_n_per_m.reshape(m.shape)
    return 0.5 * (m * v**2).sum(axis=0) + 0.5 * (kk * d**2).sum(axis=0)


def lyapunov_rate(rom: ModalROM, states: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """V' = −δ'ᵀ D δ' + (bᵀ δ') u (W); with u = −γ bᵀ δ' this is −δ'ᵀDδ' − γ(bᵀδ')²."""
    x = np.asarray(states, dtype=float)
    k = rom.n_modes
    v = x[k:]
    dd = rom.modal_damping_n_s_per_m.reshape((k,) + (1,) * (x.ndim - 1))
    bv = (rom.b.reshape(dd.shape) * v).sum(axis=0)
    return -(dd * v**2).sum(axis=0) + bv * np.asarray(u)
