"""Control stage: observer-based Lyapunov controller on a modal ROM (paper Sections 4-5).

Public API
----------
design_controller(rom, cfg) -> ControllerDesign    gains, observer, compensator, verdicts
run_control_study(rom, cfg, full_rom) -> ControlStudy   loops, simulations, spillover; .write(out)
assess(rom) -> ControllabilityReport               modal + PBH tests, Gramians, Kalman rank (info)
velocity_feedback_gain, lyapunov_function, lyapunov_rate   u = -gamma b^T d(delta)/dt, V, dV/dt
place_observer / kalman_observer / default_observer_poles
observer_based_controller, close_loop, open_loop, full_state_loop, attenuation_db
spillover_check(design, full_rom) -> SpilloverResult
root_locus(design) -> RootLocus, frequency_curves(study), detuning_spectrum(study)   figure data

Works from a ModalROM alone (a rom.json from ``cavityrom rom`` or written by hand).

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0, 600.0],
...                modal_mass_kg=[1.0, 1.0], damping_ratio=[0.01, 0.01], b=[0.7, 0.7],
...                c=[0.35, 0.35])
>>> des = design_controller(rom)
>>> bool(des.closed_loop().is_stable), bool(des.design_attenuation_db().min() > 20)
(True, True)
"""

from .closed_loop import ClosedLoop, attenuation_db, close_loop, damping_ratios, full_state_loop, open_loop
from .compensator import Compensator, ObserverBasedController, observer_based_controller, with_rolloff
from .controllability import (
    ControllabilityReport,
    ModeVerdict,
    assess,
    gramian_closed_form,
    gramians,
    kalman_rank,
    modal_test,
    pbh_test,
)
from .curves import (
    DetuningSpectrum,
    FrequencyCurves,
    PoleSet,
    RootLocus,
    detuning_spectrum,
    frequency_curves,
    root_locus,
)
from .design import DESIGN_SCHEMA, ControllerDesign, choose_gamma, design_controller, make_observer
from .disturbance import LINE_PHASES_RAD, MEASURED_LINES_HZ, microphonic_force, sine_force
from .lyapunov import added_damping_ratio, check_gamma, lyapunov_function, lyapunov_rate, velocity_feedback_gain
from .observer import (
    Observer,
    default_observer_poles,
    kalman_observer,
    place_observer,
    poles_from_pairs,
    validate_poles,
)
from .result import ControlResult
from .simulation import (
    ActuatorDemand,
    Response,
    actuator_demand,
    simulate,
    simulated_attenuation_db,
    steady_state_amplitude,
)
from .spillover import SpilloverResult, spillover_check

# last: the name `design` is the scripting API function (cr.control.design), not the module
# control/design.py, whose contents are imported above
from .stage import design  # noqa: E402
from .study import ControlStudy, run_control_study

__all__ = [
    "design", "ControlResult",
    "ClosedLoop", "attenuation_db", "close_loop", "damping_ratios", "full_state_loop", "open_loop",
    "Compensator", "ObserverBasedController", "observer_based_controller", "with_rolloff",
    "ControllabilityReport", "ModeVerdict", "assess", "gramian_closed_form", "gramians",
    "kalman_rank", "modal_test", "pbh_test",
    "DESIGN_SCHEMA", "ControllerDesign", "choose_gamma", "design_controller", "make_observer",
    "LINE_PHASES_RAD", "MEASURED_LINES_HZ", "microphonic_force", "sine_force",
    "added_damping_ratio", "check_gamma", "lyapunov_function", "lyapunov_rate",
    "velocity_feedback_gain",
    "Observer", "default_observer_poles", "kalman_observer", "place_observer", "poles_from_pairs",
    "validate_poles",
    "ActuatorDemand", "Response", "actuator_demand", "simulate", "simulated_attenuation_db",
    "steady_state_amplitude",
    "SpilloverResult", "spillover_check",
    "ControlStudy", "run_control_study",
    "RootLocus", "root_locus", "PoleSet", "FrequencyCurves", "frequency_curves", "DetuningSpectrum",
    "detuning_spectrum",
]
