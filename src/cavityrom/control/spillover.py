"""Spillover: the controller designed on the K-mode ROM closed around a larger model.

An observer-based controller built on a truncated modal model feeds back estimates that the
omitted modes corrupt (observation spillover) and drives those modes through b (control
spillover); the loop can go unstable even though it is stable on the design model (Balas 1978).
:func:`spillover_check` closes the design around the full model (all longitudinal modes up to
``control.spillover_fmax_hz``), reports poles, the stability margin and attenuations, and measures
three remedies:

* **lower observer bandwidth**: the observer poles scaled down by a factor s < 1 (largest s that
  is stable on the full model);
* **roll-off**: a second-order low-pass on u above the kept band (highest stable cut-off);
* **collocated velocity sensing**: u = −γ × stroke rate, measured directly at the actuator; this
  is passive (V' = −δ'ᵀDδ' − γ(bᵀδ')² on *any* model) and stable for every γ > 0.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> from cavityrom.control.design import design_controller
>>> small = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0],
...                  modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.7], c=[0.35])
>>> big = small.replace(frequencies_hz=[200.0, 600.0], modal_mass_kg=[1.0, 1.0],
...                     damping_ratio=[0.01, 0.01], b=[0.7, 0.7], c=[0.35, 0.35])
>>> res = spillover_check(design_controller(small), big)
>>> res.collocated.stable
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError, SolverError
from ..rom.model import ModalROM
from .closed_loop import ClosedLoop, attenuation_db, close_loop, full_state_loop, open_loop
from .compensator import Compensator, observer_based_controller, with_rolloff
from .design import ControllerDesign
from .disturbance import MEASURED_LINES_HZ
from .observer import place_observer

__all__ = ["LoopFigures", "SpilloverResult", "loop_figures", "spillover_check"]


@dataclass
class LoopFigures:
    """Stability margin and attenuation of one loop on the full model (and on the design ROM)."""

    name: str
    stable: bool
    spectral_abscissa_per_s: float
    min_damping_ratio: float
    attenuation_modes_db: list[float]
    attenuation_lines_db: list[float]
    design_attenuation_modes_db: list[float] | None = None
    setting: str = ""
    unstable_poles_hz: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))


def loop_figures(name: str, loop: ClosedLoop, full: ModalROM, modes_hz: np.ndarray,
                 design_loop: ClosedLoop | None = None, design_rom: ModalROM | None = None,
                 setting: str = "") -> LoopFigures:
    """Poles, margin and attenuations (modes and measured lines) of ``loop`` around ``full``."""
    ol = open_loop(full)
    p = loop.poles()
    unstable = p[p.real >= 0]
    fig = LoopFigures(
        name=name, stable=loop.is_stable, spectral_abscissa_per_s=loop.spectral_abscissa,
        min_damping_ratio=loop.min_damping_ratio,
        attenuation_modes_db=list(attenuation_db(ol, loop, modes_hz)) if loop.is_stable else [],
        attenuation_lines_db=list(attenuation_db(ol, loop, MEASURED_LINES_HZ)) if loop.is_stable else [],
        setting=setting,
        unstable_poles_hz=sorted({round(float(abs(q.imag)) / (2 * np.pi), 3) for q in unstable}),
    )
    if design_loop is not None and design_rom is not None:
        fig.design_attenuation_modes_db = list(attenuation_db(open_loop(design_rom), design_loop, modes_hz))
    return fig


@dataclass
class SpilloverResult:
    """The default design on the full model, and each remedy with its measured effect."""

    full_modes: int
    full_fmax_hz: float
    design: LoopFigures
    poles: np.ndarray
    lower_observer_bandwidth: LoopFigures | None
    rolloff: LoopFigures | None
    collocated: LoopFigures

    @property
    def stable(self) -> bool:
        return self.design.stable

    def to_dict(self) -> dict[str, Any]:
        return {
            "full_model_modes": self.full_modes,
            "full_model_fmax_hz": self.full_fmax_hz,
            "stable": self.stable,
            "design_on_full_model": self.design.to_dict(),
            "closed_loop_poles_full": {"re": self.poles.real, "im": self.poles.imag},
            "remedies": {
                "lower_observer_bandwidth": None if self.lower_observer_bandwidth is None
                else self.lower_observer_bandwidth.to_dict(),
                "rolloff": None if self.rolloff is None else self.rolloff.to_dict(),
                "collocated_velocity_sensing": self.collocated.to_dict(),
            },
        }


def _scaled_observer_controller(design: ControllerDesign, s: float) -> Compensator:
    poles = design.observer.requested_poles * s
    obs = place_observer(design.rom, poles, design.controllability)
    return observer_based_controller(design.rom, design.gamma, obs)


def spillover_check(design: ControllerDesign, full: ModalROM) -> SpilloverResult:
    """Close ``design`` around ``full``; measure the remedies (see module docstring)."""
    rom = design.rom
    fk = rom.frequencies_hz
    loop = design.closed_loop(full)
    base = loop_figures("observer-based design", loop, full, fk, design.closed_loop(), rom,
                        setting=f"gamma = {design.gamma:.6g} N s/m")

    lower = None
    for s in (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.25, 0.2):
        try:
            k = _scaled_observer_controller(design, s)
        except (InputError, SolverError):  # placement can fail for extreme scalings; try the next
            continue
        lp = close_loop(full, k)
        if lp.is_stable:
            lower = loop_figures("lower observer bandwidth", lp, full, fk, close_loop(rom, k), rom,
                                 setting=f"observer poles x {s:g}")
            break

    roll = None
    for q in (8.0, 6.0, 5.0, 4.0, 3.0, 2.5, 2.0, 1.5):
        fc = q * float(fk.max())
        k = with_rolloff(design.controller, fc)
        lp = close_loop(full, k)
        if lp.is_stable:
            roll = loop_figures("roll-off", lp, full, fk, close_loop(rom, k), rom,
                                setting=f"2nd-order low-pass at {fc:.4g} Hz ({q:g} x highest kept mode)")
            break

    col = loop_figures("collocated velocity sensing", full_state_loop(full, design.gamma), full, fk,
                       full_state_loop(rom, design.gamma), rom,
                       setting=f"u = -gamma x stroke rate, gamma = {design.gamma:.6g} N s/m")
    return SpilloverResult(full_modes=full.n_modes, full_fmax_hz=float(full.frequencies_hz.max()),
                           design=base, poles=loop.poles(), lower_observer_bandwidth=lower,
                           rolloff=roll, collocated=col)
