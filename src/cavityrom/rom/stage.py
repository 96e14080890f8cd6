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
from typing import Any

from ..errors import InputError
from ..executor import current
from ..report import Figure, Section
from ..stage import Option, Output, Stage, copy_stage_files
from ..supports import ACTUATED_SUPPORTS
from .model import ModalROM
from .reduction import RomAnalysis, analyse, detuning_plant, spillover_model, spillover_solution, summary_markdown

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
    full: ModalROM | None
    detuning_plant: ModalROM | None = None
    given_design: ModalROM | None = None

    @property
    def design(self) -> ModalROM:
        """The design ROM of the controlled support ``bc`` (or the one a user gave)."""
        if self.given_design is not None:
            return self.given_design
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


def _compute(inputs, part, options) -> RomSet:
    modes, detuning = inputs["modes"], inputs.get("detuning")
    bc = part.rom.bc
    if options.get("scope") == "design":   # a study's sample: the design ROM alone, unchecked
        from .reduction import reduce

        return RomSet(bc=bc, analyses={}, full=None, given_design=reduce(modes, part, detuning=detuning))
    check_bc = options.get("check_frequencies", CHECK_FREQUENCIES)

    def spillover():
        solution = spillover_solution(modes, part, bc)
        return (spillover_model(modes, part, bc, detuning=detuning, solution=solution),
                detuning_plant(modes, part, bc, detuning=detuning, solution=solution))

    # each support's ROM and checks, and the spillover models, are independent: one process each
    # (the run's executor, cavityrom.executor; in turn when serial), the same numbers either way
    jobs = [functools.partial(analyse, modes, part, bc=s,
                              check_frequencies=check_bc if s == bc else OTHER_CHECK_FREQUENCIES,
                              mass_check_modes=MASS_CHECK_MODES, detuning=detuning)
            for s in ACTUATED_SUPPORTS]
    *analyses, (full, plant) = current().map(jobs + [spillover], "ROM of each support")
    return RomSet(bc=bc, analyses=dict(zip(ACTUATED_SUPPORTS, analyses)), full=full,
                  detuning_plant=plant)


def _load(folder: Path, inputs) -> RomSet:
    bc = next(p.name[len("full_rom_"):-len(".json")] for p in folder.glob("full_rom_*.json"))
    return RomSet.load(folder, bc)


def _report(roms: RomSet, folder: Path) -> list[Section]:
    return [Section(f"Reduced-order model, {bc}", summary_markdown(a, heading=False),
                    [Figure(folder / bc / name, f"{bc}: {caption}") for caption, name in a.figures()])
            for bc, a in roms.analyses.items()]


#: the most frequencies of the full FE response check (one direct solve each, 0.1 s)
MAX_CHECK_FREQUENCIES = 5000


def _check_frequencies(value: Any, flag: str) -> int:
    if not 0 <= int(value) <= MAX_CHECK_FREQUENCIES:
        raise InputError(flag, f"must be an integer in [0, {MAX_CHECK_FREQUENCIES}], got {value}")
    return int(value)


def _check(config, options) -> None:
    if options.get("modes") is not None and options.get("fmax") is not None:
        raise InputError("--modes", "give the number of modes or --fmax, not both")


def _estimate(config, options):
    from ..geometry.budget import estimate_work

    extra = ("support ROMs",) + (("response check",) if options.get("check_frequencies", 1) else ())
    return estimate_work(config, extra=extra, label="rom")


def _export(roms: RomSet, folder: Path, out: Path, config, options) -> None:
    """``cavityrom rom``: the files of the ROM of ``rom.bc`` (``--bc``)."""
    copy_stage_files(folder, out, roms.bc)


def _given(path: Path, config, options) -> RomSet:
    """A design ROM file a user names (``control --rom FILE``, with ``--full-rom FILE``)."""
    from ..config import MAX_DESIGN_ROM_MODES
    from .model import MAX_ROM_MODES

    if not path.is_file():
        raise InputError(str(path), "is not a file (a rom.json of `cavityrom rom`)")
    rom = ModalROM.load(path, max_modes=MAX_DESIGN_ROM_MODES)
    full = None
    if options.get("full_rom") is not None:
        full_path = Path(options["full_rom"])
        if not full_path.is_file():
            raise InputError("--full-rom", f"no such file: {full_path}")
        full = ModalROM.load(full_path, max_modes=MAX_ROM_MODES)
        if full.bc != rom.bc:
            raise InputError("--full-rom", f"support {full.bc!r} differs from the design ROM's "
                                           f"{rom.bc!r}")
    return RomSet(bc=rom.bc, analyses={}, full=full, given_design=rom)


OPTIONS = (
    Option("bc", f"support ({', '.join(ACTUATED_SUPPORTS)}; default: rom.bc)", metavar="NAME",
           key="rom.bc"),
    Option("modes", "keep K longitudinal modes (default: rom.modes)", type=int, metavar="K",
           key="rom.modes", sets=(("rom.fmax_hz", 0.0),)),
    Option("fmax", "keep the longitudinal modes up to HZ", type=float, metavar="HZ",
           key="rom.fmax_hz"),
    Option("normalisation", "mass (M = I) or sensor (c = [1 ... 1], eq. 30); default: "
           "rom.normalisation", key="rom.normalisation"),
    Option("keep", "which longitudinal modes: all, driven, observed or driven-observed "
           "(default: rom.keep)", key="rom.keep"),
    Option("no_static_correction", "no residual-flexibility feedthrough", type=bool,
           sets=(("rom.static_correction", False),)),
    Option("check_frequencies", "frequencies of the ROM vs full FE check of --bc (0 = skip)",
           type=int, default=CHECK_FREQUENCIES, metavar="N", check=_check_frequencies),
    Option("scope", "all: every actuated support's checked ROM, the spillover model and the "
           "detuning plant; design: the design ROM of rom.bc alone (a study's sample)",
           default="all", choices=("all", "design"), cli=False),
)

#: a study's sample: the operators of the modes stage and the design ROM of rom.bc alone
DESIGN_ROM_ONLY = {"modes": {"solve": False}, "rom": {"scope": "design"}}


def _rom_output(artifacts, config) -> dict:
    rom = artifacts["rom"].design
    return {f"rom_f{i + 1}_{rom.bc}_hz": float(f) for i, f in enumerate(rom.frequencies_hz)}


OUTPUTS = (Output("rom", DESIGN_ROM_ONLY, _rom_output,
                  "the design ROM's frequencies (support rom.bc, rom.modes modes)"),)


STAGE = Stage(name="rom", title="Reduced-order models",
              reads=("rom", "control.spillover_fmax_hz"), upstream=("modes",),
              optional_upstream=("detuning",),
              compute=_compute, save=lambda roms, folder, options: roms.save(folder), load=_load,
              report=_report, check=_check, estimate=_estimate, options=OPTIONS, export=_export,
              given=_given, command="rom", help="reduced-order model of the longitudinal modes",
              outputs=OUTPUTS)
