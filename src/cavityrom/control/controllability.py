"""Controllability and observability of a modal ROM: modal test, PBH test, Gramians.

The paper (Section 4.1, 4.3, Lemmas 1-2) argues through the Kalman rank of
``[B, AB, ..., A^(2n-1)B]`` (eqs. 39, 56). For a lightly damped modal model that matrix has
columns growing like ω^(2n-1): its condition number reaches 1e20 and more for a handful of modes, so
its numerical rank says nothing. This module therefore decides with

* the **modal test**: a diagonal modal model with distinct natural frequencies is controllable iff
  every b_i ≠ 0 and observable iff every c_i ≠ 0 (tested relative to the largest participation
  b_i/√m_i, c_i/√m_i, so the verdict does not depend on the normalisation);
* the **PBH test** (Popov-Belevitch-Hautus): rank [λI − A, B] = 2n at every eigenvalue λ, measured
  as the smallest singular value of [(λI − A)/|λ|, B/|B|] in energy coordinates, against a
  relative threshold;
* the **Gramians** from ``scipy.linalg.solve_continuous_lyapunov`` when every mode is damped,
  with the per-mode closed form as a cross-check (mass-normalised, β = b_i/m_i):
  controllability W_δδ = β²/(4ζω³), W_δ'δ' = β²/(4ζω); observability W_δδ = c²/(4ζω) + ζc²/ω,
  W_δ'δ' = c²/(4ζω³). A is block diagonal, so each mode's diagonal block of the full Gramian
  equals its closed form exactly.

The Kalman rank is reported only together with its condition number and that note.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[100.0, 300.0],
...                modal_mass_kg=[1.0, 1.0], damping_ratio=[0.01, 0.01], b=[0.5, 0.0],
...                c=[0.25, 0.25])
>>> [m.controllable for m in assess(rom).modes]
['controllable', 'uncontrollable']
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from ..rom.model import ModalROM
from .statespace import energy_coordinates, mass_normalised_b_c, plant_matrices

__all__ = [
    "ZERO_RELATIVE",
    "WEAK_RELATIVE",
    "PBH_RELATIVE",
    "ModeVerdict",
    "ControllabilityReport",
    "modal_test",
    "pbh_test",
    "gramians",
    "gramian_closed_form",
    "kalman_rank",
    "assess",
]

#: participation below this fraction of the largest counts as zero (uncontrollable/unobservable)
ZERO_RELATIVE = 1e-8
#: participation below this fraction of the largest counts as weak
WEAK_RELATIVE = 1e-2
#: PBH smallest singular value below this counts as rank deficient
PBH_RELATIVE = 1e-8
#: natural frequencies closer than this (relative) count as repeated
REPEATED_RELATIVE = 1e-6

KALMAN_NOTE = (
    "The Kalman rank test (paper eqs. 39, 56) is shown for completeness only: for a lightly damped "
    "modal model the columns of [B, AB, ..., A^(2n-1)B] scale like omega^k, the condition number "
    "explodes with the number of modes and the numerical rank is meaningless. The verdicts come from "
    "the modal test and the PBH test."
)


@dataclass
class ModeVerdict:
    """Controllability and observability of one mode (index from 1, as in the ROM)."""

    index: int
    frequency_hz: float
    b_mass_normalised: float
    c_mass_normalised: float
    b_relative: float
    c_relative: float
    pbh_controllability: float
    pbh_observability: float
    repeated_frequency: bool
    controllable: str          # "controllable" | "weakly controllable" | "uncontrollable"
    observable: str            # "observable" | "weakly observable" | "unobservable"
    gramian_ctrb_position: float | None = None
    gramian_ctrb_velocity: float | None = None
    gramian_obsv_position: float | None = None
    gramian_obsv_velocity: float | None = None
    gramian_closed_form_rel_error: float | None = None


@dataclass
class ControllabilityReport:
    """Verdict per mode plus the (unreliable) Kalman rank for the record."""

    modes: list[ModeVerdict]
    kalman_ctrb_rank: int
    kalman_ctrb_condition: float
    kalman_obsv_rank: int
    kalman_obsv_condition: float
    gramians_available: bool
    notes: list[str] = field(default_factory=list)

    @property
    def fully_controllable(self) -> bool:
        return all(m.controllable != "uncontrollable" for m in self.modes)

    @property
    def fully_observable(self) -> bool:
        return all(m.observable != "unobservable" for m in self.modes)

    def weak_modes(self) -> list[str]:
        """Human-readable names of the modes that are not fully controllable or observable."""
        out = []
        for m in self.modes:
            bad = [v for v in (m.controllable, m.observable)
                   if v not in ("controllable", "observable")]
            if bad:
                out.append(f"mode {m.index} ({m.frequency_hz:.3f} Hz): {', '.join(bad)}")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "modes": [asdict(m) for m in self.modes],
            "fully_controllable": self.fully_controllable,
            "fully_observable": self.fully_observable,
            "weak_modes": self.weak_modes(),
            "kalman_rank": {
                "controllability_rank": self.kalman_ctrb_rank,
                "controllability_condition_number": self.kalman_ctrb_condition,
                "observability_rank": self.kalman_obsv_rank,
                "observability_condition_number": self.kalman_obsv_condition,
                "note": KALMAN_NOTE,
            },
            "gramians_available": self.gramians_available,
            "thresholds": {"zero_relative": ZERO_RELATIVE, "weak_relative": WEAK_RELATIVE,
                           "pbh_relative": PBH_RELATIVE, "repeated_relative": REPEATED_RELATIVE},
            "notes": self.notes,
        }


def _grade(rel: float, pbh: float, repeated: bool, word: str) -> str:
    if rel < ZERO_RELATIVE or pbh < PBH_RELATIVE or repeated:
        return f"un{word}"
    if rel < WEAK_RELATIVE:
        return f"weakly {word}"
    return word


def modal_test(rom: ModalROM) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relative participations |b̃_i|/max|b̃|, |c̃_i|/max|c̃| and a repeated-frequency flag per mode.

    With one actuator and one sensor, two modes at the same frequency can never be told apart, so
    a repeated frequency makes both modes uncontrollable and unobservable whatever b and c are.
    """
    bt, ct = mass_normalised_b_c(rom)
    b_rel = np.abs(bt) / max(np.abs(bt).max(), np.finfo(float).tiny)
    c_rel = np.abs(ct) / max(np.abs(ct).max(), np.finfo(float).tiny)
    f = rom.frequencies_hz
    rep = np.zeros(f.size, dtype=bool)
    for i in range(f.size):
        others = np.delete(f, i)
        if others.size and np.min(np.abs(others - f[i])) < REPEATED_RELATIVE * f[i]:
            rep[i] = True
    return b_rel, c_rel, rep


def pbh_test(rom: ModalROM) -> tuple[np.ndarray, np.ndarray]:
    """PBH measure per mode for (A, B) and (A, C): smallest singular value, scale-free.

    For each eigenvalue λ of the (energy-scaled) A, ``σ_min([(λI − A)/|λ|, B/|B|])`` and
    ``σ_min([(λI − A)/|λ|; C/|C|])``; zero iff the mode is uncontrollable (unobservable).
    Returns one value per mode (the smaller of the pair's two eigenvalues).
    """
    Ae, Be, Ce, _ = energy_coordinates(rom)
    Be = Be / np.linalg.norm(Be)
    Ce = Ce / np.linalg.norm(Ce)
    k = rom.n_modes
    n = 2 * k
    mu_b = np.full(k, np.inf)
    mu_c = np.full(k, np.inf)
    for i in range(k):
        blk = Ae[np.ix_([i, k + i], [i, k + i])]
        for lam in np.linalg.eigvals(blk):
            M = (lam * np.eye(n) - Ae) / abs(lam)
            sb = np.linalg.svd(np.hstack([M, Be]), compute_uv=False)[-1]
            sc = np.linalg.svd(np.vstack([M, Ce]), compute_uv=False)[-1]
            mu_b[i] = min(mu_b[i], sb)
            mu_c[i] = min(mu_c[i], sc)
    return mu_b, mu_c


def gramian_closed_form(rom: ModalROM) -> dict[str, np.ndarray]:
    """Per-mode diagonal entries of the infinite-horizon Gramians of a damped modal model.

    With β_i = b_i/m_i: controllability W_δδ = β²/(4ζω³), W_δ'δ' = β²/(4ζω); observability
    W_δδ = c²/(4ζω) + ζc²/ω, W_δ'δ' = c²/(4ζω³). Requires every ζ_i > 0.
    """
    w, z = rom.omega, rom.damping_ratio
    beta = rom.b / rom.modal_mass_kg
    c = rom.c
    return {
        "ctrb_position": beta**2 / (4 * z * w**3),
        "ctrb_velocity": beta**2 / (4 * z * w),
        "obsv_position": c**2 / (4 * z * w) + z * c**2 / w,
        "obsv_velocity": c**2 / (4 * z * w**3),
    }


def gramians(rom: ModalROM) -> tuple[np.ndarray, np.ndarray] | None:
    """Controllability and observability Gramians from the Lyapunov equations, or None if undamped.

    A Wc + Wc Aᵀ + B Bᵀ = 0 and Aᵀ Wo + Wo A + Cᵀ C = 0 via
    ``scipy.linalg.solve_continuous_lyapunov`` (python-control's ``gram`` needs slycot). With a
    mode of zero damping A is not Hurwitz and the infinite-horizon Gramians do not exist.
    """
    if np.any(rom.damping_ratio <= 0):
        return None
    A, B, C, _ = plant_matrices(rom)
    Wc = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    Wo = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    return Wc, Wo


def kalman_rank(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[int, float, int, float]:
    """Numerical rank and condition number of the Kalman controllability and observability matrices."""
    import control

    out = []
    for Q in (control.ctrb(A, B), control.obsv(A, C)):
        s = np.linalg.svd(Q, compute_uv=False)
        cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
        rank = int(np.count_nonzero(s > s[0] * max(Q.shape) * np.finfo(float).eps))  # matrix_rank's tol
        out += [rank, cond]
    return tuple(out)  # type: ignore[return-value]


def assess(rom: ModalROM) -> ControllabilityReport:
    """Modal test, PBH test, Gramians (checked against the closed form) and Kalman rank of a ROM."""
    b_rel, c_rel, rep = modal_test(rom)
    pbh_b, pbh_c = pbh_test(rom)
    bt, ct = mass_normalised_b_c(rom)
    grams = gramians(rom)
    k = rom.n_modes
    modes = []
    closed = gramian_closed_form(rom) if grams is not None else None
    for i in range(k):
        mv = ModeVerdict(
            index=i + 1, frequency_hz=float(rom.frequencies_hz[i]),
            b_mass_normalised=float(bt[i]), c_mass_normalised=float(ct[i]),
            b_relative=float(b_rel[i]), c_relative=float(c_rel[i]),
            pbh_controllability=float(pbh_b[i]), pbh_observability=float(pbh_c[i]),
            repeated_frequency=bool(rep[i]),
            controllable=_grade(b_rel[i], pbh_b[i], rep[i], "controllable"),
            observable=_grade(c_rel[i], pbh_c[i], rep[i], "observable"),
        )
        if grams is not None and closed is not None:
            Wc, Wo = grams
            vals = (Wc[i, i], Wc[k + i, k + i], Wo[i, i], Wo[k + i, k + i])
            ref = (closed["ctrb_position"][i], closed["ctrb_velocity"][i],
                   closed["obsv_position"][i], closed["obsv_velocity"][i])
            (mv.gramian_ctrb_position, mv.gramian_ctrb_velocity,
             mv.gramian_obsv_position, mv.gramian_obsv_velocity) = (float(v) for v in vals)
            errs = [abs(v - r) / abs(r) for v, r in zip(vals, ref) if r != 0]
            mv.gramian_closed_form_rel_error = float(max(errs)) if errs else 0.0
        modes.append(mv)
    A, B, C, _ = plant_matrices(rom)
    rc, cc, ro, co = kalman_rank(A, B, C)
    notes = [KALMAN_NOTE]
    if grams is None:
        notes.append("At least one mode has zero damping: the infinite-horizon Gramians do not exist; "
                     "the verdict rests on the modal and PBH tests.")
    return ControllabilityReport(modes=modes, kalman_ctrb_rank=rc, kalman_ctrb_condition=cc,
                                 kalman_obsv_rank=ro, kalman_obsv_condition=co,
                                 gramians_available=grams is not None, notes=notes)
