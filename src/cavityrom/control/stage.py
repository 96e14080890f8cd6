"""The control stage: :func:`design` the controller on a ROM, its files and report section."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..report import Figure, Section
from ..rom.model import ModalROM
from ..stage import Stage
from .result import ControlResult, figures_of, summary_markdown
from .study import ControlStudy, run_control_study

__all__ = ["design", "STAGE"]


def design(rom: ModalROM, config: Any, full_rom: ModalROM | None = None,
           gamma: float | None = None, detuning_plant: ModalROM | None = None) -> ControlStudy:
    """Design, analyse and simulate the observer-based Lyapunov controller on ``rom``.

    Parameters
    ----------
    rom : ModalROM
        The design ROM (:func:`cavityrom.rom.reduce`).
    config : Config or ConfigPart
        Reads ``control`` (gain or attenuation target, observer, noise, simulation, spillover).
    full_rom : ModalROM, optional
        A larger ROM of the same support for the spillover check
        (:func:`cavityrom.rom.spillover_model`).
    gamma : float, optional
        Velocity-feedback gain (N s/m) overriding ``control.gamma``.
    detuning_plant : ModalROM, optional
        Every driven mode of the support with the detuning row
        (:func:`cavityrom.rom.detuning_plant`): the loops' detuning is computed around it.

    Returns
    -------
    ControlStudy
        ``.design`` (gains, observer), ``.attenuation_modes_db``, ..., ``.save(folder)``.
    """
    return run_control_study(rom, config.control, full_rom, gamma=gamma, detuning_plant=detuning_plant)


def _report(result: Any, folder: Path) -> list[Section]:
    return [Section(f"Controller, closed loop and spillover ({result.design.rom.bc})",
                    summary_markdown(result, heading=False),
                    [Figure(folder / name, caption) for caption, name in figures_of(result.analysis)])]


STAGE = Stage(name="control", title="Controller", reads=("control",), upstream=("rom",),
              compute=lambda inputs, part: design(inputs["rom"].design, part, inputs["rom"].full,
                                                  detuning_plant=inputs["rom"].detuning_plant),
              save=lambda study, folder: study.save(folder),
              load=lambda folder, inputs: ControlResult.load(folder), report=_report)
