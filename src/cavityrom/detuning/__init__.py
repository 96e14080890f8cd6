"""Detuning stage: how many Hz the tuner, the Lorentz force, the helium pressure and every
mechanical mode move the π mode (issue 13).

Public API
----------
analyse(modes, rf, cfg) -> DetuningResult            the stage (``cr.detuning.analyse``)
analyse_detuning(modal, rf, k_end, slater_check)     the same from artifacts and a stiffness
wall_operators(system, rf) -> WallOperators          Slater's vector g, Lorentz and helium loads
slater_vs_resolve(...)                               direct re-solve on the moved vacuum mesh
save_outputs(result, folder), load_result(folder)    detuning.json, slater.npz, figures, summary

Examples
--------
>>> from cavityrom.detuning import SCHEMA
>>> SCHEMA
'cavityrom.detuning/1'
"""

from .analysis import (
    HELIUM_PRESSURE_PA,
    K_END_RANGE_N_PER_M,
    DetuningResult,
    WallOperators,
    analyse_detuning,
    higher_harmonic_check,
    mode_detuning,
    wall_operators,
)
from .resolve import extend_into_vacuum, resolved_frequency, slater_vs_resolve
from .result import SCHEMA, load_result, save_result, to_dict
from .stage import STAGE, analyse, end_spring, save_outputs
from .summary import summary_markdown

__all__ = [
    "analyse", "save_outputs", "end_spring", "STAGE", "analyse_detuning", "DetuningResult",
    "WallOperators", "wall_operators", "higher_harmonic_check", "mode_detuning",
    "slater_vs_resolve", "extend_into_vacuum", "resolved_frequency", "SCHEMA", "load_result",
    "save_result", "to_dict", "summary_markdown", "HELIUM_PRESSURE_PA", "K_END_RANGE_N_PER_M",
]
