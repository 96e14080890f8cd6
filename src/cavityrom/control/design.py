"""Design of the observer-based Lyapunov controller on a ROM, and its artifact ``design.json``.

:func:`design_controller` checks the ROM, grades every mode (modal + PBH tests, Gramians),
builds the observer (pole placement or Kalman filter), picks the gain γ and assembles the
compensator. With ``gamma = 0`` the gain is the smallest γ for which the observer-based loop on the
design ROM attenuates the end displacement at every kept (controllable and observable) mode's
natural frequency by ``target_attenuation_db``: a bracket on a logarithmic grid, then bisection.

Why a target in dB and not a damping ratio: the velocity feedback couples the modes through γ b bᵀ,
so beyond moderate γ the poles leave the open-loop frequencies (towards the anti-resonances) and
"the damping of mode i" stops being a useful handle, while the attenuation at the open-loop
resonances (what the measured microphonic lines excite) keeps rising. 20 dB at a resonance needs
roughly ten times the open-loop damping.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> from cavityrom.config import ControlConfig
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0, 600.0],
...                modal_mass_kg=[1.0, 1.0], damping_ratio=[0.01, 0.01], b=[0.7, 0.7],
...                c=[0.35, 0.35])
>>> des = design_controller(rom, ControlConfig(target_attenuation_db=20.0))
>>> bool(des.design_attenuation_db().min() >= 20.0 - 1e-6)
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json, write_json
from ..config import ControlConfig
from ..errors import InputError
from ..rom.model import ModalROM
from .closed_loop import ClosedLoop, attenuation_db, close_loop, full_state_loop, open_loop
from .compensator import ObserverBasedController, observer_based_controller
from .controllability import ControllabilityReport, assess
from .lyapunov import check_gamma
from .observer import Observer, default_observer_poles, kalman_observer, place_observer, poles_from_pairs
from .statespace import check_rom_for_control

__all__ = ["DESIGN_SCHEMA", "ControllerDesign", "design_controller", "make_observer",
           "choose_gamma", "kept_modes", "GAMMA_GRID_DECADES"]

DESIGN_SCHEMA = "cavityrom.control/1"
#: automatic gain search: γ_ref × 10^[-3 ... 4], γ_ref = min 2 m ω / b² (adds ζ = 1 to a mode)
GAMMA_GRID_DECADES = (-3.0, 4.0)
#: open-loop damping assumed for the gain target when a ROM mode is undamped (zeta = 0, the paper)
REFERENCE_DAMPING = 0.01


def _cplx(p: np.ndarray) -> dict[str, Any]:
    p = np.asarray(p, dtype=complex)
    return {"re": p.real, "im": p.imag}


def kept_modes(report: ControllabilityReport) -> np.ndarray:
    """Indices (0-based) of the modes that are controllable and observable (not merely weakly)."""
    return np.array([i for i, m in enumerate(report.modes)
                     if m.controllable == "controllable" and m.observable == "observable"], dtype=int)


def make_observer(rom: ModalROM, cfg: ControlConfig,
                  report: ControllabilityReport | None = None) -> Observer:
    """Observer from the config: user poles, default poles (``place``) or a Kalman filter.

    ``report``: :func:`~cavityrom.control.controllability.assess` of ``rom``, if already at hand.
    """
    if cfg.observer == "kalman":
        return kalman_observer(rom, max(cfg.disturbance_force_n, 1e-12), cfg.sensor_noise_m)
    report = assess(rom) if report is None else report
    if cfg.observer_poles:
        return place_observer(rom, poles_from_pairs(cfg.observer_poles), report)
    weak = np.array([m.controllable != "controllable" for m in report.modes])
    poles = default_observer_poles(rom, cfg.observer_damping_ratio, cfg.observer_frequency_ratio,
                                   weakly_driven=weak)
    return place_observer(rom, poles, report, parameter="control.observer_frequency_ratio "
                          "(default observer poles; give control.observer_poles instead)")


def choose_gamma(rom: ModalROM, observer: Observer, target_db: float,
                 modes: np.ndarray | None = None) -> tuple[float, bool]:
    """Smallest γ whose observer-based loop attenuates each of ``modes`` by ``target_db``.

    Returns ``(gamma, reached)``; if the target is out of reach on the grid, the γ with the
    largest worst-case attenuation and ``False``. For undamped modes (ζ = 0, as in the paper) the
    open-loop reference gets ζ = :data:`REFERENCE_DAMPING`, since the undamped resonance is infinite.
    """
    idx = np.arange(rom.n_modes) if modes is None or len(modes) == 0 else np.asarray(modes)
    f = rom.frequencies_hz[idx]
    b2 = rom.b[idx] ** 2
    gref = float(np.min(2 * rom.modal_mass_kg[idx] * rom.omega[idx] / np.maximum(b2, 1e-300)))
    # an undamped ROM has an infinite open-loop resonance; measure the target against the same
    # ROM with REFERENCE_DAMPING on its undamped modes instead
    ref = rom.replace(damping_ratio=np.where(rom.damping_ratio > 0, rom.damping_ratio, REFERENCE_DAMPING))
    ol = open_loop(ref)

    def worst(g: float) -> float:
        # the plant keeps its static-correction feedthrough, which the observer's model leaves out,
        # so separation is not exact: a gain that destabilises the design loop is out
        loop = close_loop(rom, observer_based_controller(rom, g, observer))
        if not loop.is_stable:
            return -np.inf
        return float(attenuation_db(ol, loop, f).min())

    grid = gref * np.logspace(*GAMMA_GRID_DECADES, 71)
    vals = np.array([worst(g) for g in grid])
    ok = np.nonzero(vals >= target_db)[0]
    if ok.size == 0:
        return float(grid[int(np.argmax(vals))]), False
    j = int(ok[0])
    if j == 0:
        return float(grid[0]), True
    lo, hi = np.log(grid[j - 1]), np.log(grid[j])
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if worst(float(np.exp(mid))) >= target_db:
            hi = mid
        else:
            lo = mid
    return float(np.exp(hi)), True


@dataclass
class ControllerDesign:
    """The designed controller and the facts it rests on.

    Attributes
    ----------
    rom : ModalROM
        Design model.
    gamma : float
        Velocity-feedback gain γ (N s/m per m/s of bᵀδ').
    gamma_source : str
        ``"config"`` or how the automatic search ended.
    observer : Observer
    controller : ObserverBasedController
        State-space compensator y -> u.
    controllability : ControllabilityReport
    target_attenuation_db : float
    warnings : list of str
    """

    rom: ModalROM
    gamma: float
    gamma_source: str
    observer: Observer
    controller: ObserverBasedController
    controllability: ControllabilityReport
    target_attenuation_db: float
    warnings: list[str] = field(default_factory=list)

    # ---------------------------------------------------------------- loops on the design ROM
    def open_loop(self) -> ClosedLoop:
        return open_loop(self.rom)

    def full_state_loop(self) -> ClosedLoop:
        return full_state_loop(self.rom, self.gamma)

    def closed_loop(self, plant: ModalROM | None = None) -> ClosedLoop:
        """Observer-based loop around ``plant`` (default: the design ROM)."""
        return close_loop(self.rom if plant is None else plant, self.controller)

    def controller_poles(self) -> np.ndarray:
        """eig(A − BF): the full-state Lyapunov loop."""
        return self.full_state_loop().poles()

    def design_attenuation_db(self) -> np.ndarray:
        """Attenuation at each ROM mode's natural frequency, observer-based loop, design ROM."""
        return attenuation_db(self.open_loop(), self.closed_loop(), self.rom.frequencies_hz)

    # ---------------------------------------------------------------- files
    def to_dict(self) -> dict[str, Any]:
        k = self.controller
        return {
            "schema": DESIGN_SCHEMA,
            "rom": self.rom.to_dict(),
            "gamma_n_s_per_m": self.gamma,
            "gamma_source": self.gamma_source,
            "target_attenuation_db": self.target_attenuation_db,
            "control_law": "u = -gamma b^T d(delta)/dt, velocity estimate from the observer "
                           "(paper eqs. 46/52 print delta; eq. 75 uses the velocity half of the state)",
            "feedback_gain_F": k.F[0],
            "observer": self.observer.to_dict(),
            "controller_poles": _cplx(self.controller_poles()),
            "compensator": {"A": k.A, "B": k.B[:, 0], "C": k.C[0], "D": float(k.D[0, 0]),
                            "input": "y (m)", "output": "u (N)",
                            "form": "xk' = A xk + B y, u = C xk + D y"},
            "verdict_per_mode": [{"mode": m.index, "frequency_hz": m.frequency_hz,
                                  "controllable": m.controllable, "observable": m.observable}
                                 for m in self.controllability.modes],
            "controllability": self.controllability.to_dict(),
            "warnings": self.warnings,
        }

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
        """Write ``design.json`` (atomically); ``extra`` adds analysis blocks at the top level."""
        data = self.to_dict()
        if extra:
            data.update(extra)
        return write_json(path, data)

    @classmethod
    def load(cls, path: str | Path) -> "ControllerDesign":
        """Read ``design.json``; the compensator is rebuilt from ROM, γ and L and checked."""
        data = read_json(path)
        where = str(path)
        if not isinstance(data, dict) or data.get("schema") != DESIGN_SCHEMA:
            raise InputError(f"{where}.schema", f"must be {DESIGN_SCHEMA!r}")
        try:
            rom = ModalROM.from_dict(data["rom"], where=f"{where}.rom")
            gamma = check_gamma(data["gamma_n_s_per_m"], f"{where}.gamma_n_s_per_m")
            od = data["observer"]
            L = np.asarray(od["gain"], dtype=float)[:, None]
            poles = np.asarray(od["poles"]["re"]) + 1j * np.asarray(od["poles"]["im"])
            req = np.asarray(od["requested_poles"]["re"]) + 1j * np.asarray(od["requested_poles"]["im"])
            obs = Observer(kind=od["kind"], gain=L, poles=poles, requested_poles=req,
                           placement_error=float(od["placement_error_relative"]))
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(where, f"missing or bad field: {exc}") from None
        k = observer_based_controller(rom, gamma, obs)
        if not np.allclose(k.A, np.asarray(data["compensator"]["A"]), rtol=1e-9, atol=0):
            raise InputError(f"{where}.compensator", "disagrees with the ROM, gamma and observer gain")
        return cls(rom=rom, gamma=gamma, gamma_source=data.get("gamma_source", ""), observer=obs,
                   controller=k, controllability=assess(rom),
                   target_attenuation_db=float(data.get("target_attenuation_db", 0.0)),
                   warnings=list(data.get("warnings", [])))


def design_controller(rom: ModalROM, cfg: ControlConfig | None = None,
                      gamma: float | None = None) -> ControllerDesign:
    """Design the observer-based Lyapunov controller on ``rom``.

    Parameters
    ----------
    rom : ModalROM
        Design model (a rom.json from the rom stage or written by hand).
    cfg : ControlConfig, optional
        Observer settings, target attenuation; default: the built-in defaults.
    gamma : float, optional
        Explicit gain; must be > 0 (overrides ``cfg.gamma``).

    Returns
    -------
    ControllerDesign
        The velocity-feedback gain γ (u = −γ bᵀδ̇, eqs. 46/52 corrected: the paper prints δ),
        the observer (eqs. 63-70 or a Kalman filter), the modal/PBH controllability verdict per
        mode, where the gain came from and the warnings.

    Raises
    ------
    InputError
        Zero b or c for every mode, γ ≤ 0 given explicitly, bad observer poles, an unobservable mode.
    """
    cfg = ControlConfig() if cfg is None else cfg
    cfg.validate("control")
    check_rom_for_control(rom)
    report = assess(rom)
    warnings: list[str] = [f"not fully controllable/observable: {w}" for w in report.weak_modes()]
    observer = make_observer(rom, cfg, report)
    if observer.placement_error > 1e-8:
        warnings.append(f"observer poles placed to {observer.placement_error:.1e} relative only")
    kept = kept_modes(report)
    if gamma is not None:
        g, source = check_gamma(gamma, "gamma"), "given"
    elif cfg.gamma > 0:
        g, source = check_gamma(cfg.gamma), "config"
    else:
        g, reached = choose_gamma(rom, observer, cfg.target_attenuation_db, kept)
        if reached:
            source = (f"automatic: smallest gamma with >= {cfg.target_attenuation_db:g} dB "
                      "at every kept mode (observer-based loop, design ROM)")
        else:
            source = (f"automatic: {cfg.target_attenuation_db:g} dB out of reach; gamma with the "
                      "largest worst-case attenuation")
            warnings.append(f"target attenuation {cfg.target_attenuation_db:g} dB not reached "
                            "with this observer; try observer_frequency_ratio or the Kalman filter")
    k = observer_based_controller(rom, g, observer)
    if not close_loop(rom, k).is_stable:
        warnings.append(f"the observer-based loop is unstable on the design ROM itself with gamma = {g:.6g} "
                        "N s/m (the ROM's static-correction feedthrough breaks the separation); lower gamma")
    return ControllerDesign(rom=rom, gamma=g, gamma_source=source, observer=observer, controller=k,
                            controllability=report, target_attenuation_db=cfg.target_attenuation_db,
                            warnings=warnings)
