"""The rom stage: a checked ROM for every actuated support and the spillover model of ``rom.bc``.

Its artifact, :class:`RomSet`, maps each support of :data:`~cavityrom.supports.ACTUATED_SUPPORTS`
to its :class:`~cavityrom.rom.reduction.RomAnalysis` (folder ``rom/<bc>/``) and holds the full ROM
of ``rom.bc`` up to ``control.spillover_fmax_hz`` (``rom/full_rom_<bc>.json``). Every ROM
carries the detuning output row from the detuning stage's Slater vector (upstream ``detuning``),
and the detuning plant of ``rom.bc`` (every driven mode to the same bound, seen by the sensor or
not: ``rom/detuning_plant_<bc>.json``) is what the control stage judges its loops in Hz on.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from .._fork import in_parallel
from ..report import Figure, Section
from ..stage import Stage
from ..supports import ACTUATED_SUPPORTS
from .model import ModalROM
from .reduction import (RomAnalysis, analyse, detuning_plant, spillover_model, spillover_solution,
                        summary_markdown)

__all__ = ["RomSet", "STAGE", "CHECK_FREQUENCIES", "OTHER_CHECK_FREQUENCIES", "MASS_CHECK_MODES"]

#: frequencies of the full FE response check of the controlled support (``rom.bc``)
CHECK_FREQUENCIES = 200
#: ... and of the other supports (`cavityrom rom --bc NAME` checks any support at 200)
OTHER_CHECK_FREQUENCIES = 30
#: n = 0 modes of the fixed-free effective-mass check inside `cavityrom run`
MASS_CHECK_MODES = 60


@dataclass
class RomSet:
    """The rom stage's artifact (see the module docstring)."""

    bc: str
    analyses: dict[str, RomAnalysis]
    full: ModalROM
    detuning_plant: ModalROM | None = None

    @property
    def design(self) -> ModalROM:
        """The design ROM of the controlled support ``bc``."""
        return self.analyses[self.bc].rom

    def save(self, folder: str | Path) -> None:
        folder = Path(folder)
        for bc, analysis in self.analyses.items():
            analysis.save(folder / bc)
        self.full.save(folder / f"full_rom_{self.bc}.json")
        if self.detuning_plant is not None:
            self.detuning_plant.save(folder / f"detuning_plant_{self.bc}.json")

    @classmethod
    def load(cls, folder: str | Path, bc: str) -> "RomSet":
        folder = Path(folder)
        plant = folder / f"detuning_plant_{bc}.json"
        return cls(bc=bc, analyses={s: RomAnalysis.load(folder / s) for s in ACTUATED_SUPPORTS},
                   full=ModalROM.load(folder / f"full_rom_{bc}.json"),
                   detuning_plant=ModalROM.load(plant) if plant.is_file() else None)


def _compute(inputs, part) -> RomSet:
    modes, detuning = inputs["modes"], inputs.get("detuning")
    bc = part.rom.bc

    def spillover():
        solution = spillover_solution(modes, part, bc)
        return (spillover_model(modes, part, bc, detuning=detuning, solution=solution),
                detuning_plant(modes, part, bc, detuning=detuning, solution=solution))

    # each support's ROM and checks, and the spillover models, are independent: one process each
    # (cavityrom._fork; in turn where forking is not safe), the same numbers either way
    jobs = [functools.partial(analyse, modes, part, bc=s,
                              check_frequencies=CHECK_FREQUENCIES if s == bc else OTHER_CHECK_FREQUENCIES,
                              mass_check_modes=MASS_CHECK_MODES, detuning=detuning)
            for s in ACTUATED_SUPPORTS]
    *analyses, (full, plant) = in_parallel(jobs + [spillover], "ROM of each support")
    return RomSet(bc=bc, analyses=dict(zip(ACTUATED_SUPPORTS, analyses)), full=full,
                  detuning_plant=plant)


def _load(folder: Path, inputs) -> RomSet:
    bc = next(p.name[len("full_rom_"):-len(".json")] for p in folder.glob("full_rom_*.json"))
    return RomSet.load(folder, bc)


def _report(roms: RomSet, folder: Path) -> list[Section]:
    return [Section(f"Reduced-order model, {bc}", summary_markdown(a, heading=False),
                    [Figure(folder / bc / name, f"{bc}: {caption}") for caption, name in a.figures()])
            for bc, a in roms.analyses.items()]


STAGE = Stage(name="rom", title="Reduced-order models",
              reads=("rom", "control.spillover_fmax_hz"), upstream=("modes", "detuning"),
              compute=_compute, save=lambda roms, folder: roms.save(folder), load=_load,
              report=_report)
