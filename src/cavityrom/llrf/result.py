"""``llrf.json`` (schema ``cavityrom.llrf/1``, strict JSON) and ``signals.npz`` of the llrf stage.

Keys of ``llrf.json``: ``half_bandwidth_hz``, ``forward_power_kw``, ``reflected_power_kw``,
``operation`` (``llrf.operation``) with its ``operating_case`` (every loop closed) and
``verdict``, ``optimal_loaded_q``, ``optimal_detuning_hz`` (the detuning that cancels the beam's reactive
load at that Q_L), ``lorentz_coefficient_modal_sum_hz_per_mv_m2`` (the plant's modes plus its
residual), ``lorentz_coefficient_static_hz_per_mv_m2`` (the detuning stage's static solve on the
same support), ``lorentz_modes`` (the per-mode table with its partial sums), ``bistable``,
``ponderomotive_margin`` (−max Re λ of the generator-driven cavity at the operating point, 1/s;
> 0 stable), ``cases`` (per case the rms and peak amplitude and phase errors, detuning, peak
forward power and the verdict against ``tolerances``), and the details: ``operating_point``,
``loop``, ``resonance``, ``ponderomotive``, ``piezo``, ``assumptions``, ``conventions``.

``cmoc.json`` holds the plant's modes in CMOC's parameter form (:mod:`cavityrom.llrf.cmoc`).
``signals.npz`` holds per case ``<case>.time_s``, ``.amplitude_mv``, ``.phase_deg``, the errors,
``.detuning_hz`` and its parts per source (``.detuning_<source>_hz``), ``.forward_power_kw``,
``.reflected_power_kw``, the drive (``.drive_real_mv``, ``.drive_imag_mv``) and
``.tuner_force_n``; the resonance curve (``resonance.*``) and the ponderomotive map
(``ponderomotive.*``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._io import NPZ_ERRORS, atomic_path, read_json, write_json
from ..errors import InputError
from .study import LLRFResult

__all__ = ["SCHEMA", "CONVENTIONS", "to_dict", "save_result", "load_result"]

SCHEMA = "cavityrom.llrf/1"

CONVENTIONS = {
    "envelope": "dV/dt = -(w_half - i dw) V + 2 w_half V_fwd - w_half R_L I_b, V the complex "
                "accelerating voltage in the frame of the RF drive, dw = 2 pi (f_cavity - f_rf)",
    "r_over_q": "linac convention R/Q = V^2/(w U); R_L = (R/Q) Q_L; w_half = w/(2 Q_L)",
    "beam": "I_b = I0 exp(-i phi_b), phi_b from crest",
    "power": "P_fwd = |V_fwd|^2/R_L, P_refl = |V - V_fwd|^2/R_L (beta >> 1, wall losses neglected)",
    "lorentz": "df = K_L Eacc^2; K_L,i = c_det,i b_L,i / k_i per mode (<= 0)",
    "errors": "amplitude error |V|/|V_set| - 1, phase error arg(V/V_set); CW over the whole run, "
              "pulsed over the flat top",
    "detuning_rms": "about the operating detuning (llrf.detuning_offset_hz; pulsed: "
                    "llrf.predetuning_hz)",
}

_NPZ_GROUPS = ("resonance", "ponderomotive")


def to_dict(r: LLRFResult) -> dict[str, Any]:
    """The ``llrf.json`` content (arrays of the curves and maps stay in ``signals.npz``)."""
    return {
        "schema": SCHEMA,
        "half_bandwidth_hz": r.cavity["half_bandwidth_hz"],
        "forward_power_kw": r.operating_point["forward_power_kw"],
        "reflected_power_kw": r.operating_point["reflected_power_kw"],
        "optimal_loaded_q": r.operating_point["optimal_loaded_q"],
        "optimal_detuning_hz": r.operating_point["optimal_detuning_hz"],
        "lorentz_coefficient_modal_sum_hz_per_mv_m2":
            r.lorentz["lorentz_coefficient_modal_sum_hz_per_mv_m2"],
        "lorentz_coefficient_static_hz_per_mv_m2": r.lorentz["lorentz_coefficient_static_hz_per_mv_m2"],
        "lorentz_modes": r.lorentz["modes"],
        "bistable": r.resonance["bistable"],
        "ponderomotive_margin": r.ponderomotive["margin_per_s"],
        "operation": r.operation,
        "operating_case": r.operating_case,
        "verdict": r.cases[r.operating_case]["verdict"],
        "cases": r.cases,
        "tolerances": r.tolerances,
        "cavity": r.cavity,
        "operating_point": r.operating_point,
        "loop": r.loop,
        "lorentz": {k: v for k, v in r.lorentz.items() if k != "modes"},
        "resonance": {k: v for k, v in r.resonance.items() if not isinstance(v, np.ndarray)},
        "ponderomotive": {k: v for k, v in r.ponderomotive.items() if not isinstance(v, np.ndarray)},
        "piezo": r.piezo,
        "assumptions": r.assumptions,
        "conventions": CONVENTIONS,
        "timings_s": r.timings_s,
    }


def _arrays(r: LLRFResult) -> dict[str, np.ndarray]:
    out = {f"{case}.{k}": np.asarray(v) for case, rec in r.signals.items() for k, v in rec.items()}
    for group in _NPZ_GROUPS:
        out.update({f"{group}.{k}": v for k, v in getattr(r, group).items()
                    if isinstance(v, np.ndarray)})
    return out


def save_result(r: LLRFResult, folder: str | Path) -> list[Path]:
    """Write ``llrf.json`` and ``signals.npz`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / "signals.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, schema=np.array(SCHEMA), **_arrays(r))
    return [write_json(folder / "llrf.json", to_dict(r)), folder / "signals.npz",
            write_json(folder / "cmoc.json", r.cmoc)]


def load_result(folder: str | Path) -> LLRFResult:
    """Read a folder written by :func:`save_result`."""
    folder = Path(folder)
    d = read_json(folder / "llrf.json")
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise InputError(str(folder / "llrf.json"), f"is not a {SCHEMA} file")
    try:
        with np.load(folder / "signals.npz", allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "schema"}
    except NPZ_ERRORS as exc:
        raise InputError(str(folder / "signals.npz"), f"cannot be read: {exc}") from None
    signals: dict[str, dict[str, np.ndarray]] = {}
    groups: dict[str, dict[str, np.ndarray]] = {g: {} for g in _NPZ_GROUPS}
    for key, value in arrays.items():
        head, _, name = key.partition(".")
        (groups[head] if head in groups else signals.setdefault(head, {}))[name] = value
    return LLRFResult(cavity=d["cavity"], operating_point=d["operating_point"], loop=d["loop"],
                      lorentz={**d["lorentz"], "modes": d["lorentz_modes"]},
                      resonance={**d["resonance"], **groups["resonance"]},
                      ponderomotive={**d["ponderomotive"], **groups["ponderomotive"]},
                      cases=d["cases"], piezo=d["piezo"], assumptions=d["assumptions"],
                      tolerances=d["tolerances"], signals=signals, timings_s=d.get("timings_s", {}),
                      cmoc=read_json(folder / "cmoc.json"), operation=d["operation"])
