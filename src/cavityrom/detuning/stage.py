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
from ..fem.springs import configured_spring
from ..report import Figure, Section
from ..stage import Stage
from .analysis import DetuningResult, analyse_detuning
from .figures import figure_captions, write_figures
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


def _check(part) -> None:
    end_spring(part)


STAGE = Stage(name="detuning", title="Detuning", reads=("supports",), upstream=("modes", "rf"),
              compute=lambda inputs, part: analyse(inputs["modes"], inputs["rf"], part),
              save=save_outputs, load=lambda folder, inputs: load_result(folder), report=_report,
              check=_check)
