"""Luenberger observer by pole placement, or a steady-state Kalman filter (paper eqs. 63-70).

The observer is

    Δ̂' = A Δ̂ + B u + L (y − C Δ̂ − D u),      error e = Δ − Δ̂:  e' = (A − L C) e,

so the paper's gain l (eq. 63 writes l(−y + ŷ)) is −L. L comes from pole placement on the dual
pair, ``control.place(A.T, C.T, poles).T``, computed in energy coordinates (each mode block
[[0, ω], [−ω, −2ζω]]) for conditioning and mapped back. Ackermann's formula (``acker``) is not
used: it is numerically fragile for modal models.

Default poles: each mode's pair moved to damping ratio ζ_o at ``frequency_ratio`` times the mode's
own natural frequency, λ = ω_o(−ζ_o ± j√(1−ζ_o²)), ω_o = r ω_i. With r = 1 (exactly the mode's own
frequency) the estimate of each mode lags by the 90° an error filter has at its natural frequency:
on the three-mode ROMs this caps the first mode's attenuation near 17 dB whatever γ (TESLA FE
mid-fixed: 17.3 / 26.4 / 17.9 dB), and the observer's static bias turns the loop into a negative
stiffness below the first mode (measured lines there amplified by 20-30 dB). The default r = 4
removes both (TESLA FE mid-fixed at 24 dB target: 42.8 / 31.8 / 24.0 dB, lines +0.6 ... +31 dB,
stable on the 18-mode full model; r = 1.5-3 destabilises the 11-mode uniform rod at that target).
A mode the actuator hardly drives keeps its own frequency (see :func:`default_observer_poles`).

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[100.0, 300.0],
...                modal_mass_kg=[1.0, 1.0], damping_ratio=[0.01, 0.01], b=[0.5, 0.5],
...                c=[0.25, 0.25])
>>> obs = place_observer(rom, default_observer_poles(rom, 0.7, 1.0))
>>> bool(obs.placement_error < 1e-8)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SolverError
from ..rom.model import ModalROM
from .controllability import ControllabilityReport, assess
from .statespace import energy_coordinates, plant_matrices

__all__ = ["Observer", "WEAK_MODE_OBSERVER_DAMPING", "default_observer_poles", "poles_from_pairs", "validate_poles",
           "place_observer", "kalman_observer"]

#: two poles closer than this (relative to the larger magnitude) count as repeated
DISTINCT_RELATIVE = 1e-6


@dataclass
class Observer:
    """Observer gain L (2k × 1) and its poles eig(A − L C)."""

    kind: str                     # "place" or "kalman"
    gain: np.ndarray              # L, shape (2k, 1)
    poles: np.ndarray             # achieved eig(A − L C), sorted
    requested_poles: np.ndarray   # requested (place) or = achieved (kalman)
    placement_error: float        # max relative |achieved − requested|

    def to_dict(self) -> dict:
        return {"kind": self.kind, "gain": self.gain[:, 0],
                "poles": {"re": self.poles.real, "im": self.poles.imag},
                "requested_poles": {"re": self.requested_poles.real, "im": self.requested_poles.imag},
                "placement_error_relative": self.placement_error}


#: damping of the observer pair of a mode the actuator hardly drives (kept at its own frequency)
WEAK_MODE_OBSERVER_DAMPING = 0.05


def default_observer_poles(rom: ModalROM, damping_ratio: float = 0.7,
                           frequency_ratio: float = 4.0,
                           weakly_driven: np.ndarray | None = None) -> np.ndarray:
    """Each mode's pair at damping ``damping_ratio`` and ``frequency_ratio`` × its own frequency.

    A mode in ``weakly_driven`` (boolean mask: not fully controllable) keeps its own frequency
    and gets damping max(ζ_i, :data:`WEAK_MODE_OBSERVER_DAMPING`): its estimate only has to keep
    it out of the other modes' velocity estimates, and moving its poles far costs observer gain
    that the ROM's static correction and the omitted modes feed back (TESLA free-free, mode 2
    with b ≈ 0.3 % of mode 1: the loop on the full model grows at 180 1/s with that pair at 4×,
    and decays at 18 1/s with it at 1×, ζ_o = 0.05).
    """
    if not 0 < damping_ratio < 1:
        raise InputError("control.observer_damping_ratio", f"must lie in (0, 1), got {damping_ratio}")
    if not frequency_ratio > 0:
        raise InputError("control.observer_frequency_ratio", f"must be > 0, got {frequency_ratio}")
    ratio = np.full(rom.n_modes, float(frequency_ratio))
    zeta = np.full(rom.n_modes, float(damping_ratio))
    if weakly_driven is not None:
        weak = np.asarray(weakly_driven, dtype=bool)
        ratio[weak] = 1.0
        zeta[weak] = np.maximum(rom.damping_ratio[weak], WEAK_MODE_OBSERVER_DAMPING)
    w = ratio * rom.omega
    re = -zeta * w
    im = w * np.sqrt(1 - zeta**2)
    return np.concatenate([re + 1j * im, re - 1j * im])


def poles_from_pairs(pairs: Sequence[Sequence[float]]) -> np.ndarray:
    """Config form ``[[re, im], ...]`` (rad/s) -> pole array; ``im != 0`` adds the conjugate."""
    out: list[complex] = []
    for i, p in enumerate(pairs):
        if len(p) != 2:
            raise InputError("control.observer_poles", f"entry {i} must be [re, im], got {list(p)}")
        re, im = float(p[0]), float(p[1])
        out.append(complex(re, abs(im)))
        if im != 0:
            out.append(complex(re, -abs(im)))
    return np.array(out, dtype=complex)


def validate_poles(poles: Sequence[complex] | np.ndarray, n_states: int,
                   parameter: str = "control.observer_poles") -> np.ndarray:
    """Check count, open left half-plane, distinctness and conjugate symmetry; return the array."""
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if p.size != n_states:
        raise InputError(parameter, f"needs {n_states} poles (2 per mode), got {p.size}")
    if not np.all(np.isfinite(p)):
        raise InputError(parameter, "must be finite numbers")
    bad = p[p.real >= 0]
    if bad.size:
        raise InputError(parameter, f"{bad[0]:.6g} rad/s is not in the open left half-plane; "
                         "every observer pole needs a real part < 0")
    scale = np.abs(p).max()
    for i in range(p.size):
        for j in range(i + 1, p.size):
            if abs(p[i] - p[j]) <= DISTINCT_RELATIVE * max(abs(p[i]), abs(p[j]), scale * 1e-12):
                raise InputError(parameter, f"pole {p[i]:.6g} rad/s is repeated; with one sensor "
                                 "the observer poles must be distinct")
    for q in p[p.imag != 0]:
        if np.min(np.abs(p - np.conj(q))) > DISTINCT_RELATIVE * abs(q):
            raise InputError(parameter, f"pole {q:.6g} rad/s has no complex-conjugate partner")
    return p


def _sorted(p: np.ndarray) -> np.ndarray:
    return p[np.lexsort((p.imag, p.real))]


def _match_error(achieved: np.ndarray, requested: np.ndarray) -> float:
    """Max relative distance after optimal one-to-one matching (greedy on a small set)."""
    a = list(achieved)
    err = 0.0
    for r in requested:
        j = int(np.argmin([abs(x - r) for x in a]))
        err = max(err, abs(a[j] - r) / abs(r))
        a.pop(j)
    return err


def place_observer(rom: ModalROM, poles: Sequence[complex] | np.ndarray,
                   report: ControllabilityReport | None = None,
                   parameter: str = "control.observer_poles") -> Observer:
    """Luenberger gain by pole placement on (A, C): ``L = control.place(A.T, C.T, poles).T``.

    ``report`` is :func:`~cavityrom.control.controllability.assess` of ``rom`` if already at hand
    (it decides observability); computed here otherwise. ``parameter`` is the config key an
    invalid pole set is blamed on (the default poles come from the damping and frequency ratios).

    Raises
    ------
    InputError
        Poles in the closed right half-plane, repeated, unpaired, wrong count, or a ROM that is
        not observable from the end sensor (a zero c_i or a repeated frequency).
    """
    import control

    A, _, C, _ = plant_matrices(rom)
    p = validate_poles(poles, A.shape[0], parameter)
    report = assess(rom) if report is None else report
    if not report.fully_observable:
        raise InputError("rom.c", "the end sensor cannot observe "
                         + "; ".join(report.weak_modes())
                         + " - remove these modes from the ROM or give them a sensor")
    Ae, _, Ce, Ti = energy_coordinates(rom)
    try:
        Le = control.place(Ae.T, Ce.T, p).T
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise SolverError(f"observer pole placement failed: {exc}") from None
    L = Ti @ Le
    achieved = _sorted(np.linalg.eigvals(A - L @ C))
    err = _match_error(achieved, p)
    return Observer(kind="place", gain=np.real(L), poles=achieved, requested_poles=_sorted(p),
                    placement_error=err)


def kalman_observer(rom: ModalROM, force_noise_n: float, sensor_noise_m: float) -> Observer:
    """Steady-state Kalman filter (``control.lqe``): process noise through b, sensor noise on y.

    Process noise w enters like the disturbance (through B) with intensity ``force_noise_n``²;
    measurement noise intensity ``sensor_noise_m``². Computed in energy coordinates.
    """
    import control

    if not force_noise_n > 0:
        raise InputError("control.disturbance_force_n", "must be > 0 N for the Kalman filter")
    if not sensor_noise_m > 0:
        raise InputError("control.sensor_noise_m", "must be > 0 m for the Kalman filter")
    A, _, C, _ = plant_matrices(rom)
    Ae, Be, Ce, Ti = energy_coordinates(rom)
    try:
        Le, _, _ = control.lqe(Ae, Be, Ce, np.array([[force_noise_n**2]]),
                               np.array([[sensor_noise_m**2]]))
    except Exception as exc:  # slycot/scipy Riccati failures come in many types
        raise SolverError(f"Kalman filter Riccati equation failed: {exc}") from None
    L = Ti @ np.asarray(Le)
    achieved = _sorted(np.linalg.eigvals(A - L @ C))
    if np.any(achieved.real >= 0):
        raise SolverError("Kalman filter is not stable (is the ROM observable?)")
    return Observer(kind="kalman", gain=np.real(L), poles=achieved, requested_poles=achieved,
                    placement_error=0.0)
