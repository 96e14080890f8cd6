"""The mechanical modes in the parameter form of CMOC/Bedrock (LBNL's cryomodule-on-chip).

CMOC describes each mechanical mode (``MechMode``) by ``f0`` (Hz) and ``Q``, and each electrical
mode by its couplings to them, ``mech_couplings`` in (rad/s)/V² per mechanical mode (the static
detuning of that mode per V² of cavity voltage; BerkeleyLab/CMOC, the LCLS-II accelerator file).
cavityrom derives those numbers from the FE model instead of fitting them: for mode i of the ROM
(mass- or sensor-normalised, the products are invariant)

- Lorentz: K_L,i = c_det,i b_L,i / k_i in Hz/(MV/m)², i.e. 2π K_L,i / (L_active · 1e6)² (rad/s)/V²;
- piezo (tuner force): K_P,i = c_det,i b_i / k_i in Hz/N;
- helium pressure: K_p,i = c_det,i b_p,i / k_i in Hz/mbar;
- Q_i = 1/(2 ζ_i).

CMOC's piezo couplings are in √J/V (modal force per volt of piezo drive, energy-normalised
modes): the FE model gives the force side (Hz/N above) but not the piezo's newtons per volt, so
that factor is left to the user's piezo data.

The omitted modes' static parts (the ROM's residuals) are given beside the modes: CMOC has no
place for them, so a user who loads only the modes loses that part of the static K_L, which the
file states as a fraction.
"""

from __future__ import annotations

import math
from typing import Any

from ..rom.model import ModalROM

__all__ = ["cmoc_parameters"]


def cmoc_parameters(rom: ModalROM, active_length_m: float, frequency_hz: float,
                    r_over_q_ohm: float, loaded_q: float) -> dict[str, Any]:
    """The ROM's modes and couplings in CMOC's parameter form (module docstring).

    Parameters
    ----------
    rom : ModalROM
        With the detuning row and the Lorentz and pressure inputs (``cavityrom.rom/3``).
    active_length_m, frequency_hz, r_over_q_ohm, loaded_q : float
        The π mode (rf stage, ``rf.loaded_q``).

    Returns
    -------
    dict
        ``mechanical_modes`` (name, f0, Q and the three couplings), ``electrical_mode`` (the π
        mode with ``mech_couplings`` in (rad/s)/V²), ``residual`` and ``units``.
    """
    kl = rom.lorentz_coefficients_hz_per_mv_m2
    k = rom.modal_stiffness_n_per_m
    kp = rom.c_detuning_hz_per_unit * rom.b / k
    kpr = rom.c_detuning_hz_per_unit * rom.b_pressure / k
    v_per_mv_m = active_length_m * 1e6
    total = float(kl.sum() + rom.detuning_feedthrough_lorentz_hz_per_mv_m2)
    modes = [{"name": f"mech{i + 1}", "f0": float(f), "Q": float(1 / (2 * z)) if z > 0 else None,
              "lorentz_coupling_hz_per_mv_m2": float(a),
              "mech_coupling_rad_s_per_v2": float(2 * math.pi * a / v_per_mv_m**2),
              "piezo_coupling_hz_per_n": float(b), "pressure_coupling_hz_per_mbar": float(c)}
             for i, (f, z, a, b, c) in enumerate(zip(rom.frequencies_hz, rom.damping_ratio, kl, kp, kpr))]
    return {
        "format": "CMOC/Bedrock parameter form: mechanical modes (f0, Q) and the electrical mode's "
                  "mech_couplings per mode",
        "support": rom.bc,
        "mechanical_modes": modes,
        "electrical_mode": {"name": "pi", "freq": float(frequency_hz), "RoverQ": float(r_over_q_ohm),
                            "Q_L": float(loaded_q), "active_length_m": float(active_length_m),
                            "mech_couplings": [m["mech_coupling_rad_s_per_v2"] for m in modes]},
        "residual": {"lorentz_hz_per_mv_m2": rom.detuning_feedthrough_lorentz_hz_per_mv_m2,
                     "piezo_hz_per_n": rom.detuning_feedthrough_hz_per_n,
                     "pressure_hz_per_mbar": rom.detuning_feedthrough_pressure_hz_per_mbar,
                     "lorentz_fraction_of_static": (rom.detuning_feedthrough_lorentz_hz_per_mv_m2
                                                    / total if total else None)},
        "static_lorentz_coefficient_hz_per_mv_m2": total,
        "units": {"f0": "Hz", "mech_couplings": "(rad/s)/V^2 of cavity voltage (static, signed)",
                  "lorentz_coupling_hz_per_mv_m2": "Hz/(MV/m)^2 (static, K_L,i)",
                  "piezo_coupling_hz_per_n": "Hz/N of tuner force (static)",
                  "pressure_coupling_hz_per_mbar": "Hz/mbar (static)"},
        "notes": "couplings derived from the FE model (issue 21): K_i = c_det,i b_i / k_i; a mode's "
                 "detuning obeys q'' + (w_i/Q_i) q' + w_i^2 q = w_i^2 (K_L,i Eacc^2 + K_P,i F + "
                 "K_p,i p), df = sum q; CMOC's piezo couplings (sqrt(J)/V) need the piezo's N/V",
    }

