"""LLRF: the cavity's accelerating mode in baseband, its RF loop and its detuning (numerical core).

Conventions in :mod:`cavityrom.llrf.cavity` (``dV/dt = −(ω½ − iΔω)V + 2ω½V_fwd − ω½R_L I_b``,
Δf = f_cavity − f_rf, linac R/Q, I_b = I₀ e^{−iφ_b}).

Public API (imported on first use: the compiled kernels load numba)
------------------------------------------------------------------
analyse(rf, detuning, roms, control, cfg) -> LLRFResult                  the stage
cmoc_parameters(rom, ...)                                                  CMOC export
CavityParameters(frequency_hz, r_over_q_ohm, loaded_q, active_length_m)
steady_state_voltage / drive_for / forward_power_w / reflected_power_w     steady state, powers
optimal_loaded_q / optimal_detuning_hz                                     matched operation
MechanicalPlant(a, b, c, d), plant_from_modes(...), static_plant(K_L)      the mechanics
simulate(params, plant, T, setpoint, feedforward, beam, ...) -> Signals    sampled time domain
resonance_curve(kappa, x) -> ResonanceCurve                                Lorentz fold-over
operating_points / jacobian / eigenvalues / stability_map                  ponderomotive
sensitivity / predicted_phase_error_deg / margins / default_gains          RF loop analysis
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> the submodule that defines it
_WHERE = {
    "CavityParameters": "cavity",
    "beam_current": "cavity",
    "steady_state_voltage": "cavity",
    "drive_for": "cavity",
    "forward_power_w": "cavity",
    "reflected_power_w": "cavity",
    "optimal_loaded_q": "cavity",
    "optimal_detuning_hz": "cavity",
    "MechanicalPlant": "mechanics",
    "DiscreteMechanics": "mechanics",
    "plant_from_modes": "mechanics",
    "static_plant": "mechanics",
    "discretize": "mechanics",
    "steady_state": "mechanics",
    "MAX_T_OMEGA_HALF": "timestep",
    "RFLoop": "timestep",
    "MechanicalController": "timestep",
    "Signals": "timestep",
    "simulate": "timestep",
    "pulse_tables": "timestep",
    "check_sample_time": "timestep",
    "BISTABILITY_THRESHOLD": "steady",
    "ResonanceCurve": "steady",
    "lorentz_kappa": "steady",
    "cubic_roots": "steady",
    "turning_points": "steady",
    "resonance_curve": "steady",
    "OperatingPoint": "ponderomotive",
    "StabilityMap": "ponderomotive",
    "operating_points": "ponderomotive",
    "jacobian": "ponderomotive",
    "eigenvalues": "ponderomotive",
    "stability_margin": "ponderomotive",
    "stability_map": "ponderomotive",
    "LoopDesign": "feedback",
    "loop_transfer": "feedback",
    "sensitivity": "feedback",
    "open_loop_phase_response_rad": "feedback",
    "predicted_phase_error_deg": "feedback",
    "margins": "feedback",
    "default_gains": "feedback",
    "analyse": "stage",
    "STAGE": "stage",
    "LLRFResult": "study",
    "analyse_llrf": "study",
    "CASES": "study",
    "cmoc_parameters": "cmoc",
    "PiezoPulse": "piezo",
    "fit_piezo_feedforward": "piezo",
    "DetuningSeries": "sources",
    "read_detuning_csv": "sources",
    "SCHEMA": "result",
    "load_result": "result",
    "save_result": "result",
    "to_dict": "result",
    "summary_markdown": "summary",
}

__all__ = list(_WHERE)


def __getattr__(name: str) -> Any:
    """Import the submodule of ``name`` on first use (PEP 562)."""
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
