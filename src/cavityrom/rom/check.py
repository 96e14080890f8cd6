"""Checks of a ROM against the full FE model: frequency response, effective masses, rod table.

Frequency response (eq. 33 against a direct solve). The full model is solved directly,
(K - w^2 M + i w D) x = f, y = s x, on the whole n = 0 mesh
(:func:`~cavityrom.rom.boundary.harmonic_response`). The damping is the *same* in both models:
mass-proportional D = alpha M in the FE model, alpha = 2 zeta_1 w_1, which is diagonal in the
modes with zeta_i = alpha / (2 w_i), and the ROM's damping ratios are set to exactly these zeta_i
for the comparison. (A constant modal zeta for all modes has no sparse FE counterpart.) Why not
stiffness-proportional damping: D = beta K makes the quasi-static response of the omitted modes
lossy, r_i / (k_i (1 + i w beta)), which no real feedthrough can represent -- the static
correction would then be compared against a different model. With D = alpha M the omitted modes
stay quasi-static, r_i / (k_i - w^2 + i w alpha) ~ r_i / k_i. The error is
measured outside +-``band`` around every resonance (all n = 0 FE modes of the support in range,
including the ones the ROM leaves out) and every anti-resonance (zeros of the undamped ROM and
local minima of |H_FE|).

What a static correction can and cannot do: the omitted modes i > K then contribute
r_i / (k_i - w^2) instead of r_i / k_i, an error ~ w^2 sum r_i / k_i^2 that no constant
feedthrough removes. Away from anti-resonances it is far below 2 %; next to anti-resonances,
where |H| itself goes through zero, the *relative* error grows. For a uniform rod it passes 2 %
outside +-3 % bands above about 0.35 f_K (checked in the tests against the exact rod). The check
therefore reports the largest error outside the bands and ``valid_up_to_hz``: the frequency up
to which it stays within the tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from .boundary import actuator_load_vector, harmonic_response, sensor_row
from .build import _from_result, n0_modes
from .model import ModalROM
from .selection import classify_n0

__all__ = ["ResponseCheck", "check_response", "check_detuning_response", "rom_antiresonances_hz",
           "effective_mass_check", "rod_table"]


@dataclass
class ResponseCheck:
    """ROM vs full FE frequency response (see the module docstring)."""

    frequencies_hz: np.ndarray
    fe: np.ndarray
    rom: np.ndarray
    rom_no_static: np.ndarray
    mask: np.ndarray              # True where compared (outside the bands)
    resonances_hz: np.ndarray
    antiresonances_hz: np.ndarray
    damping: dict = field(default_factory=dict)
    band: float = 0.03
    tolerance: float = 0.02

    @property
    def error(self) -> np.ndarray:
        return np.abs(np.abs(self.rom) / np.abs(self.fe) - 1)

    @property
    def error_no_static(self) -> np.ndarray:
        return np.abs(np.abs(self.rom_no_static) / np.abs(self.fe) - 1)

    @property
    def max_error(self) -> float:
        return float(self.error[self.mask].max())

    @property
    def max_error_no_static(self) -> float:
        return float(self.error_no_static[self.mask].max())

    @property
    def valid_up_to_hz(self) -> float:
        """Highest frequency below which every compared point is within the tolerance."""
        bad = self.frequencies_hz[self.mask & (self.error > self.tolerance)]
        return float(self.frequencies_hz[-1] if bad.size == 0 else
                     self.frequencies_hz[self.frequencies_hz < bad[0]].max(initial=0.0))

    def summary(self) -> dict:
        return {"n_frequencies": int(self.frequencies_hz.size), "n_compared": int(self.mask.sum()),
                "band_relative": self.band, "tolerance": self.tolerance,
                "max_error": self.max_error, "max_error_without_static_correction": self.max_error_no_static,
                "valid_up_to_hz": self.valid_up_to_hz, "top_mode_hz": float(self.frequencies_hz[-1]),
                "resonances_hz": self.resonances_hz, "antiresonances_hz": self.antiresonances_hz,
                "damping": self.damping}


def rom_antiresonances_hz(rom: ModalROM, f_max_hz: float, detuning: bool = False) -> np.ndarray:
    """Zeros of the undamped ROM transfer function sum c_i b_i / (k_i - w^2 m_i) + d below f_max
    (of the detuning output, row ``c_detuning_hz_per_unit``, with ``detuning``)."""
    c = rom.c_detuning_hz_per_unit if detuning else rom.c
    r = c * rom.b / rom.modal_mass_kg
    lam = rom.omega**2
    keep = np.abs(r) > 1e-12 * np.abs(r).max()
    r, lam = r[keep], lam[keep]
    order = np.argsort(lam)
    r, lam = r[order], lam[order]
    d = rom.detuning_feedthrough_hz_per_n if detuning else rom.feedthrough_m_per_n

    def h(x):
        return np.sum(r / (lam - x)) + d

    zeros = []
    edges = np.concatenate([[0.0], lam, [(2 * np.pi * f_max_hz) ** 2 * 1.5]])
    for a, b in zip(edges[:-1], edges[1:]):
        eps = 1e-9 * (b - a)
        lo, hi = a + eps if a > 0 else 0.0, b - eps
        try:
            if np.sign(h(lo)) != np.sign(h(hi)):
                zeros.append(brentq(h, lo, hi, xtol=1e-12 * hi))
        except (ValueError, ZeroDivisionError):
            continue
    f = np.sqrt(np.array(zeros)) / (2 * np.pi)
    return f[(f > 0) & (f <= f_max_hz)]


def _local_minima_hz(freqs: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """Local minima of |H| (anti-resonances), refined by a parabola in (log f, log |H|)."""
    i = np.flatnonzero((mag[1:-1] < mag[:-2]) & (mag[1:-1] < mag[2:])) + 1
    x, y = np.log(freqs), np.log(mag)
    out = []
    for k in i:
        x0, x1, x2 = x[k - 1:k + 2]
        y0, y1, y2 = y[k - 1:k + 2]
        den = (x0 - x1) * (x0 - x2) * (x1 - x2)
        a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
        b = (x2**2 * (y0 - y1) + x1**2 * (y2 - y0) + x0**2 * (y1 - y2)) / den
        out.append(np.exp(np.clip(-b / (2 * a), x0, x2)) if a > 0 else freqs[k])
    return np.array(out)


def check_response(system, rom: ModalROM, result=None, n_frequencies: int = 200, band: float = 0.03,
                   tolerance: float = 0.02, f_min_hz: float | None = None) -> ResponseCheck:
    """Compare ``rom`` (from :func:`~cavityrom.rom.build.build_rom`) with the full FE response.

    ``n_frequencies`` log-spaced points from ``f_min_hz`` (default f_1 / 10) to the ROM's top mode.
    Same damping in both models: D = alpha M, alpha = 2 zeta_1 w_1 with zeta_1 the ROM's damping
    ratio of its first mode (undamped when it is 0).
    """
    bc = rom.bc
    f_top = float(rom.frequencies_hz.max())
    f_lo = f_min_hz or float(rom.frequencies_hz.min()) / 10
    freqs = np.geomspace(f_lo, f_top, n_frequencies)
    zeta1 = float(rom.damping_ratio[np.argmin(rom.frequencies_hz)])
    alpha = 2 * zeta1 * 2 * np.pi * rom.frequencies_hz.min()
    rom_check = rom.replace(damping_ratio=alpha / (2 * rom.omega))
    fe = harmonic_response(system, bc, actuator_load_vector(system, bc), sensor_row(system), freqs,
                           mass_damping_per_s=alpha)
    h_rom = rom_check.frequency_response(freqs)
    h_nos = h_rom - rom.feedthrough_m_per_n
    fr, shapes, rigid = n0_modes(system, bc, result, need_fmax_hz=f_top * (1 + band))
    res = np.sort(fr[(~rigid) & (fr <= f_top * (1 + band))])
    res = np.union1d(res, rom.frequencies_hz)
    minima = _local_minima_hz(freqs, np.abs(fe))
    anti = np.union1d(rom_antiresonances_hz(rom, f_top), minima)
    crit = np.concatenate([res, anti])
    mask = np.all(np.abs(freqs[:, None] / crit[None, :] - 1) > band, axis=1)
    return ResponseCheck(freqs, fe, h_rom, h_nos, mask, res, anti,
                         damping={"model": "mass-proportional D = alpha M in both models",
                                  "alpha_per_s": alpha, "zeta_first_mode": zeta1,
                                  "zeta_per_mode": rom_check.damping_ratio},
                         band=band, tolerance=tolerance)


def check_detuning_response(system, rom: ModalROM, g: np.ndarray, n_frequencies: int = 60,
                            band: float = 0.03, f_min_hz: float = 2.0, tolerance: float = 0.02) -> dict:
    """The ROM's detuning output against the full FE harmonic response with Slater's vector
    ``g`` as its output row (Δf = gᵀx at each frequency), below the first anti-resonance of the
    ROM's detuning output (issue 13), outside ±``band`` around every ROM resonance; the same
    mass-proportional damping in both models as in :func:`check_response`.

    Returns
    -------
    dict
        ``frequencies_hz`` compared, ``first_antiresonance_hz``, ``max_error`` (relative, of
        |Δf/u|), ``max_error_without_static_correction``, ``valid_up_to_hz`` (the highest compared
        frequency below which the error stays within ``tolerance``).
    """
    if not rom.has_detuning:
        raise InputError("rom.c_detuning_hz_per_unit", "the ROM has no detuning row to check")
    f_top = float(rom.frequencies_hz.max())
    anti = rom_antiresonances_hz(rom, f_top, detuning=True)
    anti = anti[np.min(np.abs(anti[:, None] / rom.frequencies_hz[None, :] - 1), axis=1) > 0.01]
    f_anti = float(anti[0]) if anti.size else f_top
    freqs = np.linspace(f_min_hz, (1 - band) * f_anti, n_frequencies)
    freqs = freqs[np.min(np.abs(freqs[:, None] / rom.frequencies_hz[None, :] - 1), axis=1) > band]
    alpha = 2 * float(rom.damping_ratio[np.argmin(rom.frequencies_hz)]) * 2 * np.pi * rom.frequencies_hz.min()
    damped = rom.replace(damping_ratio=alpha / (2 * rom.omega))
    fe = harmonic_response(system, rom.bc, actuator_load_vector(system, rom.bc), g, freqs,
                           mass_damping_per_s=alpha)
    h = damped.detuning_response(freqs)
    err = np.abs(np.abs(h) / np.abs(fe) - 1)
    err_nos = np.abs(np.abs(h - rom.detuning_feedthrough_hz_per_n) / np.abs(fe) - 1)
    bad = freqs[err > tolerance]
    valid = float(freqs[-1] if bad.size == 0 else freqs[freqs < bad[0]].max(initial=0.0))
    return {"frequencies_hz": freqs, "first_antiresonance_hz": f_anti, "max_error": float(err.max()),
            "max_error_without_static_correction": float(err_nos.max()), "valid_up_to_hz": valid}


def effective_mass_check(system, bc: str = "fixed-free", count: int = 60, result=None) -> dict:
    """Cumulative effective axial masses of the n = 0 modes against the body mass.

    For a clamped body under base excitation along the axis, sum Gamma_i^2 over all modes equals
    the mass of the free part of the body (modal completeness, Gamma = phi^T M e_z). Returns the
    cumulative sums, the number of modes (and of longitudinal modes) reaching 90 % and the
    fraction reached with ``count`` elastic modes (the lowest ``count`` of ``result`` when given,
    else solved here).
    """
    if result is None:
        from ..fem import solve_modes

        result = solve_modes(system, bc, count)
    fr, shapes, rigid = _from_result(result, bc)
    k = count + int(rigid.sum())
    fr, shapes, rigid = fr[:k], shapes[:, :k], rigid[:k]
    info = classify_n0(system, shapes, rigid)
    e = system.axial_unit_displacement()
    mass = float(e @ system.M @ e)
    g2 = np.array([m["effective_axial_mass_kg"] for m in info])
    fam = [m["family"] for m in info]
    cum = np.cumsum(g2) / mass
    n90 = int(np.argmax(cum >= 0.9) + 1) if cum[-1] >= 0.9 else None
    long_idx = [i for i, f in enumerate(fam) if f == "longitudinal"]
    n90_long = None
    if n90 is not None:
        n90_long = sum(1 for i in long_idx if i < n90)
    return {"bc": bc, "cavity_mass_kg": mass, "frequencies_hz": fr, "families": fam,
            "effective_axial_mass_kg": g2, "cumulative_fraction": cum,
            "fraction_reached": float(cum[-1]), "modes_to_90_percent": n90,
            "longitudinal_modes_to_90_percent": n90_long,
            "longitudinal_fraction": float(g2[long_idx].sum() / mass)}


def rod_table(fe_frequencies_hz: dict[str, np.ndarray], length_m: float, mass_kg: float) -> list[dict]:
    """Rod (Table 1, c_eff fitted to the first FE longitudinal mode) vs FE longitudinal frequencies.

    Parameters
    ----------
    fe_frequencies_hz : dict
        bc -> FE longitudinal frequencies (ascending; for mid-fixed one per pair, the squeeze
        members, or all -- the rod has the same value twice).
    """
    from .analytic import UniformRod

    rows = []
    for bc, f in fe_frequencies_hz.items():
        f = np.asarray(f, dtype=float)
        rod = UniformRod.fitted(bc, float(f[0]), length_m, mass_kg)
        fr = rod.frequencies_hz(bc, f.size)
        for i, (a, b) in enumerate(zip(f, fr)):
            rows.append({"bc": bc, "mode": i + 1, "fe_hz": float(a), "rod_hz": float(b),
                         "rod_over_fe": float(b / a), "c_eff_m_s": rod.wave_speed_m_s})
    return rows
