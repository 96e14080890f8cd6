"""The whole control study on one ROM: design, closed loops, simulations, spillover, files.

:func:`run_control_study` is what ``cavityrom control`` (and ``cavityrom run``) call;
:meth:`ControlStudy.write` writes ``design.json``, ``response.csv``, ``summary.md`` and the
figures into a folder.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0],
...                modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.7], c=[0.35])
>>> st = run_control_study(rom)
>>> bool(st.attenuation_modes_db[0] > 20)
True
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import to_jsonable, write_text
from .._progress import timed
from ..config import ControlConfig
from ..errors import InputError, SolverError
from ..rom.model import ModalROM
from ..stage import section_dict
from .closed_loop import (
    ClosedLoop,
    attenuation_db,
    full_state_loop,
    open_loop,
)
from .design import ControllerDesign, design_controller, kept_modes
from .detuning import detuning_summary
from .disturbance import LINE_PHASES_RAD, MEASURED_LINES_HZ, microphonic_force
from .result import DETUNING_FIGURE, FIGURES, ControlResult, summary_markdown
from .simulation import (
    ActuatorDemand,
    Response,
    actuator_demand,
    auto_duration,
    simulate,
    simulated_attenuation_db,
    time_grid,
)
from .spillover import SpilloverResult, spillover_check

logger = logging.getLogger(__name__)

__all__ = ["ControlStudy", "run_control_study"]

#: initial condition: every mode displaced so that its share of the end displacement is 1 µm
INITIAL_END_DISPLACEMENT_M = 1e-6


@dataclass
class ControlStudy:
    """Everything the control stage computed (see the module docstring)."""

    design: ControllerDesign
    config: ControlConfig
    open_loop: ClosedLoop
    closed_loop: ClosedLoop
    full_state: ClosedLoop
    attenuation_modes_db: np.ndarray
    attenuation_modes_full_state_db: np.ndarray
    attenuation_modes_simulated_db: np.ndarray
    attenuation_lines_db: np.ndarray
    disturbance: dict[str, Response]
    initial: dict[str, Response]
    demand: dict[str, ActuatorDemand]
    spillover: SpilloverResult | None
    full_rom: ModalROM | None
    full_closed_loop: ClosedLoop | None
    notes: list[str] = field(default_factory=list)
    detuning: dict[str, Any] | None = None
    #: (plant, open loop, closed loop) the detuning figures were computed on
    detuning_loops: tuple[ModalROM, ClosedLoop, ClosedLoop] | None = None

    @property
    def rom(self) -> ModalROM:
        return self.design.rom

    def analysis_dict(self) -> dict[str, Any]:
        """Blocks added to ``design.json`` next to the design itself."""
        fk = self.rom.frequencies_hz
        cl = self.closed_loop
        out: dict[str, Any] = {
            "closed_loop_poles_design": {"re": cl.poles().real, "im": cl.poles().imag},
            "closed_loop_design": {"stable": cl.is_stable,
                                   "spectral_abscissa_per_s": cl.spectral_abscissa,
                                   "min_damping_ratio": cl.min_damping_ratio},
            "attenuation_db": {
                "modes": [{"mode": i + 1, "frequency_hz": float(fk[i]),
                           "frequency_response": float(self.attenuation_modes_db[i]),
                           "steady_state_simulation": float(self.attenuation_modes_simulated_db[i]),
                           "full_state_feedback": float(self.attenuation_modes_full_state_db[i])}
                          for i in range(fk.size)],
                "measured_lines": [{"frequency_hz": float(f), "design_rom": float(a)}
                                   for f, a in zip(MEASURED_LINES_HZ, self.attenuation_lines_db)],
                "definition": "20 log10(|y_open| / |y_closed|), end displacement per unit "
                              "disturbance force entering through b; > 0 dB = quieter",
            },
            "disturbance": {"lines_hz": MEASURED_LINES_HZ, "phases_rad": LINE_PHASES_RAD,
                            "amplitude_n_each": self.config.disturbance_force_n,
                            "enters": "as the tuner force: axial forces at the ends, modal force b d(t)",
                            "source": "paper Section 5, Figure 4 (TRIUMF nine-cell cavity)"},
            "actuator_demand": {k: v.to_dict() for k, v in self.demand.items()},
            "simulation": {"duration_s": float(self.disturbance["open"].t[-1]),
                           "samples": int(self.disturbance["open"].t.size),
                           "initial_end_displacement_per_mode_m": INITIAL_END_DISPLACEMENT_M},
            "spillover": None if self.spillover is None else self.spillover.to_dict(),
            "notes": self.notes,
            "config": {"control": section_dict(self.config)},
        }
        if self.detuning is not None:
            out["detuning_hz"] = self.detuning
        if self.full_closed_loop is not None and self.spillover is not None:
            out["closed_loop_poles_full"] = out["spillover"]["closed_loop_poles_full"]
            full_lines = self.spillover.design.attenuation_lines_db
            full_modes = self.spillover.design.attenuation_modes_db
            for j, row in enumerate(out["attenuation_db"]["measured_lines"]):
                row["full_model"] = float(full_lines[j]) if full_lines else None
            for i, row in enumerate(out["attenuation_db"]["modes"]):
                row["full_model"] = float(full_modes[i]) if full_modes else None
        return out

    # ---------------------------------------------------------------- files
    def response_csv(self) -> str:
        r = self.disturbance
        cols = {"t_s": r["open"].t, "d_n": r["open"].d, "y_open_m": r["open"].y,
                "y_closed_m": r["closed"].y, "u_closed_n": r["closed"].u,
                "stroke_closed_m": r["closed"].stroke}
        if "full_closed" in r:
            cols["y_full_open_m"] = r["full_open"].y
            cols["y_full_closed_m"] = r["full_closed"].y
            cols["u_full_closed_n"] = r["full_closed"].u
        cols["y_ic_open_m"] = self.initial["open"].y
        cols["y_ic_closed_m"] = self.initial["closed"].y
        cols["u_ic_closed_n"] = self.initial["closed"].u
        buf = io.StringIO()
        np.savetxt(buf, np.column_stack(list(cols.values())), delimiter=",",
                   header=",".join(cols), comments="", fmt="%.9e")
        return buf.getvalue()

    @property
    def analysis(self) -> dict[str, Any]:
        """:meth:`analysis_dict` as written to ``design.json`` (non-finite numbers as None)."""
        return to_jsonable(self.analysis_dict())

    def summary_md(self) -> str:
        return summary_markdown(self)

    def result(self) -> ControlResult:
        """The design and its analysis (what :meth:`save` writes to ``design.json``)."""
        return ControlResult(self.design, self.analysis)

    def save(self, out: str | Path) -> list[Path]:
        """Write design.json, response.csv, summary.md and the figures into ``out``."""
        from ..executor import current
        from .curves import detuning_spectrum, frequency_curves
        from .figures import plot_detuning_spectrum, write_frequency_figures, write_time_figures

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [self.design.save(out / "design.json", extra=self.analysis),
                 write_text(out / "response.csv", self.response_csv())]
        # each job computes its curves (the root locus: 82 eigenvalue solves) in its own process
        jobs = [lambda: write_time_figures(self, out),
                lambda: write_frequency_figures(frequency_curves(self), out)]
        if self.detuning is not None:
            jobs.append(lambda: [plot_detuning_spectrum(detuning_spectrum(self), out / DETUNING_FIGURE[1])])
        with timed(logger, "control figures"):   # independent figures: one process each
            for part in current().map(jobs, "control figures", local=True):
                paths += part
        paths.append(write_text(out / "summary.md", summary_markdown(self)))
        return paths

    write = save


FIGURE_NAMES = tuple(name for _, name in FIGURES)


def _initial_state(rom: ModalROM) -> np.ndarray:
    c = np.where(rom.c != 0, rom.c, 1.0)
    return np.concatenate([INITIAL_END_DISPLACEMENT_M / c * (rom.c != 0), np.zeros(rom.n_modes)])


def _detuning_loops(design, rom: ModalROM, ol: ClosedLoop, cl: ClosedLoop,
                    plant: ModalROM | None, notes: list[str]) -> tuple:
    """(plant, open loop, closed loop) for the detuning figures: the detuning plant when it has
    the detuning row, matches the support and the closed loop around it is stable."""
    if plant is None or not plant.has_detuning:
        return rom, ol, cl
    if plant.bc != rom.bc:
        raise InputError("detuning_plant", f"support {plant.bc!r} differs from the design ROM's {rom.bc!r}")
    closed = design.closed_loop(plant)
    if not closed.is_stable:
        notes.append("the designed loop is unstable around the detuning plant: detuning on the design ROM")
        return rom, ol, cl
    return plant, open_loop(plant), closed


def _plant_text(plant: ModalROM, rom: ModalROM) -> str:
    if plant is rom:
        return (f"the design ROM ({rom.n_modes} modes the end sensor sees, static correction for "
                "the others)")
    unseen = sum(1 for m in plant.mode_info if not m.get("observed", True))
    return (f"the designed controller closed around the detuning plant: {plant.n_modes} driven "
            f"longitudinal modes up to {plant.frequencies_hz.max():.0f} Hz, {unseen} of them unseen "
            "by the end sensor, with static correction")


def run_control_study(rom: ModalROM, cfg: ControlConfig | None = None,
                      full_rom: ModalROM | None = None, gamma: float | None = None,
                      detuning_plant: ModalROM | None = None) -> ControlStudy:
    """Design on ``rom``, analyse, simulate and (with ``full_rom``) check spillover.

    The detuning (Hz) of the open and the closed loop is computed with the designed controller
    closed around ``detuning_plant`` when given (:func:`cavityrom.rom.detuning_plant`: every
    driven mode, seen by the sensor or not), else around ``rom``.

    Raises
    ------
    InputError
        Bad ROM or settings (see :func:`~cavityrom.control.design.design_controller`).
    SolverError
        A given gain that destabilises the loop on the design ROM itself.
    """
    cfg = ControlConfig() if cfg is None else cfg
    notes: list[str] = []
    with timed(logger, "control design"):
        design = design_controller(rom, cfg, gamma)
    ol, cl, fs = design.open_loop(), design.closed_loop(), design.full_state_loop()
    if not cl.is_stable:
        raise SolverError(f"the observer-based loop is unstable on the design ROM (gamma = {design.gamma:.6g} "
                          f"N s/m, growth rate {cl.spectral_abscissa:.4g} 1/s): the ROM's static-correction "
                          "feedthrough breaks the separation principle; use a smaller control.gamma or 0 "
                          "(automatic)")
    fk = rom.frequencies_hz
    att = attenuation_db(ol, cl, fk)
    att_fs = attenuation_db(ol, fs, fk)
    att_lines = attenuation_db(ol, cl, MEASURED_LINES_HZ)
    with timed(logger, "steady-state simulations at the mode frequencies"):
        att_sim = np.array([simulated_attenuation_db(ol, cl, f) for f in fk])

    rates = rom.damping_ratio * rom.omega
    decay = float(rates.min()) if np.all(rates > 0) else -cl.spectral_abscissa
    lowest = float(min(MEASURED_LINES_HZ.min(), fk.min()))
    duration = cfg.duration_s if cfg.duration_s > 0 else auto_duration(decay, lowest)
    t = time_grid(duration, float(max(fk.max(), MEASURED_LINES_HZ.max())))
    d = microphonic_force(t, cfg.disturbance_force_n)
    x0 = _initial_state(rom)
    with timed(logger, f"closed-loop simulation ({t.size} samples, {duration:.3g} s)"):
        dist = {"open": simulate(ol, t, d), "closed": simulate(cl, t, d)}
        init = {"open": simulate(ol, t, None, x0), "closed": simulate(cl, t, None, x0)}
    demand = {"design ROM": actuator_demand(dist["closed"])}

    spill = None
    full_cl = None
    if full_rom is not None:
        with timed(logger, f"spillover check on the full model ({full_rom.n_modes} modes)"):
            spill = spillover_check(design, full_rom)
            full_cl = design.closed_loop(full_rom)
            if full_cl.is_stable:
                simulated, label = full_cl, "full model"
            else:
                notes.append("full-model closed loop is unstable: no full-model time simulation")
                simulated = label = None
                if spill.collocated.stable:
                    simulated = full_state_loop(full_rom, design.gamma)
                    label = "full model, collocated velocity remedy"
                    notes.append("full-model columns of response.csv: collocated velocity remedy")
            if simulated is not None:
                dist["full_open"] = simulate(open_loop(full_rom), t, d)
                dist["full_closed"] = simulate(simulated, t, d)
                demand[label] = actuator_demand(dist["full_closed"])
    kept = kept_modes(design.controllability)
    weak = [m for m in range(rom.n_modes) if m not in kept]
    if weak:
        notes.append("modes left out of the automatic gain target (weakly controllable/observable): "
                     + ", ".join(str(i + 1) for i in weak))
    loops = _detuning_loops(design, rom, ol, cl, detuning_plant, notes)
    if loops[0] is rom:
        det = detuning_summary(rom, ol, cl, MEASURED_LINES_HZ, cfg.disturbance_force_n, dist)
    else:
        with timed(logger, f"detuning of the loops around the detuning plant ({loops[0].n_modes} modes)"):
            sims = {"open": simulate(loops[1], t, d), "closed": simulate(loops[2], t, d)}
            det = detuning_summary(*loops, MEASURED_LINES_HZ, cfg.disturbance_force_n, sims)
    if det is not None:
        det["model"] = _plant_text(loops[0], rom)
    return ControlStudy(design=design, config=cfg, open_loop=ol, closed_loop=cl, full_state=fs, detuning=det,
                        detuning_loops=loops if det is not None else None,
                        attenuation_modes_db=att, attenuation_modes_full_state_db=att_fs,
                        attenuation_modes_simulated_db=att_sim, attenuation_lines_db=att_lines,
                        disturbance=dist, initial=init, demand=demand, spillover=spill,
                        full_rom=full_rom, full_closed_loop=full_cl, notes=notes)
