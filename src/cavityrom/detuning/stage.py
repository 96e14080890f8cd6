"""The detuning stage: Slater's theorem on the FE wall displacement, its files and report section.

Reads ``supports`` (the elastic end support, for the K_L at that stiffness); upstream ``modes``
(the n = 0 operators and mode shapes) and ``rf`` (the π mode at Eacc = 1 MV/m and the assumed
``rf.loaded_q``, which the rf artifact carries).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from .._io import write_text
from ..errors import InputError
from ..fem.springs import configured_spring
from ..report import Figure, Section
from ..stage import Option, Output, Stage
from .analysis import DetuningResult, analyse_detuning
from .figures import figure_captions, write_figures
from .resolve import MAX_AMPLITUDES, check_amplitudes
from .result import load_result, save_result
from .summary import summary_markdown

__all__ = ["analyse", "save_outputs", "end_spring", "STAGE", "STAGE_CHECK_AMPLITUDES_M"]

logger = logging.getLogger(__name__)

#: the stage's Slater check: one amplitude (m of peak wall displacement) per case, one-sided
#: (2 RF solves, within the 10 s budget); ``cavityrom detuning`` sweeps 1e-6 ... 1e-3 m with
#: central differences for the linear range
STAGE_CHECK_AMPLITUDES_M = (1e-5,)


def end_spring(config: Any) -> float | None:
    """``supports.end_spring_n_per_m`` when ``supports.end_spring`` is on, else None (validated;
    :func:`cavityrom.fem.springs.configured_spring`)."""
    return configured_spring(config)


def analyse(modes: Any, rf: Any, config: Any, slater_check: bool = True,
            amplitudes: tuple[float, ...] = STAGE_CHECK_AMPLITUDES_M,
            central: bool = False) -> DetuningResult:
    """Detuning figures of the cavity: ``cr.detuning.analyse(modes, rf, cfg)``.

    Parameters
    ----------
    modes : ModalResult
        From :func:`cavityrom.fem.solve` (n = 0 system and shapes).
    rf : RFResult
        From :func:`cavityrom.rf.analyse`; ``None`` raises :class:`InputError` naming ``rf``.
    config : Config or ConfigPart
        Reads ``supports``.
    slater_check : bool
        Re-solve the π mode on the moved vacuum mesh (tuner stretch and Lorentz load).
    amplitudes : tuple of float
        Peak wall displacements (m) of that check.
    central : bool
        Central differences in that check (two re-solves per amplitude) instead of one-sided.

    Returns
    -------
    DetuningResult
    """
    return analyse_detuning(modes, rf, k_end=end_spring(config), slater_check=slater_check,
                            check_amplitudes=amplitudes, check_central=central)


def save_outputs(result: DetuningResult, folder: str | Path, figures: bool = True) -> list[Path]:
    """``detuning.json``, ``slater.npz``, the figures and ``summary.md``."""
    folder = Path(folder)
    paths = save_result(result, folder)
    if figures:
        paths += write_figures(result, folder)
    paths.append(write_text(folder / "summary.md", summary_markdown(result)))
    logger.info("detuning written to %s", folder)
    return paths


def _report(result: DetuningResult, folder: Path) -> list[Section]:
    return [Section("Detuning of the pi mode (Slater on the FE wall displacement)",
                    summary_markdown(result, heading=False),
                    [Figure(folder / name, caption) for caption, name in figure_captions(result)])]


def parse_amplitudes(text: Any, flag: str = "--amplitudes") -> tuple[float, ...]:
    """``--amplitudes 1e-6,1e-5``: peak wall displacements (m) of the Slater check
    (:func:`cavityrom.detuning.resolve.check_amplitudes`: few, distinct, in range)."""
    if not isinstance(text, str):
        return check_amplitudes(tuple(text), flag)
    items = [v for v in text.split(",") if v.strip()]
    if len(items) > MAX_AMPLITUDES:  # refused before the values are read
        return check_amplitudes(items, flag)
    try:
        values = tuple(float(v) for v in items)
    except ValueError:
        raise InputError(flag, f"must be numbers separated by commas, got {text[:80]!r}") from None
    return check_amplitudes(values, flag)


def _check(config, options) -> None:
    end_spring(config)


def _compute(inputs, part, options) -> DetuningResult:
    return analyse(inputs["modes"], inputs["rf"], part, slater_check=options["check"],
                   amplitudes=options["amplitudes"], central=options["central"])


OPTIONS = (
    Option("modes", "a modes stage folder (default: solve the modes of the config)",
           metavar="DIR", given="modes"),
    Option("rf", "an rf stage folder with rf.json and fields.npz (default: solve the pi mode)",
           metavar="DIR", given="rf"),
    Option("amplitudes", "peak wall displacements (m) of the Slater re-solve check",
           metavar="A,B,...", default=STAGE_CHECK_AMPLITUDES_M, check=parse_amplitudes),
    Option("central", "central differences in the Slater check (two re-solves per amplitude)",
           type=bool, default=False),
    Option("check", "skip the Slater re-solve check", type=bool, default=True, flag="--no-check"),
    Option("figures", "skip the PNG figures", type=bool, default=True, flag="--no-figures"),
)

#: a study's sample: the static figures and Slater's vector (no re-solve check, no figures) on
#: the operators of the modes stage
STATICS_ONLY = {"modes": {"solve": False}, "detuning": {"check": False, "figures": False}}
_KL_COLUMNS = {"both-clamped": "both_clamped", "one-free": "one_free", "end-spring": "end_spring"}

OUTPUTS = (
    Output("stiffness", STATICS_ONLY,
           lambda a, c: {"axial_stiffness_kn_per_mm": a["detuning"].axial_stiffness_n_per_m * 1e-6},
           "axial stiffness (kN/mm): equal and opposite end forces, one end clamped"),
    Output("tuning", STATICS_ONLY,
           lambda a, c: {"tuning_sensitivity_khz_per_mm":
                         a["detuning"].tuning_sensitivity_hz_per_m * 1e-6},
           "tuning sensitivity df/dL of the pi mode (kHz/mm)"),
    Output("lorentz", STATICS_ONLY,
           lambda a, c: {f"lorentz_{col}_hz_per_mv_m2": float(kl[key])
                         for kl in [a["detuning"].lorentz_coefficient_hz_per_mv_m2]
                         for key, col in _KL_COLUMNS.items() if key in kl},
           "Lorentz-force detuning K_L (Hz/(MV/m)^2): both ends clamped, one end free, and at "
           "supports.end_spring_n_per_m when supports.end_spring is on"),
    Output("pressure", STATICS_ONLY,
           lambda a, c: {"pressure_sensitivity_hz_per_mbar":
                         a["detuning"].pressure_sensitivity_hz_per_mbar},
           "helium-pressure sensitivity df/dp (Hz/mbar): 1 mbar on the outer wall, ends clamped"),
)


STAGE = Stage(name="detuning", title="Detuning", reads=("supports",), upstream=("modes", "rf"),
              compute=_compute,
              save=lambda result, folder, options: save_outputs(result, folder,
                                                                figures=options.get("figures", True)),
              load=lambda folder, inputs: load_result(folder), report=_report, check=_check,
              options=OPTIONS, command="detuning",
              help="detuning of the pi mode: df/dL, stiffness, K_L, df/dp, per-mode Hz",
              outputs=OUTPUTS)
