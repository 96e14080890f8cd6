"""The registry of sweep outputs: named numbers of a sample, each declaring the stages it needs.

An :class:`Output` names the registry stages it reads (``needs``) and computes a flat
``{column: number or None}`` from their artifacts and the sample's config. A sample runs only the
stages its outputs need (:func:`stages_needed`) through the scripting API (:data:`STEPS`), each
step getting the :class:`~cavityrom.stage.ConfigPart` its registry stage declares. A new output is
a few lines: a function of ``(artifacts, config)`` and one :class:`Output` in :data:`OUTPUTS`.

Columns end in their unit (``_hz``, ``_db``, ``_kg``); ``None`` means "not found among the
computed modes" (e.g. no torsional mode within ``modes.count``) and is an empty CSV cell.

Examples
--------
>>> stages_needed(["lowest"])
('geometry', 'modes')
>>> stages_needed(["attenuation"])
('geometry', 'modes', 'rom', 'control')
>>> stages_needed(["lorentz"])
('geometry', 'modes', 'rf', 'detuning')
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

__all__ = ["Output", "OUTPUTS", "DEFAULT_OUTPUTS", "STEPS", "stages_needed", "check_outputs",
           "LOWEST_FAMILIES", "OPTIONAL_UPSTREAM"]

#: harmonic -> the families whose lowest frequency the ``lowest`` output reports
LOWEST_FAMILIES = {0: ("longitudinal", "torsional"), 1: ("bending",)}


@dataclass(frozen=True)
class Output:
    """One named sweep output.

    Attributes
    ----------
    name : str
        Name for ``--outputs``.
    needs : tuple of str
        Registry stages whose artifacts :attr:`compute` reads (their upstream run too).
    compute : callable
        ``compute(artifacts, config) -> {column: float or None}``.
    help : str
        One line for ``--help`` and the README.
    """

    name: str
    needs: tuple[str, ...]
    compute: Callable[[Mapping[str, Any], Any], dict[str, float | None]]
    help: str


def _lowest(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    modes = artifacts["modes"]
    row: dict[str, float | None] = {}
    for bc in config.modes.supports:
        for n in config.modes.harmonics:
            for fam in LOWEST_FAMILIES.get(n, ()):
                f = [m.frequency_hz for m in modes.select(bc=bc, harmonic=n, family=fam)]
                row[f"f_{fam}_{bc}_hz"] = float(min(f)) if f else None
    return row


def _mass(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    return {"mass_kg": float(artifacts["geometry"].mass_kg)}


def _rom(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    rom = artifacts["rom"]
    return {f"rom_f{i + 1}_{rom.bc}_hz": float(f) for i, f in enumerate(rom.frequencies_hz)}


def _attenuation(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    study = artifacts["control"]
    att = [float(a) for a in study.attenuation_modes_db]
    row: dict[str, float | None] = {f"attenuation_mode{i + 1}_db": a for i, a in enumerate(att)}
    row["attenuation_min_db"] = min(att) if att else None
    return row


def _stiffness(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    return {"axial_stiffness_kn_per_mm": artifacts["detuning"].axial_stiffness_n_per_m * 1e-6}


def _tuning(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    return {"tuning_sensitivity_khz_per_mm": artifacts["detuning"].tuning_sensitivity_hz_per_m * 1e-6}


def _lorentz(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    kl = artifacts["detuning"].lorentz_coefficient_hz_per_mv_m2
    names = {"both-clamped": "both_clamped", "one-free": "one_free", "end-spring": "end_spring"}
    return {f"lorentz_{col}_hz_per_mv_m2": float(kl[key]) for key, col in names.items() if key in kl}


def _pressure(artifacts: Mapping[str, Any], config: Any) -> dict[str, float | None]:
    return {"pressure_sensitivity_hz_per_mbar": artifacts["detuning"].pressure_sensitivity_hz_per_mbar}


#: every output, by name
OUTPUTS: dict[str, Output] = {o.name: o for o in (
    Output("lowest", ("modes",), _lowest,
           "lowest frequency per support and family: longitudinal, torsional (n = 0), bending (n = 1)"),
    Output("mass", ("geometry",), _mass, "cavity mass (mesh, at material.density_kg_m3)"),
    Output("rom", ("rom",), _rom, "the design ROM's frequencies (support rom.bc, rom.modes modes)"),
    Output("attenuation", ("control",), _attenuation,
           "closed-loop attenuation of each ROM mode's resonance and the smallest (dB)"),
    Output("stiffness", ("detuning",), _stiffness,
           "axial stiffness (kN/mm): equal and opposite end forces, one end clamped"),
    Output("tuning", ("detuning",), _tuning, "tuning sensitivity df/dL of the pi mode (kHz/mm)"),
    Output("lorentz", ("detuning",), _lorentz,
           "Lorentz-force detuning K_L (Hz/(MV/m)^2): both ends clamped, one end free, and at "
           "supports.end_spring_n_per_m when supports.end_spring is on"),
    Output("pressure", ("detuning",), _pressure,
           "helium-pressure sensitivity df/dp (Hz/mbar): 1 mbar on the outer wall, ends clamped"),
)}

#: outputs when ``--outputs`` is not given
DEFAULT_OUTPUTS = ("lowest", "mass")


def check_outputs(names: Sequence[str], parameter: str = "--outputs") -> tuple[str, ...]:
    """``names`` (default: :data:`DEFAULT_OUTPUTS`) if all are known, without repeats."""
    names = tuple(dict.fromkeys(names)) or DEFAULT_OUTPUTS
    for name in names:
        if name not in OUTPUTS:
            raise InputError(parameter, f"unknown output {name!r}; allowed: {', '.join(OUTPUTS)}")
    return names


#: upstream stages of the registry that a sweep step uses only when another output asks for
#: them: the design ROM's frequencies and the controller do not depend on the ROM's detuning
#: row, so a ``rom`` or ``attenuation`` sample does not solve the RF mode
OPTIONAL_UPSTREAM: dict[str, tuple[str, ...]] = {"rom": ("detuning",)}


def stages_needed(names: Sequence[str]) -> tuple[str, ...]:
    """Registry stages the outputs need, their upstream included (less
    :data:`OPTIONAL_UPSTREAM`), in registry order."""
    from ..registry import STAGES

    wanted = {s for name in names for s in OUTPUTS[name].needs}
    for st in reversed(STAGES):  # downstream first: add each wanted stage's upstream
        if st.name in wanted:
            wanted |= set(st.upstream) - set(OPTIONAL_UPSTREAM.get(st.name, ()))
    return tuple(st.name for st in STAGES if st.name in wanted)


# ---------------------------------------------------------------------------- steps
def _modes_step(inputs: Mapping[str, Any], part: Any, solve: bool = True) -> Any:
    from .. import fem

    return fem.solve(inputs["geometry"], part) if solve else fem.operators(inputs["geometry"], part)


def _rom_step(inputs: Mapping[str, Any], part: Any) -> Any:
    from .. import rom

    return rom.reduce(inputs["modes"], part, detuning=inputs.get("detuning"))


def _rf_step(inputs: Mapping[str, Any], part: Any) -> Any:
    from .. import rf

    return rf.analyse(inputs["geometry"], part)


def _detuning_step(inputs: Mapping[str, Any], part: Any) -> Any:
    from .. import detuning

    # the static figures and Slater's vector; no re-solve check (a verification, not an output)
    return detuning.analyse(inputs["modes"], inputs["rf"], part, slater_check=False)


def _control_step(inputs: Mapping[str, Any], part: Any) -> Any:
    from .. import control

    return control.design(inputs["rom"], part)


def _geometry_step(inputs: Mapping[str, Any], part: Any) -> Any:
    from .. import geometry

    return geometry.build(part)


#: stage name -> ``step(inputs, part) -> artifact``: the scripting API call of that stage as a
#: sweep sample needs it (the design ROM of ``rom.bc`` alone, the controller without spillover,
#: the detuning figures without the re-solve check)
STEPS: dict[str, Callable[..., Any]] = {"geometry": _geometry_step, "modes": _modes_step,
                                        "rf": _rf_step, "detuning": _detuning_step,
                                        "rom": _rom_step, "control": _control_step}
