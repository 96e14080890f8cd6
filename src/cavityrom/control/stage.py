"""The control stage: :func:`design` the controller on a ROM, its files and report section."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import InputError
from ..report import Figure, Section
from ..rom.model import ModalROM
from ..stage import Option, Stage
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


def _check_distinct_frequencies(rom: ModalROM, where: str) -> None:
    """One end sensor cannot observe (nor the observer poles tell apart) two modes of one
    frequency: refuse such a design ROM naming the file, before the design names its poles."""
    import numpy as np

    from .observer import DISTINCT_RELATIVE

    f = rom.frequencies_hz
    order = np.argsort(f)
    gaps = np.diff(f[order]) <= DISTINCT_RELATIVE * f[order][1:]
    if np.any(gaps):
        k = int(np.argmax(gaps))
        i, j = sorted((int(order[k]), int(order[k + 1])))
        raise InputError(f"{where}: frequencies_hz", f"modes {i + 1} and {j + 1} share the frequency "
                                                     f"{f[i]:g} Hz: one end sensor cannot observe "
                                                     "both; keep one of them")


def _check(config, options) -> None:
    """The observer poles against the design ROM's size: the ROM file's when ``--rom`` names
    one, else the size ``rom.modes`` fixes (with ``rom.fmax_hz`` it is known only once the ROM
    is built, where the design checks it); left half-plane, distinct, conjugate pairs."""
    from ..config import MAX_DESIGN_ROM_MODES
    from .observer import poles_from_pairs, validate_poles

    poles = poles_from_pairs(config.control.observer_poles) if config.control.observer_poles else None
    if options.get("rom") is not None and options.get("bc") is not None:
        raise InputError("--bc", "builds the ROMs from the config; --rom gives one: not both")
    if options.get("rom") is not None:
        rom = ModalROM.load(options["rom"], max_modes=MAX_DESIGN_ROM_MODES)
        _check_distinct_frequencies(rom, str(options["rom"]))
        if poles is not None:
            validate_poles(poles, 2 * rom.n_modes)
    elif poles is not None:
        validate_poles(poles, 2 * config.rom.modes if config.rom.fmax_hz <= 0 else poles.size)


def _gamma(value: Any, flag: str) -> float:
    from .lyapunov import check_gamma

    return check_gamma(value, flag)


def _compute(inputs, part, options) -> ControlStudy:
    roms = inputs["rom"]
    return design(roms.design, part, roms.full if options.get("spillover", True) else None,
                  detuning_plant=roms.detuning_plant)


OPTIONS = (
    Option("rom", "design ROM (rom.json) instead of building the ROMs from the config",
           metavar="FILE", given="rom"),
    Option("full_rom", "larger ROM for the spillover check (rom.json), with --rom",
           metavar="FILE", part_of="rom"),
    Option("bc", "build the ROMs from the config for this support (default: rom.bc)",
           metavar="NAME", key="rom.bc"),
    Option("gamma", "velocity feedback gain, N s/m (> 0); default: control.gamma or automatic",
           type=float, metavar="G", key="control.gamma", check=_gamma),
    Option("spillover", "skip the spillover check on the full model", type=bool, default=True,
           flag="--no-spillover"),
)

STAGE = Stage(name="control", title="Controller", reads=("control",), upstream=("rom",),
              compute=_compute, save=lambda study, folder, options: study.save(folder),
              load=lambda folder, inputs: ControlResult.load(folder), report=_report,
              check=_check, options=OPTIONS, command="control",
              help="observer-based Lyapunov controller and closed loop")
