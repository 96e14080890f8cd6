"""The paper's analytic uniform-rod model (Section 2-3, Table 1, eqs. 12-34) as a second ROM source.

The cavity is replaced by a uniform rod of length L, mass m_rod = rho A L and an equivalent wave
speed c_eff (fitted from the first FE longitudinal mode with :func:`fit_wave_speed`). Coordinates
follow docs/design.md: z in [0, L], sensor at z = 0 (left end).

Table 1 of the paper (n = 0, 1, 2, ...)::

    free-free    omega_n = n pi c / L           Phi_n = cos(n pi z / L)          (eqs. 12, 13)
    fixed-free   omega_n = (2n+1) pi c / (2L)   Phi_n = cos((2n+1) pi z / (2L))  (eqs. 14, 15)
    mid-fixed    omega_n = (2n+1) pi c / L      Phi_n = sin((2n+1) pi xi / L)    (eqs. 16, 17)

What the paper gets right and wrong (checked here and in ``tests/test_rom_analytic.py``):

* eq. 17 is correct only in a coordinate centred on the clamp, xi = z - L/2 in [-L/2, L/2]: there
  it vanishes at the clamp and is stress-free at both ends. In the paper's own x in [0, L] with
  the sensor at x = 0, sin((2n+1) pi x / L) vanishes at both *ends* (it is the odd family of a
  fixed-fixed rod, with the same frequencies), so it cannot describe a clamp at L/2. Each
  mid-fixed frequency is a *double* eigenvalue (left half, right half); eq. 17 is the member with
  equal and opposite end motion -- the one a squeeze drives. In z this member is
  cos((2n+1) pi z / L), which is what :meth:`UniformRod.mode_shape` returns for docs/design.md's
  coordinates; the other member (both ends moving the same way) has b = 0.
* b1, b2, b3 (eqs. 26-28) come out as printed with these conventions (:func:`paper_input_vectors`):
  b1 = [0 1 0 1 ...] needs the index to start at the rigid mode n = 0 and a squeeze of u/2 on each
  end (+x at x = 0, -x at x = L), the split of Section 5.1.2; b2 = [1 1 1 ...] is u at the free end
  x = 0; b3 = [1 -1 1 -1 ...] needs the centred coordinate and u/2 *pulling* on each end (or u at
  xi = +L/2 alone) -- a squeeze gives -b3.
* C = [1 ... 1] (eq. 30, displacement at x = 0) holds for free-free and fixed-free with the shapes
  of Table 1. For mid-fixed, eq. 17 gives 0 at the paper's x = 0 and (-1)^(n+1) at the left end
  xi = -L/2; C = [1 ... 1] holds there only after sensor normalisation. The pair (b3, C) as
  printed gives residues c_i b_i of alternating sign, whereas the real squeeze measured at an end
  is collocated: every residue is positive.
* eq. 34, H(s) = sum 1 / (m_i s^2 + k_i), is the fixed-free transfer function (b = c = 1); for
  free-free with b1 only the odd-n modes contribute.
* With the actuation of docs/design.md (1 N on *each* end face) the true virtual work is twice the paper's
  u/2 split: free-free b = 1 - (-1)^n = [2 0 2 0 ...] over the elastic modes n = 1, 2, ...;
  fixed-free b = [1 1 1 ...]; mid-fixed b = 2 for the squeeze member (0 for its partner); c = 1
  for every shape of :meth:`UniformRod.mode_shape` (unit amplitude at z = 0).

Modal masses: m_n = integral rho A Phi_n^2 dz = m_rod / 2 for every elastic mode (eq. 19), and
k_n = omega_n^2 m_n (eq. 21).

Examples
--------
>>> rod = UniformRod(length_m=1.0, mass_kg=2.0, wave_speed_m_s=1000.0)
>>> rod.frequencies_hz("fixed-free", 3).round(1)
array([ 250.,  750., 1250.])
>>> paper_input_vectors(4)["b3"]
array([ 1., -1.,  1., -1.])
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import SUPPORTS
from ..errors import InputError
from .model import ModalROM, check_rom_bc

__all__ = [
    "UniformRod",
    "paper_input_vectors",
    "fit_wave_speed",
    "rod_rom",
    "rod_wavenumber_factor",
]


def _check_bc(bc: str) -> None:
    if bc not in SUPPORTS:
        raise InputError("bc", f"must be one of {', '.join(SUPPORTS)}, got {bc!r}")


def rod_wavenumber_factor(bc: str, n: np.ndarray | int) -> np.ndarray:
    """kappa_n L / pi of Table 1, over the *elastic* modes n = 1, 2, ... (ROM numbering).

    free-free: n; fixed-free: (2n - 1)/2; mid-fixed: 2n - 1; fixed-fixed: n.
    """
    _check_bc(bc)
    n = np.asarray(n, dtype=float)
    return {"free-free": n, "fixed-free": (2 * n - 1) / 2, "mid-fixed": 2 * n - 1,
            "fixed-fixed": n}[bc]


@dataclass(frozen=True)
class UniformRod:
    """Uniform rod of length L, mass m_rod and wave speed c (paper Section 2, A(x) = const).

    Parameters
    ----------
    length_m : float
        Rod (cavity) length L.
    mass_kg : float
        Rod mass rho A L (use the cavity's mass for a mass-equivalent rod).
    wave_speed_m_s : float
        c = sqrt(E / rho) of eq. (10), or the equivalent c_eff of a cavity.
    """

    length_m: float
    mass_kg: float
    wave_speed_m_s: float

    def __post_init__(self) -> None:
        for name in ("length_m", "mass_kg", "wave_speed_m_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"rod.{name}", f"must be a finite number > 0, got {value!r}")

    @property
    def axial_stiffness_n(self) -> float:
        """EA = m_rod c^2 / L (N)."""
        return self.mass_kg * self.wave_speed_m_s**2 / self.length_m

    def omega(self, bc: str, n_modes: int) -> np.ndarray:
        """Elastic natural angular frequencies of Table 1 (rad/s), n = 1 .. n_modes."""
        n = np.arange(1, n_modes + 1)
        return np.pi * self.wave_speed_m_s / self.length_m * rod_wavenumber_factor(bc, n)

    def frequencies_hz(self, bc: str, n_modes: int) -> np.ndarray:
        """Elastic natural frequencies of Table 1 (Hz)."""
        return self.omega(bc, n_modes) / (2 * np.pi)

    def mode_shape(self, bc: str, n: int, z_m: np.ndarray) -> np.ndarray:
        """Axial displacement of elastic mode n (1-based) at z in [0, L], unit amplitude at z = 0.

        For mid-fixed this is the squeeze-driven member cos((2n-1) pi z / L) of the double
        eigenvalue (eq. 17 in the clamp-centred coordinate, up to sign); for fixed-fixed
        sin(n pi z / L) (not normalised at the clamped end).
        """
        z = np.asarray(z_m, dtype=float)
        kappa = np.pi / self.length_m * rod_wavenumber_factor(bc, n)
        if bc == "fixed-fixed":
            return np.sin(kappa * z)
        return np.cos(kappa * z)

    def modal_mass_kg(self, n_modes: int) -> np.ndarray:
        """m_n = integral rho A Phi_n^2 dz = m_rod / 2 (eq. 19) for every elastic mode."""
        return np.full(n_modes, self.mass_kg / 2)

    def input_vector(self, bc: str, n_modes: int) -> np.ndarray:
        """True virtual work of the actuation of docs/design.md (1 N per end face) on the shapes above.

        free-free: +1 N at z = 0, -1 N at z = L: b_n = 1 - (-1)^n; fixed-free: +1 N at z = 0:
        b_n = 1; mid-fixed: squeeze, b_n = 2 (the driven member).
        """
        check_rom_bc(bc, "bc")
        n = np.arange(1, n_modes + 1)
        left = np.array([self.mode_shape(bc, k, 0.0) for k in n])
        if bc == "fixed-free":
            return left
        right = np.array([self.mode_shape(bc, k, self.length_m) for k in n])
        return left - right

    def sensor_row(self, bc: str, n_modes: int) -> np.ndarray:
        """Displacement at z = 0 per unit modal coordinate (eq. 29): 1 for every shape here."""
        return np.array([self.mode_shape(bc, k, 0.0) for k in range(1, n_modes + 1)])

    def static_compliance_m_per_n(self, bc: str) -> float:
        """Exact static end displacement per newton of docs/design.md actuation (rigid modes removed).

        fixed-free: L / EA; free-free and mid-fixed (squeeze, each half compressed): L / (2 EA).
        """
        check_rom_bc(bc, "bc")
        factor = 1.0 if bc == "fixed-free" else 0.5
        return factor * self.length_m / self.axial_stiffness_n

    def exact_response(self, bc: str, frequencies_hz: np.ndarray) -> np.ndarray:
        """Closed-form undamped Y/U of the continuous rod (all modes), m/N.

        fixed-free: tan(kL) / (EA k); free-free and mid-fixed squeeze: tan(kL/2) / (EA k), k = omega / c
        (the squeeze makes z = L/2 a node, so each half is a clamped-free rod of length L/2).
        """
        check_rom_bc(bc, "bc")
        k = 2 * np.pi * np.asarray(frequencies_hz, dtype=float) / self.wave_speed_m_s
        span = self.length_m if bc == "fixed-free" else self.length_m / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.tan(k * span) / (self.axial_stiffness_n * k)
        return np.where(k == 0, span / self.axial_stiffness_n, h)

    @classmethod
    def fitted(cls, bc: str, first_frequency_hz: float, length_m: float, mass_kg: float) -> "UniformRod":
        """Mass-equivalent rod whose first elastic mode under ``bc`` is ``first_frequency_hz``."""
        return cls(length_m, mass_kg, fit_wave_speed(bc, first_frequency_hz, length_m))


def fit_wave_speed(bc: str, first_frequency_hz: float, length_m: float) -> float:
    """Equivalent wave speed c_eff = omega_1 / kappa_1 from a first longitudinal frequency (Table 1).

    Examples
    --------
    >>> round(fit_wave_speed("fixed-free", 250.0, 1.0), 6)
    1000.0
    """
    _check_bc(bc)
    if not (np.isfinite(first_frequency_hz) and first_frequency_hz > 0):
        raise InputError("first_frequency_hz", f"must be > 0 Hz, got {first_frequency_hz!r}")
    kappa = np.pi / length_m * float(rod_wavenumber_factor(bc, 1))
    return float(2 * np.pi * first_frequency_hz / kappa)


def paper_input_vectors(n_terms: int) -> dict[str, np.ndarray]:
    """b1, b2, b3 (eqs. 26-28) and C (eq. 30) as the paper prints them, from virtual work (eq. 23).

    The conventions that make them come out as printed (see the module docstring): Table 1's index
    n = 0, 1, ...; b1 from eq. 13 with u/2 squeezing at x = 0 and x = L (b1 includes the rigid
    mode n = 0); b2 from eq. 15 with u at x = 0; b3 from eq. 17 in the clamp-centred coordinate
    xi = x - L/2 with u/2 pulling at xi = +-L/2; C from eqs. 13/15 at x = 0. The rod length drops
    out; L = 1 is used.

    Returns
    -------
    dict
        ``b1``, ``b2``, ``b3``, ``C``, ``C_fixed_free`` (each shape (n_terms,)) and
        ``C_mid_fixed_left_end``: what
        eq. 17 actually gives at the left end xi = -L/2, i.e. (-1)^(n+1), not eq. 30.
    """
    if n_terms <= 0:
        raise InputError("n_terms", f"must be > 0, got {n_terms}")
    L = 1.0
    n = np.arange(n_terms)

    def phi_ff(x):  # eq. 13
        return np.cos(n * np.pi * x / L)

    def phi_cf(x):  # eq. 15
        return np.cos((2 * n + 1) * np.pi * x / (2 * L))

    def phi_mf(xi):  # eq. 17, xi centred on the clamp
        return np.sin((2 * n + 1) * np.pi * xi / L)

    def clean(v):  # cos(pi/2) = 6e-17 etc.: the printed vectors are integers
        return np.where(np.abs(v) < 1e-12, 0.0, v) + 0.0

    return {
        "b1": clean(0.5 * phi_ff(0.0) - 0.5 * phi_ff(L)),
        "b2": clean(phi_cf(0.0)),
        "b3": clean(0.5 * phi_mf(L / 2) - 0.5 * phi_mf(-L / 2)),
        "C": clean(phi_ff(0.0)),  # eq. 13 at x = 0
        "C_fixed_free": clean(phi_cf(0.0)),  # eq. 15 at x = 0: the same [1 ... 1]
        "C_mid_fixed_left_end": clean(phi_mf(-L / 2)),
    }


def rod_rom(
    rod: UniformRod,
    bc: str,
    n_modes: int,
    damping_ratio: float = 0.01,
    normalisation: str = "sensor",
    static_correction: bool = True,
    source: dict[str, Any] | None = None,
) -> ModalROM:
    """ModalROM of the uniform rod under the actuation of docs/design.md and sensor (paper eqs. 25-34).

    Only modes the end force drives are kept (for free-free the even-n modes, for mid-fixed the
    partner of each double eigenvalue, have b = 0); ``n_modes`` counts kept modes. With
    ``static_correction`` the feedthrough is the exact residual L/EA-type compliance minus the kept
    modes' static contributions.

    Examples
    --------
    >>> rod = UniformRod(1.0, 2.0, 1000.0)
    >>> rom = rod_rom(rod, "free-free", 2, normalisation="sensor")
    >>> rom.frequencies_hz.round(1), rom.b
    (array([ 500., 1500.]), array([2., 2.]))
    """
    check_rom_bc(bc, "bc")
    if n_modes <= 0:
        raise InputError("n_modes", f"must be > 0, got {n_modes}")
    if normalisation not in ("mass", "sensor"):
        raise InputError("normalisation", f"must be 'mass' or 'sensor', got {normalisation!r}")
    n_all = 2 * n_modes if bc == "free-free" else n_modes
    freqs = rod.frequencies_hz(bc, n_all)
    b = rod.input_vector(bc, n_all)
    c = rod.sensor_row(bc, n_all)
    keep = np.abs(b) > 1e-9 * np.abs(b).max()
    freqs, b, c = freqs[keep][:n_modes], b[keep][:n_modes], c[keep][:n_modes]
    mass = rod.modal_mass_kg(n_modes)
    if normalisation == "mass":
        scale = 1 / np.sqrt(mass)
        b, c, mass = b * scale, c * scale, np.ones(n_modes)
    k = (2 * np.pi * freqs) ** 2 * mass
    feedthrough = 0.0
    if static_correction:
        feedthrough = rod.static_compliance_m_per_n(bc) - float(np.sum(c * b / k))
    info = [{"rod_mode": int(i + 1), "shape": "cos"} for i in range(n_modes)]
    src = {"kind": "analytic-rod", "length_m": rod.length_m, "mass_kg": rod.mass_kg,
           "wave_speed_m_s": rod.wave_speed_m_s, "equations": "Table 1, eqs. 12-34"}
    src.update(source or {})
    return ModalROM(bc=bc, normalisation=normalisation, frequencies_hz=freqs, modal_mass_kg=mass,
                    damping_ratio=np.full(n_modes, float(damping_ratio)), b=b, c=c,
                    feedthrough_m_per_n=feedthrough, source=src, mode_info=info)
