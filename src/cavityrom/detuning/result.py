"""``detuning.json`` (schema ``cavityrom.detuning/1``) and ``slater.npz`` of the detuning stage.

Keys of ``detuning.json`` (issue 13): ``axial_stiffness_n_per_m``, ``tuning_sensitivity_hz_per_m``,
``lorentz_coefficient_hz_per_mv_m2`` (by end condition: ``both-clamped``, ``one-free`` (right end
clamped), ``one-free-right`` (left end clamped, right end free), ``flange-released`` (k_end -> 0
of the spring model) and, when ``supports.end_spring`` is on, ``end-spring``),
``lorentz_vs_end_stiffness`` (a table of ``k_end_n_per_m``, ``lorentz_coefficient_hz_per_mv_m2``),
``pressure_sensitivity_hz_per_mbar`` (``conventions`` says the sign), ``mode_detuning`` (per n = 0
mode), and more: ``higher_harmonics``, ``slater_check`` (null when not run), ``half_bandwidth_hz``,
``conventions``, ``wall_profile``. ``slater.npz`` holds Slater's vector ``g_hz_per_m`` on the
n = 0 mechanical dofs (the ROM's detuning row is gᵀφ) and the wall loads ``lorentz_load_n_per_mv_m2``
(the radiation pressure at Eacc = 1 MV/m, the ROM's Lorentz input) and ``helium_load_n_per_mbar``.
``by_support`` gives K_L and df/dp of each support a ROM can belong to (the static solves the
ROM's modal sums plus residuals must reproduce).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_path, read_json, write_json
from ..errors import InputError
from .analysis import DetuningResult

__all__ = ["SCHEMA", "CONVENTIONS", "to_dict", "save_result", "load_result"]

SCHEMA = "cavityrom.detuning/1"

CONVENTIONS = {
    "slater": "df/f = -int_S (mu0 |H|^2 - eps0 |E|^2) u.n dS / int_V (mu0 |H|^2 + eps0 |E|^2) dV, "
              "n out of the vacuum (into the metal), peak field amplitudes",
    "tuning_sensitivity": "df/dL > 0: stretching the cavity (L grows) raises the pi frequency; tuner "
                          "force on the left end face, right end face clamped",
    "axial_stiffness": "F / dL for equal and opposite axial end forces (left end loaded, right end "
                       "clamped), dL the change of the area-weighted mean axial position of the left face",
    "lorentz": "df = K_L * Eacc^2 (Hz, Eacc in MV/m); radiation pressure p = (mu0|H|^2 - eps0|E|^2)/4 "
               "on the inner wall, pushing away from the vacuum where p > 0",
    "lorentz_vs_end_stiffness": "axial spring k_end between the left end face and ground (its U_r, "
                                "U_theta clamped), right end face clamped",
    "pressure": "df/dp per mbar of helium pressure rise: uniform pressure on the outer wall surface "
                "(not the end faces) pushing the wall inwards, vacuum inside, both end faces clamped",
    "mode_detuning": "detuning_hz_per_unit = g^T phi for the fem stage's mass-normalised n = 0 "
                     "mode (modal coordinate in m kg^1/2); detuning_hz_per_um per micrometre of mean "
                     "axial motion of the left end face (null when it does not move)",
    "higher_harmonics": "modes with n >= 1 carry cos(n theta): int_0^2pi cos(n theta) dtheta = 0, no "
                        "first-order detuning of the axisymmetric pi mode",
    "half_bandwidth": "f / (2 Q_L) with the assumed loaded Q rf.loaded_q",
}


def to_dict(r: DetuningResult) -> dict[str, Any]:
    """The ``detuning.json`` content (strict JSON)."""
    return {
        "schema": SCHEMA,
        "pi_mode_frequency_hz": r.pi_mode_frequency_hz,
        "axial_stiffness_n_per_m": r.axial_stiffness_n_per_m,
        "tuning_sensitivity_hz_per_m": r.tuning_sensitivity_hz_per_m,
        "lorentz_coefficient_hz_per_mv_m2": r.lorentz_coefficient_hz_per_mv_m2,
        "lorentz_vs_end_stiffness": r.lorentz_vs_end_stiffness,
        "pressure_sensitivity_hz_per_mbar": r.pressure_sensitivity_hz_per_mbar,
        "by_support": r.by_support,
        "mode_detuning": r.mode_detuning,
        "higher_harmonics": r.higher_harmonics,
        "slater_check": r.slater_check,
        "end_spring_n_per_m": r.end_spring_n_per_m,
        "loaded_q": r.loaded_q,
        "half_bandwidth_hz": r.half_bandwidth_hz,
        "conventions": CONVENTIONS,
        "mesh": r.mesh,
        "wall_point_nudge_m": r.nudge_m,
        "wall_profile": r.wall_profile,
        "timings_s": r.timings_s,
    }


def save_result(r: DetuningResult, folder: str | Path) -> list[Path]:
    """Write ``detuning.json`` and ``slater.npz`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / "slater.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, g_hz_per_m=r.g, lorentz_load_n_per_mv_m2=r.lorentz_load,
                     helium_load_n_per_mbar=r.helium_load, schema=np.array(SCHEMA))
    return [write_json(folder / "detuning.json", to_dict(r)), folder / "slater.npz"]


def load_result(folder: str | Path) -> DetuningResult:
    """Read a folder written by :func:`save_result`."""
    folder = Path(folder)
    d = read_json(folder / "detuning.json")
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise InputError(str(folder / "detuning.json"), f"is not a {SCHEMA} file")
    try:
        with np.load(folder / "slater.npz", allow_pickle=False) as z:
            g = z["g_hz_per_m"]
            lorentz, helium = z["lorentz_load_n_per_mv_m2"], z["helium_load_n_per_mbar"]
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(str(folder / "slater.npz"), f"cannot be read: {exc}") from None
    prof = {k: np.asarray(v) for k, v in d["wall_profile"].items()}
    return DetuningResult(
        pi_mode_frequency_hz=d["pi_mode_frequency_hz"], loaded_q=d["loaded_q"],
        axial_stiffness_n_per_m=d["axial_stiffness_n_per_m"],
        tuning_sensitivity_hz_per_m=d["tuning_sensitivity_hz_per_m"],
        lorentz_coefficient_hz_per_mv_m2=d["lorentz_coefficient_hz_per_mv_m2"],
        lorentz_vs_end_stiffness=d["lorentz_vs_end_stiffness"],
        pressure_sensitivity_hz_per_mbar=d["pressure_sensitivity_hz_per_mbar"],
        mode_detuning=d["mode_detuning"], higher_harmonics=d["higher_harmonics"],
        slater_check=d["slater_check"], wall_profile=prof, end_spring_n_per_m=d["end_spring_n_per_m"],
        mesh=d["mesh"], nudge_m=d["wall_point_nudge_m"], timings_s=d.get("timings_s", {}), g=g,
        by_support=d["by_support"], lorentz_load=lorentz, helium_load=helium)
