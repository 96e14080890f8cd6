"""The LLRF stage's analysis: the cavity field of the default cavity under every detuning source,
open loop and with the loops closed, and the steady-state figures (issue 21).

Inputs, all from upstream stages (nothing hand-picked):

- the π mode (rf stage): f, R/Q (linac convention), the active length; Q_L is ``rf.loaded_q``;
- the mechanical plant (rom stage): the detuning plant of ``rom.bc``, every longitudinal mode up
  to ``control.spillover_fmax_hz`` driven by the tuner, the Lorentz force or the helium
  pressure, with the tuner, Lorentz and pressure inputs and the static residuals of the omitted
  modes (``cavityrom.rom/3``);
- the static K_L of the same support from the detuning stage's static solve (the oracle of the
  plant's modal sum plus residual);
- the mechanical controller that the control stage designed, on the same end sensor.

Cases (``CASES``): CW open loop (the feedforward drive alone), CW with the RF feedback, CW with
the RF feedback and the mechanical controller, and a pulse (fill, flat top, decay) with the RF
feedback, without and with the piezo feedforward. In CW the cavity starts in its steady state
at the gradient, and the slow tuner holds the static Lorentz detuning K_L Eacc² (the operating
detuning is ``llrf.detuning_offset_hz``); a pulse starts from rest, ``llrf.predetuning_hz`` away.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._progress import timed
from ..errors import InputError
from .cavity import (
    CavityParameters,
    beam_current,
    drive_for,
    forward_power_w,
    optimal_detuning_hz,
    optimal_loaded_q,
    reflected_power_w,
)
from .cmoc import cmoc_parameters
from .feedback import LoopDesign, default_gains, margins
from .mechanics import MechanicalPlant, discretize, steady_state
from .piezo import fit_piezo_feedforward
from .ponderomotive import operating_points, stability_map, stability_margin
from .sources import DetuningSeries, helium_pressure_mbar, microphonic_force_n, microphonic_lines
from .steady import lorentz_kappa, resonance_curve
from .timestep import MechanicalController, RFLoop, Signals, check_sample_time, simulate

__all__ = ["LLRFResult", "analyse_llrf", "CASES", "case_metrics", "plant_of", "cavity_of",
           "PULSE_LEAD_MS"]

logger = logging.getLogger(__name__)

#: the cases, in report order: name -> what it is
CASES = {
    "open_loop": "CW, feedforward drive only (no feedback)",
    "rf_feedback": "CW, RF feedback (PI on the complex field error)",
    "rf_feedback_mechanical": "CW, RF feedback and the control stage's mechanical controller",
    "pulsed": "pulsed, RF feedback, no piezo feedforward",
    "pulsed_piezo": "pulsed, RF feedback and the fitted piezo feedforward",
}
#: time before the RF pulse in which the piezo pulse may start (ms)
PULSE_LEAD_MS = 3.0
#: the ponderomotive map: static detuning offsets over ± this many half-bandwidths
MAP_HALF_BANDWIDTHS = 4.0
MAP_POINTS = 41


@dataclass
class LLRFResult:
    """What the llrf stage computed (``llrf.json`` is :func:`cavityrom.llrf.result.to_dict`)."""

    cavity: dict
    operating_point: dict
    loop: dict
    lorentz: dict
    resonance: dict
    ponderomotive: dict
    cases: dict
    piezo: dict
    assumptions: dict
    tolerances: dict
    signals: dict[str, dict[str, np.ndarray]] = field(default_factory=dict, repr=False)
    timings_s: dict = field(default_factory=dict)
    cmoc: dict = field(default_factory=dict)
    operation: str = "cw"

    @property
    def operating_case(self) -> str:
        """The case of ``llrf.operation`` with every loop closed: CW with the RF feedback and the
        mechanical controller (the RF feedback alone without a controller), or the pulse with the
        piezo feedforward."""
        if self.operation == "pulsed":
            return "pulsed_piezo"
        return "rf_feedback_mechanical" if "rf_feedback_mechanical" in self.cases else "rf_feedback"


def cavity_of(rf: Any, llrf: Any) -> CavityParameters:
    """The π mode's :class:`CavityParameters`: f, R/Q and the active length of the rf stage,
    Q_L = ``rf.loaded_q`` (the rf artifact carries it)."""
    return CavityParameters(float(rf.field.frequency_hz), float(rf.r_over_q_ohm),
                            float(rf.loaded_q), float(rf.active_length_m))


def plant_of(rom: Any) -> MechanicalPlant:
    """The ROM's state space with every input and output (:meth:`ModalROM.io_matrices`)."""
    if not (rom.has_loads and rom.has_detuning):
        raise InputError("rom", "the LLRF stage needs a ROM with the detuning row and the Lorentz "
                                "and helium-pressure inputs (cavityrom.rom/3)")
    A, B, C, D, _, _ = rom.io_matrices()
    return MechanicalPlant(A, B, C, D)


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def _peak(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else float("nan")


def case_metrics(s: Signals, window: np.ndarray, nominal_detuning_hz: float,
                 tolerances: dict) -> dict:
    """The figures of one case over the samples ``window`` (CW: all; pulsed: the flat top)."""
    amp = s.amplitude_error_relative[window] * 100
    ph = s.phase_error_deg[window]
    det = s.detuning_hz[window] - nominal_detuning_hz
    out = {"amplitude_error_rms_percent": _rms(amp), "amplitude_error_peak_percent": _peak(amp),
           "phase_error_rms_deg": _rms(ph), "phase_error_peak_deg": _peak(ph),
           "detuning_rms_hz": _rms(det), "detuning_peak_hz": _peak(det),
           "forward_power_peak_kw": float(np.max(s.forward_power_w)) * 1e-3,
           "forward_power_mean_kw": float(np.mean(s.forward_power_w[window])) * 1e-3}
    ok_a = out["amplitude_error_rms_percent"] <= tolerances["amplitude_rms_percent"]
    ok_p = out["phase_error_rms_deg"] <= tolerances["phase_rms_deg"]
    out["meets_amplitude_tolerance"] = bool(ok_a)
    out["meets_phase_tolerance"] = bool(ok_p)
    out["verdict"] = "within tolerance" if ok_a and ok_p else (
        "exceeds " + " and ".join(n for n, ok in (("amplitude", ok_a), ("phase", ok_p)) if not ok))
    return out


def _loop(params: CavityParameters, llrf: Any, t_s: float, delay: int) -> LoopDesign:
    if llrf.proportional_gain > 0:
        ki = llrf.integral_gain_per_s if llrf.integral_gain_per_s > 0 else \
            params.omega_half * llrf.proportional_gain
        return margins(params, llrf.proportional_gain, ki, t_s, delay)
    design = default_gains(params, t_s, delay)
    if llrf.integral_gain_per_s > 0:
        return margins(params, design.kp, llrf.integral_gain_per_s, t_s, delay)
    return design


def _periodic_state(plant: MechanicalPlant, lines, helium_mbar: float = 0.0,
                    helium_hz: float = 1.0, controller: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """(plant state, controller state) at t = 0 of the periodic response to the microphonic
    lines and the helium swing: the machine has been running, so there is no start-up transient
    of the lightly damped modes (time constants 1/(ζω) up to 0.1 s). Per line,
    X(0) = Im[(iω − M)⁻¹ N û e^{iφ}] with M, N the plant alone, or the plant with the mechanical
    controller closed (F = F_mic + u, u = Cc xc + Dc y, y = C0 x + Dp F + d_p p)."""
    n = plant.n_states
    if controller is None:
        m, nc = plant.a, 0
        inputs = {0: plant.b[:, 0], 2: plant.b[:, 2]}
    else:
        ac, bc = np.atleast_2d(controller.A), np.asarray(controller.B, float).reshape(-1, 1)
        cc = np.asarray(controller.C, float).reshape(1, -1)
        dc = float(np.asarray(controller.D).ravel()[0])
        nc = ac.shape[0]
        c0, dp = plant.c[0:1], float(plant.d[0, 0])
        g = 1.0 / (1.0 - dc * dp)
        b0 = plant.b[:, 0:1]
        # u = g (Cc xc + Dc C0 x + Dc Dp F_mic + Dc d_p p), y = C0 x + Dp (F_mic + u) + d_p p
        u_x, u_xc = g * dc * c0, g * cc
        y_x, y_xc = c0 + dp * u_x, dp * u_xc
        m = np.block([[plant.a + b0 @ u_x, b0 @ u_xc], [bc @ y_x, ac + bc @ y_xc]])
        u_f, y_f = g * dc * dp, dp * (1 + g * dc * dp)
        u_p, y_p = g * dc * plant.d[0, 2], plant.d[0, 2] * (1 + g * dc * dp)
        inputs = {0: np.concatenate([plant.b[:, 0] * (1 + u_f), bc[:, 0] * y_f]),
                  2: np.concatenate([plant.b[:, 2] + plant.b[:, 0] * u_p, bc[:, 0] * y_p])}
    x = np.zeros(n + nc)
    if n == 0:
        return x[:n], x[n:]
    f, amps, phases = lines
    forcing = [(fj, aj * np.exp(1j * pj), 0) for fj, aj, pj in zip(f, amps, phases)]
    forcing.append((helium_hz, helium_mbar + 0j, 2))
    eye = np.eye(n + nc)
    for fj, a, column in forcing:
        if a != 0:
            x += np.linalg.solve(2j * np.pi * fj * eye - m, inputs[column] * a).imag
    return x[:n], x[n:]


def _source_detuning(rom: Any, t: np.ndarray, column: int, u: np.ndarray,
                     x0: np.ndarray | None = None) -> np.ndarray:
    """The plant's detuning of one input alone (linear superposition, from the state ``x0``,
    [δ; δ'] of :meth:`ModalROM.io_matrices`, default rest): mode by mode,
    each mode's zero-order-hold filter (the input held over a sample, as the simulation holds
    it) run by ``scipy.signal.lfilter``, plus the input's static residual.

    ``column``: 0 tuner force (N), 2 helium pressure (mbar) of :meth:`ModalROM.io_matrices`.
    """
    import scipy.linalg
    import scipy.signal

    if not np.any(u):
        return np.zeros(t.size)
    dt = float(t[1] - t[0])
    b_in = {0: rom.b, 2: rom.b_pressure}[column]
    d = {0: rom.detuning_feedthrough_hz_per_n, 2: rom.detuning_feedthrough_pressure_hz_per_mbar}[column]
    out = d * np.asarray(u, dtype=float)
    k = rom.n_modes
    for i, (w, z, m, c, b) in enumerate(zip(rom.omega, rom.damping_ratio, rom.modal_mass_kg,
                                            rom.c_detuning_hz_per_unit, b_in)):
        # x = [q, q'], x' = [[0, 1], [-w², -2 z w]] x + [0, b/m] u, Δf = c q; ZOH by one expm
        aug = np.zeros((3, 3))
        aug[:2, :2] = [[0.0, 1.0], [-w * w, -2 * z * w]]
        aug[1, 2] = b / m
        e = scipy.linalg.expm(aug * dt)
        a, g = e[:2, :2], e[:2, 2]
        # H(z) = c e1ᵀ (zI − A)⁻¹ g = c (g0 z + a01 g1 − a11 g0) / (z² − tr A z + det A)
        num = c * np.array([0.0, g[0], a[0, 1] * g[1] - a[1, 1] * g[0]])
        den = np.array([1.0, -np.trace(a), np.linalg.det(a)])
        # the free response from x0 through the filter's state (transposed direct form II):
        # y0 = zi0 = c q0, y1 = zi1 - a1 y0 = c q1
        q0 = 0.0 if x0 is None else x0[i]
        q1 = 0.0 if x0 is None else float(a[0] @ np.array([x0[i], x0[k + i]]))
        zi = np.array([c * q0, c * q1 + den[1] * c * q0])
        out += scipy.signal.lfilter(num, den, u, zi=zi)[0]
    return out


#: the most samples of a case kept in ``signals.npz`` and drawn (every k-th of a longer run; the
#: errors' figures in llrf.json are computed on every sample)
MAX_RECORDED_SAMPLES = 20_000


def _record(s: Signals, parts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of ``signals.npz`` of one case (every k-th sample of a long run)."""
    k = max(1, -(-s.time_s.size // MAX_RECORDED_SAMPLES))
    full = _record_all(s, parts)
    return {name: v[::k] for name, v in full.items()}


def _record_all(s: Signals, parts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {"time_s": s.time_s, "amplitude_mv": np.abs(s.voltage) * 1e-6,
            "phase_deg": np.degrees(np.angle(s.voltage)),
            "amplitude_error_percent": s.amplitude_error_relative * 100,
            "phase_error_deg": s.phase_error_deg, "detuning_hz": s.detuning_hz,
            **{f"detuning_{k}_hz": v for k, v in parts.items()},
            "forward_power_kw": s.forward_power_w * 1e-3,
            "reflected_power_kw": s.reflected_power_w * 1e-3,
            "drive_real_mv": s.forward.real * 1e-6, "drive_imag_mv": s.forward.imag * 1e-6,
            "tuner_force_n": s.tuner_force_n}


def analyse_llrf(rf: Any, detuning: Any, roms: Any, control: Any, config: Any,
                 detuning_series: DetuningSeries | None = None) -> LLRFResult:
    """The LLRF study of the cavity (module docstring).

    Parameters
    ----------
    rf : RFResult
        The π mode (f, R/Q, active length) and the assumed Q_L (``rf.loaded_q``).
    detuning : DetuningResult
        Its ``by_support`` static K_L (the oracle of the plant's modal sum).
    roms : RomSet
        Its ``detuning_plant`` (the mechanical plant of ``rom.bc``).
    control : ControlStudy or ControlResult, optional
        ``.design.controller``: the mechanical controller (None: that case is left out).
    config : Config or ConfigPart
        Reads ``llrf``, ``control.disturbance_force_n``.
    detuning_series : DetuningSeries, optional
        A measured detuning added to the plant's in every case.

    Returns
    -------
    LLRFResult
    """
    llrf = config.llrf
    timings: dict[str, float] = {}
    params = cavity_of(rf, llrf)
    t_s = check_sample_time(params, llrf.sample_time_us * 1e-6)
    delay = int(round(llrf.loop_delay_us / llrf.sample_time_us))
    rom = roms.detuning_plant
    if rom is None:
        raise InputError("rom", "the LLRF stage needs the rom stage's detuning plant")
    plant = plant_of(rom)
    dplant = discretize(plant, t_s)
    v0 = params.voltage_for_eacc(llrf.gradient_mv_m)
    i0 = llrf.beam_current_ma * 1e-3
    phi_b = math.radians(llrf.beam_phase_deg)
    ib = beam_current(i0, phi_b)
    tol = {"amplitude_rms_percent": llrf.amplitude_tolerance_percent,
           "phase_rms_deg": llrf.phase_tolerance_deg,
           "source": "European XFEL LLRF requirement (0.01 % rms amplitude, 0.01 deg rms phase)"
                     if (llrf.amplitude_tolerance_percent, llrf.phase_tolerance_deg) == (0.01, 0.01)
                     else "llrf.amplitude_tolerance_percent, llrf.phase_tolerance_deg"}
    loop = _loop(params, llrf, t_s, delay)
    rf_loop = RFLoop(kp=loop.kp, ki_per_s=loop.ki_per_s, loop_delay_s=delay * t_s)

    # ---------------------------------------------------------------- steady state
    off = llrf.detuning_offset_hz
    op = {"voltage_mv": v0 * 1e-6, "gradient_mv_m": llrf.gradient_mv_m,
          "half_bandwidth_hz": params.half_bandwidth_hz, "loaded_q": params.loaded_q,
          "detuning_hz": off, "beam_current_ma": llrf.beam_current_ma,
          "beam_phase_deg": llrf.beam_phase_deg,
          "forward_power_kw": forward_power_w(params, v0, off, i0, phi_b) * 1e-3,
          "reflected_power_kw": reflected_power_w(params, v0, off, i0, phi_b) * 1e-3,
          "beam_power_kw": v0 * i0 * math.cos(phi_b) * 1e-3}
    if i0 > 0 and math.cos(phi_b) > 0:
        q_opt = optimal_loaded_q(params.r_over_q_ohm, v0, i0, phi_b)
        matched = CavityParameters(params.frequency_hz, params.r_over_q_ohm, q_opt,
                                   params.active_length_m)
        df_opt = optimal_detuning_hz(matched, v0, i0, phi_b)
        op.update(optimal_loaded_q=q_opt, optimal_detuning_hz=df_opt,
                  optimal_detuning_at_loaded_q_hz=optimal_detuning_hz(params, v0, i0, phi_b),
                  forward_power_at_optimum_kw=forward_power_w(matched, v0, df_opt, i0, phi_b) * 1e-3)
    else:
        op.update(optimal_loaded_q=None, optimal_detuning_hz=None,
                  optimal_detuning_at_loaded_q_hz=None, forward_power_at_optimum_kw=None)

    # ---------------------------------------------------------------- Lorentz coefficients
    kl_modes = rom.lorentz_coefficients_hz_per_mv_m2
    residual = rom.detuning_feedthrough_lorentz_hz_per_mv_m2
    static = detuning.by_support.get(rom.bc, {}).get("lorentz_coefficient_hz_per_mv_m2")
    modal_sum = float(kl_modes.sum() + residual)
    cumulative = np.cumsum(kl_modes)
    lorentz = {
        "support": rom.bc,
        "lorentz_coefficient_modal_sum_hz_per_mv_m2": modal_sum,
        "lorentz_coefficient_static_hz_per_mv_m2": static,
        "relative_difference": None if not static else modal_sum / static - 1,
        "residual_hz_per_mv_m2": residual,
        "modes": [{"frequency_hz": float(f), "lorentz_coefficient_hz_per_mv_m2": float(k),
                   "cumulative_hz_per_mv_m2": float(c),
                   "cumulative_fraction_of_static": None if not static else float(c / static)}
                  for f, k, c in zip(rom.frequencies_hz, kl_modes, cumulative)],
        "static_detuning_at_gradient_hz": modal_sum * llrf.gradient_mv_m**2,
    }

    # ---------------------------------------------------------------- resonance curve
    kappa = lorentz_kappa(params, modal_sum, llrf.gradient_mv_m)
    span = 3.0 * abs(kappa) + 3.0
    x = np.linspace(-span, span, 1201)
    curve = resonance_curve(kappa, x)
    resonance = {"kappa": kappa, "threshold": curve.threshold, "bistable": bool(curve.bistable),
                 "turning_points_half_bandwidths": np.asarray(curve.turning_points).tolist(),
                 "x_half_bandwidths": x, "roots": curve.roots}

    # ---------------------------------------------------------------- ponderomotive stability
    # the CW operating point: the slow tuner holds the static Lorentz detuning, so the tuner's
    # offset is the operating detuning minus K_L Eacc² (the plant's static detuning)
    e2 = llrf.gradient_mv_m**2
    static_mech = float(plant.dc_gain()[1, 1] * e2)
    offset_cw = off - static_mech
    t0 = time.perf_counter()
    with timed(logger, "llrf: ponderomotive stability map"):
        drive_op = drive_for(params, v0, off)
        offsets = offset_cw + np.linspace(-MAP_HALF_BANDWIDTHS, MAP_HALF_BANDWIDTHS, MAP_POINTS) \
            * params.half_bandwidth_hz
        smap = stability_map(params, plant, drive_op, offsets)
        points = operating_points(params, plant, drive_op, offset_cw)
        upper = max(points, key=lambda p: p.eacc_mv_m)
        margin = stability_margin(params, plant, upper)
    timings["ponderomotive map"] = time.perf_counter() - t0
    ponder = {"margin_per_s": margin, "stable": bool(margin > 0),
              "drive": "constant generator drive of the operating point (open loop, no beam)",
              "operating_tuner_offset_hz": offset_cw,
              "offsets_hz": offsets, "eacc_mv_m": smap.eacc_mv_m,
              "max_real_per_s": smap.max_real_per_s,
              "unstable_offsets_hz": offsets[np.nanmax(smap.max_real_per_s, axis=1) > 0].tolist()}

    # ---------------------------------------------------------------- CW cases
    n = max(int(round(llrf.duration_ms * 1e-3 / t_s)), 2)
    t = np.arange(n) * t_s
    lines = microphonic_lines(llrf, config.control)
    f_mic = microphonic_force_n(t, lines)
    p_he = helium_pressure_mbar(t, llrf.helium_pressure_ripple_mbar, llrf.helium_pressure_ripple_hz)
    ext = None if detuning_series is None else detuning_series.at(t)
    x_lines, _ = _periodic_state(plant, lines, llrf.helium_pressure_ripple_mbar,
                                 llrf.helium_pressure_ripple_hz)
    x0 = steady_state(plant, [0.0, e2, 0.0]) + x_lines
    v_ff = drive_for(params, v0, off, i0, phi_b)
    controller = None
    if control is not None:
        k = control.design.controller
        controller = MechanicalController(k.A, k.B, k.C, k.D)
    cases, signals = {}, {}
    window = np.ones(n, dtype=bool)
    # the periodic state belongs to the lines and the helium swing: split by the same superposition
    x_mic, _ = _periodic_state(plant, lines)
    parts_common = {"microphonics": _source_detuning(rom, t, 0, f_mic, x_mic),
                    "helium": _source_detuning(rom, t, 2, p_he, x_lines - x_mic),
                    **({} if ext is None else {"measured": ext})}
    runs = [("open_loop", False, None), ("rf_feedback", True, None)]
    if controller is not None:
        runs.append(("rf_feedback_mechanical", True, controller))
    for name, fb, ctrl in runs:
        t0 = time.perf_counter()
        start, start_c = x0, None
        if ctrl is not None:   # the controller has been running too: its periodic state
            xp, start_c = _periodic_state(plant, lines, llrf.helium_pressure_ripple_mbar,
                                          llrf.helium_pressure_ripple_hz,
                                          control.design.controller)
            start = x0 - x_lines + xp
        with timed(logger, f"llrf: {name} ({n} samples)"):
            s = simulate(params, dplant, t_s, np.full(n, v0, complex), v_ff, ib, rf_loop=rf_loop,
                         feedback=fb, microphonic_force_n=f_mic, helium_pressure_mbar=p_he,
                         detuning_offset_hz=offset_cw, external_detuning_hz=ext,
                         mechanical_controller=ctrl, initial_voltage=v0, initial_state=start,
                         initial_controller_state=start_c)
        timings[f"case {name}"] = time.perf_counter() - t0
        cases[name] = {"description": CASES[name], **case_metrics(s, window, off, tol)}
        own = {} if ctrl is None else {"controller": _source_detuning(rom, t, 0, s.tuner_force_n)}
        lorentz_part = s.detuning_mechanical_hz - sum(parts_common[k] for k in ("microphonics",
                                                                                "helium"))
        lorentz_part = lorentz_part - sum(own.values()) if own else lorentz_part
        signals[name] = _record(s, {**parts_common, **own, "lorentz": lorentz_part,
                                    "static": s.detuning_static_hz})

    # ---------------------------------------------------------------- pulsed cases
    t0 = time.perf_counter()
    pulse_cases, pulse_signals, piezo = _pulsed(params, rom, plant, dplant, t_s, llrf, rf_loop, i0, phi_b,
                                                v0, lines, detuning_series, tol, x_lines, x_mic)
    timings["pulsed cases and the piezo fit"] = time.perf_counter() - t0
    cases.update(pulse_cases)
    signals.update(pulse_signals)
    assumptions = {
        "loaded_q": f"Q_L = {params.loaded_q:g} (rf.loaded_q)",
        "gradient": f"Eacc = {llrf.gradient_mv_m:g} MV/m, V = {v0 * 1e-6:.3f} MV over the active "
                    f"length {params.active_length_m * 1e3:.1f} mm",
        "beam": f"{llrf.beam_current_ma:g} mA at {llrf.beam_phase_deg:g} deg from crest"
                + (" (CW; in a pulse during the flat top)" if i0 > 0 else ""),
        "microphonics": (f"{lines[0].size} force lines at the tuner's ends ("
                         + ", ".join(f"{f:g} Hz" for f in lines[0]) + "), "
                         + ("each " + f"{lines[1][0]:g} N" if np.all(lines[1] == lines[1][0])
                            else "amplitudes " + ", ".join(f"{a:g}" for a in lines[1]) + " N")),
        "helium": f"{llrf.helium_pressure_ripple_mbar:g} mbar at {llrf.helium_pressure_ripple_hz:g} Hz",
        "measured_detuning": None if detuning_series is None else
        f"{detuning_series.source or 'CSV'}: {detuning_series.time_s.size} samples over "
        f"{detuning_series.time_s[-1] - detuning_series.time_s[0]:g} s",
        "plant": f"{rom.n_modes} longitudinal modes of {rom.bc} up to "
                 f"{rom.frequencies_hz.max():.0f} Hz with the static residual of the others",
        "cw_start": "steady state at the gradient; the slow tuner holds the static Lorentz "
                    f"detuning ({static_mech:+.2f} Hz), operating detuning {off:g} Hz",
        "sampling": f"T = {llrf.sample_time_us:g} us, loop delay {delay} sample(s)",
    }
    return LLRFResult(
        cavity={"frequency_hz": params.frequency_hz, "r_over_q_ohm": params.r_over_q_ohm,
                "loaded_q": params.loaded_q, "active_length_m": params.active_length_m,
                "half_bandwidth_hz": params.half_bandwidth_hz},
        operating_point=op,
        loop={"kp": loop.kp, "ki_per_s": loop.ki_per_s, "delay_samples": delay,
              "sample_time_us": llrf.sample_time_us, "gain_margin_db": loop.gain_margin_db,
              "phase_margin_deg": loop.phase_margin_deg, "crossover_hz": loop.crossover_hz,
              "peak_sensitivity": loop.peak_sensitivity,
              "gains": "config" if llrf.proportional_gain > 0 else
              "automatic: integral zero on the cavity pole, 60 deg phase margin"},
        lorentz=lorentz, resonance=resonance, ponderomotive=ponder, cases=cases, piezo=piezo,
        assumptions=assumptions, tolerances=tol, signals=signals, timings_s=timings,
        cmoc=cmoc_parameters(rom, params.active_length_m, params.frequency_hz, params.r_over_q_ohm,
                             params.loaded_q), operation=llrf.operation)


def _pulsed(params, rom, plant, dplant, t_s, llrf, rf_loop, i0, phi_b, v0, lines, series, tol,
            x_lines, x_mic):
    """The two pulsed cases and the fitted piezo pulse."""
    tau = 1 / params.omega_half
    ib = beam_current(i0, phi_b)
    n_lead = int(round(PULSE_LEAD_MS * 1e-3 / t_s))
    n_fill = max(int(round(llrf.fill_ms * 1e-3 / t_s)), 1)
    n_flat = max(int(round(llrf.flattop_ms * 1e-3 / t_s)), 1)
    n_decay = max(int(round(max(3 * tau, llrf.fill_ms * 1e-3) / t_s)), 1)
    n = n_lead + n_fill + n_flat + n_decay
    t = np.arange(n) * t_s
    t_fill = n_fill * t_s
    fill_drive = v0 / (2 * (1 - math.exp(-t_fill / tau)))
    setpoint = np.zeros(n, complex)
    ff = np.zeros(n, complex)
    beam = np.zeros(n, complex)
    k = np.arange(n_fill)
    setpoint[n_lead:n_lead + n_fill] = 2 * fill_drive * (1 - np.exp(-k * t_s / tau))
    ff[n_lead:n_lead + n_fill] = fill_drive
    flat = slice(n_lead + n_fill, n_lead + n_fill + n_flat)
    setpoint[flat] = v0
    ff[flat] = drive_for(params, v0, 0.0, i0, phi_b)
    beam[flat] = ib
    gate = np.zeros(n, dtype=bool)
    gate[n_lead:n_lead + n_fill + n_flat] = True
    window = np.zeros(n, dtype=bool)
    window[flat] = True
    f_mic = microphonic_force_n(t, lines)
    p_he = helium_pressure_mbar(t, llrf.helium_pressure_ripple_mbar, llrf.helium_pressure_ripple_hz)
    ext = None if series is None else series.at(t)
    common = dict(rf_loop=rf_loop, feedback=gate, detuning_offset_hz=llrf.predetuning_hz)
    with timed(logger, "llrf: piezo feedforward fit"):
        quiet = simulate(params, dplant, t_s, setpoint, ff, beam, **common)
        # the fit's grid: 10 us, starts over the lead time and the fill, widths 0.5 ... 4 ms
        step = max(int(round(10e-6 / t_s)), 1)
        tg = t[::step]
        pulse = fit_piezo_feedforward(plant.a, plant.b, plant.c, plant.d, tg,
                                      quiet.detuning_hz[::step], window[::step],
                                      np.arange(0.0, (n_lead + n_fill) * t_s, 0.1e-3),
                                      np.array([0.5, 1.0, 1.5, 2.0, 3.0, 4.0]) * 1e-3)
    cases, signals = {}, {}
    for name, force in (("pulsed", None), ("pulsed_piezo", pulse.force_n(t))):
        with timed(logger, f"llrf: {name} ({n} samples)"):
            s = simulate(params, dplant, t_s, setpoint, ff, beam, tuner_force_n=force,
                         microphonic_force_n=f_mic, helium_pressure_mbar=p_he,
                         external_detuning_hz=ext, initial_state=x_lines, **common)
        cases[name] = {"description": CASES[name],
                       **case_metrics(s, window, llrf.predetuning_hz, tol)}
        parts = {"microphonics": _source_detuning(rom, t, 0, f_mic, x_mic),
                 "helium": _source_detuning(rom, t, 2, p_he, x_lines - x_mic),
                 "piezo": _source_detuning(rom, t, 0, np.zeros(n) if force is None else force)}
        parts["lorentz"] = s.detuning_mechanical_hz - sum(parts.values())
        signals[name] = _record(s, {**parts, **({} if ext is None else {"measured": ext}),
                                    "static": s.detuning_static_hz})
        signals[name]["flattop"] = window[::max(1, -(-n // MAX_RECORDED_SAMPLES))]
    piezo = {**pulse.to_dict(), "pulse_start_ms_before_rf": (n_lead * t_s - pulse.start_s) * 1e3,
             "timeline_ms": {"rf_on": n_lead * t_s * 1e3, "fill_end": (n_lead + n_fill) * t_s * 1e3,
                             "flattop_end": (n_lead + n_fill + n_flat) * t_s * 1e3,
                             "end": n * t_s * 1e3}}
    return cases, signals, piezo
