"""The mechanical plant seen by the LLRF: a continuous LTI system and its sampled form.

Inputs ``u = [tuner_force_n, eacc2_mv2_per_m2, helium_pressure_mbar]``, outputs
``y = [end_displacement_m, detuning_hz]``::

    dx/dt = A x + B u,    y = C x + D u

Microphonic forces add to the tuner-force input. A plant may have no states (a purely static
detuning: ``D`` only). :func:`discretize` samples it once for the time-domain simulation: the
state is changed to real modal block form (2×2 blocks ``[[σ, ω], [−ω, σ]]`` per complex pair), so
that the state transition is tridiagonal; the force and pressure inputs are held over the sample
(zero-order hold, exact), the Lorentz input Eacc² over a sample is the parabola through its
value and slope at the start of the sample and its value at the end (exact for a quadratic
Eacc²; the slope is one-sided, so a kink at a sample instant -- a drive step -- costs nothing).

Examples
--------
>>> p = plant_from_modes([200.0], 0.01, 1.0, b=[[0.0, -(2 * 3.141592653589793 * 200) ** 2, 0.0]],
...                      c_y=[0.0], c_det=[1.0])
>>> round(p.static_lorentz_hz_per_mv2, 9)
-1.0
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import InputError

__all__ = [
    "INPUTS",
    "OUTPUTS",
    "MechanicalPlant",
    "DiscreteMechanics",
    "plant_from_modes",
    "static_plant",
    "discretize",
    "steady_state",
]

log = logging.getLogger(__name__)

INPUTS = ("tuner_force_n", "eacc2_mv2_per_m2", "helium_pressure_mbar")
OUTPUTS = ("end_displacement_m", "detuning_hz")


@dataclass(frozen=True)
class MechanicalPlant:
    """A continuous LTI mechanical plant (inputs :data:`INPUTS`, outputs :data:`OUTPUTS`).

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n, 3)
    c : array_like, shape (2, n)
    d : array_like, shape (2, 3)
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    def __post_init__(self):
        a = np.atleast_2d(np.asarray(self.a, dtype=float)) if np.size(self.a) else np.zeros((0, 0))
        n = a.shape[0]
        b = np.asarray(self.b, dtype=float).reshape(n, 3) if n else np.zeros((0, 3))
        c = np.asarray(self.c, dtype=float).reshape(2, n) if n else np.zeros((2, 0))
        d = np.asarray(self.d, dtype=float)
        if a.shape != (n, n):
            raise InputError("plant.a", f"must be square, got shape {a.shape}")
        if d.shape != (2, 3):
            raise InputError("plant.d", f"must have shape (2, 3), got {d.shape}")
        for name, m in (("plant.a", a), ("plant.b", b), ("plant.c", c), ("plant.d", d)):
            if not np.all(np.isfinite(m)):
                raise InputError(name, "must be finite")
        for name, m in (("a", a), ("b", b), ("c", c), ("d", d)):
            object.__setattr__(self, name, m)

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return self.a.shape[0]

    def dc_gain(self) -> np.ndarray:
        """Static gain C(−A)⁻¹B + D, shape (2, 3) (A must be invertible when n > 0)."""
        if self.n_states == 0:
            return self.d.copy()
        return self.c @ np.linalg.solve(-self.a, self.b) + self.d

    @property
    def static_lorentz_hz_per_mv2(self) -> float:
        """Static Lorentz coefficient K_L (Hz/(MV/m)²): the detuning row of the DC gain, input 1."""
        return float(self.dc_gain()[1, 1])


def plant_from_modes(frequencies_hz, damping_ratio, modal_mass, b, c_y, c_det, d=None) -> MechanicalPlant:
    """A diagonal modal plant, state ``[δ₁, δ₁', δ₂, δ₂', ...]`` (one 2×2 block per mode).

    Mode j: ``m_j (δ'' + 2ζ_j ω_j δ' + ω_j² δ) = b_j · u``; outputs ``y = c_y·δ + D u`` and
    ``Δf = c_det·δ + D u``. The static Lorentz coefficient of mode j is
    ``c_det,j b_j,1 / (m_j ω_j²)``.

    Parameters
    ----------
    frequencies_hz : array_like, shape (k,)
        Mode frequencies (Hz), > 0 (k may be 0).
    damping_ratio : float or array_like, shape (k,)
        ζ_j, ≥ 0.
    modal_mass : float or array_like, shape (k,)
        m_j (kg, or 1 for mass-normalised modes), > 0.
    b : array_like, shape (k, 3)
        Modal participation of the three inputs.
    c_y : array_like, shape (k,)
        End displacement per modal coordinate (m).
    c_det : array_like, shape (k,)
        Detuning per modal coordinate (Hz).
    d : array_like, shape (2, 3), optional
        Feedthrough (static residual of the truncated modes); zero by default.

    Returns
    -------
    MechanicalPlant
    """
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    k = f.size
    if np.any(f <= 0) or not np.all(np.isfinite(f)):
        raise InputError("frequencies_hz", f"must be finite and > 0 Hz, got {f}")
    zeta = np.broadcast_to(np.asarray(damping_ratio, dtype=float), (k,))
    if np.any(zeta < 0):
        raise InputError("damping_ratio", f"must be >= 0, got {zeta}")
    m = np.broadcast_to(np.asarray(modal_mass, dtype=float), (k,))
    if np.any(m <= 0):
        raise InputError("modal_mass", f"must be > 0, got {m}")
    bb = np.asarray(b, dtype=float).reshape(k, 3)
    cy = np.asarray(c_y, dtype=float).reshape(k)
    cd = np.asarray(c_det, dtype=float).reshape(k)
    dd = np.zeros((2, 3)) if d is None else np.asarray(d, dtype=float)
    w = 2 * math.pi * f
    a = np.zeros((2 * k, 2 * k))
    bm = np.zeros((2 * k, 3))
    c = np.zeros((2, 2 * k))
    for j in range(k):
        a[2 * j, 2 * j + 1] = 1.0
        a[2 * j + 1, 2 * j] = -w[j] ** 2
        a[2 * j + 1, 2 * j + 1] = -2 * zeta[j] * w[j]
        bm[2 * j + 1] = bb[j] / m[j]
        c[0, 2 * j] = cy[j]
        c[1, 2 * j] = cd[j]
    return MechanicalPlant(a, bm, c, dd)


def static_plant(lorentz_hz_per_mv2: float = 0.0) -> MechanicalPlant:
    """A plant without states: detuning = K_L·Eacc² (instantaneous Lorentz detuning).

    Parameters
    ----------
    lorentz_hz_per_mv2 : float
        K_L (Hz/(MV/m)²).

    Returns
    -------
    MechanicalPlant
    """
    d = np.zeros((2, 3))
    d[1, 1] = float(lorentz_hz_per_mv2)
    return MechanicalPlant(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)), d)


def steady_state(plant: MechanicalPlant, u) -> np.ndarray:
    """The equilibrium state x = −A⁻¹ B u of a constant input.

    Parameters
    ----------
    plant : MechanicalPlant
    u : array_like, shape (3,)
        [tuner force (N), Eacc² ((MV/m)²), helium pressure (mbar)].

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    u = np.asarray(u, dtype=float).reshape(3)
    if plant.n_states == 0:
        return np.zeros(0)
    return np.linalg.solve(-plant.a, plant.b @ u)


@dataclass(frozen=True)
class DiscreteMechanics:
    """The plant sampled at T, in a state basis ``z = T⁻¹ x`` (real modal block form if possible).

    ``z_{k+1} = Φ z_k + Γ[:, 0] F_k + Γ[:, 2] p_k + h0 E²_k + hd (dE²/dt)_k+ + hp E²_{k+1}``
    (ZOH force and pressure, parabolic hold of Eacc²); ``y_k = C z_k + D u_k``; ``a``, ``b`` the
    continuous matrices in the same basis (for the state's derivative).

    Attributes
    ----------
    banded : bool
        Φ is tridiagonal (stored as ``phi_lo``, ``phi_di``, ``phi_up``); else dense ``phi``.
    """

    sample_time_s: float
    banded: bool
    phi: np.ndarray
    phi_lo: np.ndarray
    phi_di: np.ndarray
    phi_up: np.ndarray
    gamma: np.ndarray
    h0_eacc2: np.ndarray
    hd_eacc2: np.ndarray
    hp_eacc2: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    transform: np.ndarray

    def to_modal(self, x) -> np.ndarray:
        """z = T⁻¹ x for a state x of the original plant."""
        if self.transform.shape[0] == 0:
            return np.zeros(0)
        return np.linalg.solve(self.transform, np.asarray(x, dtype=float))


def _real_block_transform(a: np.ndarray) -> np.ndarray | None:
    """Columns [Re v, Im v] per complex pair, [v] per real eigenvalue; None if ill-conditioned."""
    n = a.shape[0]
    w, v = np.linalg.eig(a)
    cols = []
    scale = max(np.max(np.abs(w)), 1.0)
    for j in np.argsort(-w.imag, kind="stable"):
        if abs(w[j].imag) <= 1e-12 * scale:
            cols.append(v[:, j].real / np.linalg.norm(v[:, j].real))
        elif w[j].imag > 0:
            cols += [v[:, j].real, v[:, j].imag]
    if len(cols) != n:
        return None
    t = np.column_stack(cols)
    if np.linalg.cond(t) > 1e8:
        return None
    # order the pairs as 2x2 blocks along the diagonal (complex pairs first, as sorted above)
    return t


def discretize(plant: MechanicalPlant, sample_time_s: float) -> DiscreteMechanics:
    """Sample the plant at T: exact ZOH for force and pressure, parabolic hold for Eacc².

    Parameters
    ----------
    plant : MechanicalPlant
    sample_time_s : float
        T (s), > 0.

    Returns
    -------
    DiscreteMechanics
    """
    t_s = float(sample_time_s)
    if not (math.isfinite(t_s) and t_s > 0):
        raise InputError("sample_time_s", f"must be > 0 s, got {sample_time_s!r}")
    n = plant.n_states
    if n == 0:
        e = np.zeros(0)
        return DiscreteMechanics(t_s, True, np.zeros((0, 0)), e, e, e, np.zeros((0, 3)), e, e, e,
                                 np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)),
                                 plant.d.copy(), np.zeros((0, 0)))
    tm = _real_block_transform(plant.a)
    if tm is None:
        log.info("plant A not diagonalisable in a well-conditioned real basis: dense transition")
        tm = np.eye(n)
    az = np.linalg.solve(tm, plant.a @ tm)
    bz = np.linalg.solve(tm, plant.b)
    cz = plant.c @ tm
    # augmented [[A T, B T, 0, 0], [0, 0, I, 0], [0, 0, 0, 2I], 0]: input u0 + v0 τ + w0 τ² (τ = t/T),
    # blocks Φ, Γ (ZOH), Γ1 = ∫ e^{A(T−s)} B τ ds, Γ2 = ∫ e^{A(T−s)} B τ² ds
    m = 3
    aug = np.zeros((n + 3 * m, n + 3 * m))
    aug[:n, :n] = az * t_s
    aug[:n, n:n + m] = bz * t_s
    aug[n:n + m, n + m:n + 2 * m] = np.eye(m)
    aug[n + m:n + 2 * m, n + 2 * m:] = 2 * np.eye(m)
    ex = scipy.linalg.expm(aug)
    phi = ex[:n, :n]
    gamma = ex[:n, n:n + m]
    g1 = ex[:n, n + m + 1]
    g2 = ex[:n, n + 2 * m + 1]
    g0 = gamma[:, 1]
    # tridiagonal? (block form: off-band entries at rounding level)
    band = np.abs(np.triu(phi, 2)) + np.abs(np.tril(phi, -2))
    banded = bool(band.max(initial=0.0) <= 1e-13 * max(np.abs(phi).max(), 1.0))
    lo = np.zeros(n)
    up = np.zeros(n)
    lo[1:] = np.diagonal(phi, -1)
    up[:-1] = np.diagonal(phi, 1)
    log.debug("discretised %d-state plant at T=%g s, banded=%s", n, t_s, banded)
    # u(τ) = E²_k + T (dE²/dt)_k τ + (E²_{k+1} − E²_k − T (dE²/dt)_k) τ²
    return DiscreteMechanics(t_s, banded, phi, lo, np.diagonal(phi).copy(), up, gamma,
                             g0 - g2, (g1 - g2) * t_s, g2.copy(), az, bz, cz, plant.d.copy(), tm)
