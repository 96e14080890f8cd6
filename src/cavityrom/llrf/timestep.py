"""Sampled-data time-domain simulation of the cavity, its RF loop and the mechanics.

One sample k of length T (s), in this order:

1. Detuning ``Δf_k = C_det z_k + D_det u_k + Δf_static,k + Δf_ext,k`` (Hz), with
   ``u_k = [F_k, Eacc²_k, p_k]`` and ``F_k`` the tuner force (external + mechanical controller +
   microphonic force).
2. RF controller (digital): measured ``V_m = V_{k−d}`` (``d = round(loop_delay/T)`` samples, the
   initial voltage before the first d samples), error ``e_k = V_set,k − V_m``, complex PI
   ``V_fwd,k = V_ff,k + K_p e_k + K_i T Σ_{j≤k} e_j``; open loop ``V_fwd,k = V_ff,k``. Optional
   clipping ``|V_fwd| ≤ max_forward_v`` (klystron saturation; the integrator holds while clipped).
3. Cavity: ``V_fwd,k`` and ``I_b,k`` held over the step (zero-order hold of the DAC); the envelope
   equation of :mod:`cavityrom.llrf.cavity` integrated with an exponential integrator, exact for
   a constant detuning, with the mean detuning over the step and the first term of its slope
   (``i Δω' T³/12`` times the drive term). The continuous part of the detuning (modal states and
   the instantaneous Lorentz feedthrough) is predicted linear from its value and one-sided slope
   at ``t_k`` (from the state equations, so that a drive step at a sample instant costs nothing),
   then corrected with the parabola through ``Δf_k``, ``Δf'_k`` and the predicted ``Δf_{k+1}``
   (one predictor-corrector pass: third order in the detuning's variation); the external series
   is linear between samples, the held inputs' feedthrough and the static offset are held.
4. Mechanics: exact ZOH of force and pressure; Eacc² over the step is the parabola through
   ``|V_k|²``, its slope at ``t_k`` and ``|V_{k+1}|²`` (see
   :func:`cavityrom.llrf.mechanics.discretize`).
5. Optional mechanical controller on the end displacement y: a continuous ``(Ac, Bc, Cc, Dc)``
   sampled with ZOH, positive feedback ``F_c = Cc x_c + Dc y`` added to the tuner force (the
   algebraic loop of the feedthroughs solved exactly).

Validity: ``T ω½ ≤ 0.1`` (:data:`MAX_T_OMEGA_HALF`); the detuning rate must be resolved by T.

Examples
--------
>>> from cavityrom.llrf.cavity import CavityParameters
>>> from cavityrom.llrf.mechanics import static_plant
>>> p = CavityParameters(1.3e9, 1036.0, 3e6, 1.038)
>>> s = simulate(p, static_plant(), 1e-6, setpoint=np.zeros(5000), feedforward=1e6, feedback=False)
>>> round(float(abs(s.voltage[-1])) / 2e6, 6)     # 1 − exp(−ω½ t) at t = 4999 µs
0.998892
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

from ..errors import InputError
from .cavity import MAX_T_OMEGA_HALF, CavityParameters
from .mechanics import DiscreteMechanics, MechanicalPlant, discretize

__all__ = ["MAX_T_OMEGA_HALF", "RFLoop", "MechanicalController", "Signals", "simulate",
           "pulse_tables", "check_sample_time"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RFLoop:
    """The digital RF controller.

    Parameters
    ----------
    kp : float
        Proportional gain (dimensionless, V_fwd per V of error).
    ki_per_s : float
        Integral gain K_i (1/s): the integral term is K_i T Σ e.
    loop_delay_s : float
        Loop delay (s), rounded to whole samples.
    enabled : bool
        False: open loop, V_fwd = V_ff.
    max_forward_v : float or None
        Clip |V_fwd| to this (V, referred to the cavity); None: no clipping.
    """

    kp: float = 0.0
    ki_per_s: float = 0.0
    loop_delay_s: float = 0.0
    enabled: bool = True
    max_forward_v: float | None = None

    def delay_samples(self, sample_time_s: float) -> int:
        """d = round(loop_delay/T)."""
        return int(round(self.loop_delay_s / sample_time_s))


@dataclass(frozen=True)
class MechanicalController:
    """A continuous compensator on the end displacement (m) giving a tuner force (N).

    ``dx_c/dt = Ac x_c + Bc y``, ``F = Cc x_c + Dc y`` (positive feedback: F is added to the tuner
    force as it is). Sampled with ZOH at the simulation's T.

    Parameters
    ----------
    a : array_like, shape (nc, nc)
    b : array_like, shape (nc, 1)
    c : array_like, shape (1, nc)
    d : array_like, shape (1, 1)
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))

    def with_feedthrough(self, plant_feedthrough_m_per_n: float) -> "MechanicalController":
        """The controller's state equation with the plant's direct feedthrough D_p (y = y_x +
        D_p F, F = Cc x_c + Dc y) taken inside, driven by y_x, the output without the
        controller's own force: ``A' = Ac + Bc D_p Cc/(1 − Dc D_p)``, ``B' = Bc/(1 − Dc D_p)``.

        Sampling the loop through D_p instead (x_c sees y a sample late) is explicit Euler on
        the stiff pole that the static residual and a high-gain observer make (−F L ΔD, about
        −5e6 1/s for the default cavity's controller around its detuning plant: unstable at
        T = 1 us); here it is inside the exact exponential of the sampled controller.
        """
        a = np.atleast_2d(np.asarray(self.a, dtype=float)) if np.size(self.a) else np.zeros((0, 0))
        nc = a.shape[0]
        b = np.asarray(self.b, dtype=float).reshape(nc, 1)
        c = np.asarray(self.c, dtype=float).reshape(1, nc)
        d = float(np.asarray(self.d, dtype=float).reshape(()))
        g = 1.0 / (1.0 - d * plant_feedthrough_m_per_n)
        return MechanicalController(a + b @ c * (plant_feedthrough_m_per_n * g), b * g, c,
                                    np.array([[d]]))

    def discretize(self, sample_time_s: float):
        """(Φc, Γc, Cc, Dc) of the ZOH sampling."""
        a = np.atleast_2d(np.asarray(self.a, dtype=float)) if np.size(self.a) else np.zeros((0, 0))
        nc = a.shape[0]
        b = np.asarray(self.b, dtype=float).reshape(nc)
        c = np.asarray(self.c, dtype=float).reshape(nc)
        d = float(np.asarray(self.d, dtype=float).reshape(()))
        aug = np.zeros((nc + 1, nc + 1))
        aug[:nc, :nc] = a * sample_time_s
        aug[:nc, nc] = b * sample_time_s
        ex = scipy.linalg.expm(aug)
        return ex[:nc, :nc].copy(), ex[:nc, nc].copy(), c, d


@dataclass
class Signals:
    """Per-sample records of a simulation (sample k: the state at t = kT, the drive over the step).

    Attributes
    ----------
    time_s, voltage, forward, forward_power_w, reflected_power_w, beam_current_a,
    detuning_hz, detuning_mechanical_hz, detuning_external_hz, detuning_static_hz,
    end_displacement_m, tuner_force_n, amplitude_error_relative, phase_error_deg : numpy.ndarray
        ``voltage`` and ``forward`` complex (V); ``detuning_hz`` the total (Hz), the sum of its
        mechanical (plant output: modes + feedthrough, Lorentz included), external (the user's
        series) and static (offset) parts; ``tuner_force_n`` the actuator force (external +
        mechanical controller, without the microphonic force); the errors against the setpoint
        (NaN where the setpoint is zero).
    final_state : numpy.ndarray
        The mechanical state x after the last sample (original plant basis).
    final_voltage : complex
        V after the last sample.
    """

    time_s: np.ndarray
    voltage: np.ndarray
    forward: np.ndarray
    forward_power_w: np.ndarray
    reflected_power_w: np.ndarray
    beam_current_a: np.ndarray
    detuning_hz: np.ndarray
    detuning_mechanical_hz: np.ndarray
    detuning_external_hz: np.ndarray
    detuning_static_hz: np.ndarray
    end_displacement_m: np.ndarray
    tuner_force_n: np.ndarray
    amplitude_error_relative: np.ndarray
    phase_error_deg: np.ndarray
    final_state: np.ndarray
    final_voltage: complex


@njit(cache=True)
def _cavity_step(v, drive, omega_half, t_s, decay_half, dw_mean, dw_slope):
    """V after one step: exact for a constant detuning, plus the first term of its slope."""
    a = complex(-omega_half, dw_mean)
    half = decay_half * complex(math.cos(0.5 * dw_mean * t_s), math.sin(0.5 * dw_mean * t_s))
    ex = half * half
    corr = half * complex(0.0, dw_slope * t_s * t_s * t_s / 12.0)
    return ex * v + ((ex - 1.0) / a + corr) * drive


@njit(cache=True)
def _kernel(t_s, omega_half, r_l, e2_per_v2, v0, v_set, v_ff, i_b, kp, ki_t, delay, feedback,
            vmax, banded, phi, phi_lo, phi_di, phi_up, gam, h0e, hde, hpe, ca, cb, cm, dm, z0,
            f_ext, f_mic, press, offset_hz, ext_hz, has_ctrl, phic, gamc, cc, dc, xc0,
            out_v, out_fwd, out_mech, out_y, out_force, out_pf, out_pr, out_amp, out_ph, z_final):
    n_samp = v_set.shape[0]
    decay_half = math.exp(-0.5 * omega_half * t_s)
    rad2deg = 180.0 / math.pi
    n = z0.shape[0]
    nc = xc0.shape[0]
    two_pi = 2.0 * math.pi
    z = z0.copy()
    base = np.empty(n)
    xc = xc0.copy()
    xcn = np.empty(nc)
    v = v0
    integ = 0.0 + 0.0j
    dy_f = dm[0, 0]
    k_s = dm[1, 1]                      # instantaneous Lorentz detuning (Hz per (MV/m)²)
    # detuning at the end of the step per E²_{k+1}: C_det hp + K_s
    cgp = k_s
    for i in range(n):
        cgp += cm[1, i] * hpe[i]
    for k in range(n_samp):
        e2 = (v.real * v.real + v.imag * v.imag) * e2_per_v2
        p_k = press[k]
        f_other = f_ext[k] + f_mic[k]
        # outputs of the mechanics at k
        yx = dm[0, 1] * e2 + dm[0, 2] * p_k + dy_f * f_other
        fcx = k_s * e2
        fdot = 0.0
        for i in range(n):
            yx += cm[0, i] * z[i]
            fcx += cm[1, i] * z[i]
            fdot += ca[i] * z[i]
        uc = 0.0
        if has_ctrl:
            s = dc * yx
            for i in range(nc):
                s += cc[i] * xc[i]
            uc = s / (1.0 - dc * dy_f)
        y = yx + dy_f * uc
        force = f_other + uc
        held = dm[1, 0] * force + dm[1, 2] * p_k + offset_hz[k]   # held over the step
        out_mech[k] = fcx + dm[1, 0] * force + dm[1, 2] * p_k
        out_y[k] = y
        out_force[k] = f_ext[k] + uc
        # RF controller
        if k >= delay:
            vm = out_v[k - delay] if delay > 0 else v
        else:
            vm = v0
        vf = v_ff[k]
        if feedback[k]:
            e = v_set[k] - vm
            integ += e
            vf = vf + kp * e + ki_t * integ
            if vmax > 0.0 and abs(vf) > vmax:
                integ -= e
                vf = v_ff[k] + kp * e + ki_t * integ
                vf = vf * (vmax / abs(vf))
        elif vmax > 0.0 and abs(vf) > vmax:
            vf = vf * (vmax / abs(vf))
        out_fwd[k] = vf
        out_v[k] = v
        out_pf[k] = (vf.real * vf.real + vf.imag * vf.imag) / r_l
        vr = v - vf
        out_pr[k] = (vr.real * vr.real + vr.imag * vr.imag) / r_l
        vs = v_set[k]
        if vs != 0:
            ratio = v / vs
            out_amp[k] = abs(ratio) - 1.0
            out_ph[k] = math.atan2(ratio.imag, ratio.real) * rad2deg
        else:
            out_amp[k] = math.nan
            out_ph[k] = math.nan
        drive = 2.0 * omega_half * vf - omega_half * r_l * i_b[k]
        ext_k = ext_hz[k]
        ext_next = ext_hz[k + 1] if k + 1 < n_samp else ext_k
        ext_mean = 0.5 * (ext_k + ext_next)
        ext_slope = (ext_next - ext_k) / t_s
        # one-sided derivatives at t_k+ (the drive of this step)
        dv0 = complex(-omega_half, two_pi * (fcx + held + ext_k)) * v + drive
        e2d = 2.0 * e2_per_v2 * (v.real * dv0.real + v.imag * dv0.imag)
        fdot += cb[0] * force + cb[1] * e2 + cb[2] * p_k + k_s * e2d
        # mechanics: all but the E²_{k+1} term
        if banded:
            for i in range(n):
                base[i] = (phi_di[i] * z[i] + h0e[i] * e2 + hde[i] * e2d + gam[i, 0] * force
                           + gam[i, 2] * p_k)
            for i in range(1, n):
                base[i] += phi_lo[i] * z[i - 1]
            for i in range(n - 1):
                base[i] += phi_up[i] * z[i + 1]
        else:
            for i in range(n):
                s = h0e[i] * e2 + hde[i] * e2d + gam[i, 0] * force + gam[i, 2] * p_k
                for j in range(n):
                    s += phi[i, j] * z[j]
                base[i] = s
        cbase = 0.0
        for i in range(n):
            cbase += cm[1, i] * base[i]
        # predictor: continuous detuning linear over the step
        f_mean = fcx + 0.5 * fdot * t_s
        v1 = _cavity_step(v, drive, omega_half, t_s, decay_half, two_pi * (f_mean + held + ext_mean),
                          two_pi * (fdot + ext_slope))
        e2n = (v1.real * v1.real + v1.imag * v1.imag) * e2_per_v2
        # corrector: the parabola through f_k, f'_k, f_{k+1}
        c2 = cbase + cgp * e2n - fcx - fdot * t_s
        f_mean = fcx + 0.5 * fdot * t_s + c2 / 3.0
        v1 = _cavity_step(v, drive, omega_half, t_s, decay_half, two_pi * (f_mean + held + ext_mean),
                          two_pi * (fdot + c2 / t_s + ext_slope))
        e2n = (v1.real * v1.real + v1.imag * v1.imag) * e2_per_v2
        for i in range(n):
            z[i] = base[i] + hpe[i] * e2n
        if has_ctrl:
            for i in range(nc):
                s = gamc[i] * yx
                for j in range(nc):
                    s += phic[i, j] * xc[j]
                xcn[i] = s
            for i in range(nc):
                xc[i] = xcn[i]
        v = v1
    for i in range(n):
        z_final[i] = z[i]
    return v


def check_sample_time(params: CavityParameters, sample_time_s: float) -> float:
    """Validate T: finite, > 0 and ``T ω½ ≤ MAX_T_OMEGA_HALF``.

    Parameters
    ----------
    params : CavityParameters
    sample_time_s : float

    Returns
    -------
    float
        T (s).
    """
    t_s = float(sample_time_s)
    if not (math.isfinite(t_s) and t_s > 0):
        raise InputError("sample_time_s", f"must be > 0 s, got {sample_time_s!r}")
    if t_s * params.omega_half > MAX_T_OMEGA_HALF:
        raise InputError("sample_time_s", f"T*omega_half must be <= {MAX_T_OMEGA_HALF} (T <= "
                         f"{MAX_T_OMEGA_HALF / params.omega_half:.4g} s for Q_L {params.loaded_q:g}), "
                         f"got T = {t_s:g} s (T*omega_half = {t_s * params.omega_half:.3g})")
    return t_s


def _series(name: str, value, n: int, dtype) -> np.ndarray:
    if value is None:
        return np.zeros(n, dtype=dtype)
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim == 0:
        return np.full(n, arr, dtype=dtype)
    if arr.shape != (n,):
        raise InputError(name, f"must be a scalar or an array of {n} samples, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(name, "must be finite")
    return np.ascontiguousarray(arr)


def simulate(params: CavityParameters, plant: MechanicalPlant | DiscreteMechanics,
             sample_time_s: float, setpoint, feedforward=0.0, beam_current=None, *,
             rf_loop: RFLoop | None = None, feedback: bool | None = None,
             tuner_force_n=None, microphonic_force_n=None, helium_pressure_mbar=None,
             detuning_offset_hz=0.0, external_detuning_hz=None,
             mechanical_controller: MechanicalController | None = None,
             initial_voltage: complex = 0.0, initial_state=None,
             initial_controller_state=None) -> Signals:
    """Simulate the sampled RF loop, the cavity envelope and the mechanics.

    Parameters
    ----------
    params : CavityParameters
    plant : MechanicalPlant or DiscreteMechanics
        The mechanics (a :class:`DiscreteMechanics` of the same T is reused as it is).
    sample_time_s : float
        T (s); ``T ω½ ≤ 0.1``.
    setpoint : array_like, complex, shape (N,)
        V_set per sample (V); its length sets N.
    feedforward : complex or array_like, shape (N,)
        V_ff per sample (V).
    beam_current : complex or array_like, shape (N,), optional
        Complex beam current I_b = I₀ e^{−iφ_b} per sample (A); none by default.
    rf_loop : RFLoop, optional
        Gains, delay and clipping; open loop by default.
    feedback : bool or array_like of bool, shape (N,), optional
        Overrides ``rf_loop.enabled``: for every sample, or per sample (a pulse closes the loop
        over fill and flat top and opens it for the decay; the integral is held while open).
    tuner_force_n, microphonic_force_n, helium_pressure_mbar : float or array_like, optional
        Inputs per sample (held over the step).
    detuning_offset_hz : float or array_like
        Static detuning offset per sample (Hz; held over the step).
    external_detuning_hz : array_like, optional
        A detuning series added to the plant's (Hz; linear between samples).
    mechanical_controller : MechanicalController, optional
    initial_voltage : complex
        V at t = 0 (and the measured voltage before the first d samples).
    initial_state : array_like, shape (n,), optional
        Mechanical state at t = 0 (zero by default).
    initial_controller_state : array_like, optional
        The mechanical controller's state at t = 0 (zero by default).

    Returns
    -------
    Signals
    """
    t_s = check_sample_time(params, sample_time_s)
    v_set = np.asarray(setpoint, dtype=complex)
    if v_set.ndim != 1 or v_set.size == 0:
        raise InputError("setpoint", f"must be a non-empty 1-D array (one value per sample), "
                         f"got shape {v_set.shape}")
    n = v_set.size
    v_set = _series("setpoint", v_set, n, complex)
    v_ff = _series("feedforward", feedforward, n, complex)
    i_b = _series("beam_current", beam_current, n, complex)
    f_ext = _series("tuner_force_n", tuner_force_n, n, float)
    f_mic = _series("microphonic_force_n", microphonic_force_n, n, float)
    press = _series("helium_pressure_mbar", helium_pressure_mbar, n, float)
    offset = _series("detuning_offset_hz", detuning_offset_hz, n, float)
    ext = _series("external_detuning_hz", external_detuning_hz, n, float)
    loop = rf_loop or RFLoop(enabled=False)
    if feedback is None or np.ndim(feedback) == 0:
        on = loop.enabled if feedback is None else bool(feedback)
        gate = np.full(n, on, dtype=np.bool_)
    else:
        gate = np.asarray(feedback, dtype=np.bool_)
        if gate.shape != (n,):
            raise InputError("feedback", f"must be one bool or one per sample ({n}), got shape "
                                         f"{gate.shape}")
    delay = loop.delay_samples(t_s)
    if delay < 0:
        raise InputError("rf_loop.loop_delay_s", f"must be >= 0 s, got {loop.loop_delay_s!r}")
    for name, val in (("rf_loop.kp", loop.kp), ("rf_loop.ki_per_s", loop.ki_per_s)):
        if not math.isfinite(val):
            raise InputError(name, f"must be finite, got {val!r}")
    vmax = 0.0 if loop.max_forward_v is None else float(loop.max_forward_v)
    if loop.max_forward_v is not None and not vmax > 0:
        raise InputError("rf_loop.max_forward_v", f"must be > 0 V or None, got {loop.max_forward_v!r}")
    if isinstance(plant, DiscreteMechanics):
        if not math.isclose(plant.sample_time_s, t_s, rel_tol=1e-12):
            raise InputError("plant", f"sampled at {plant.sample_time_s:g} s, not at T = {t_s:g} s")
        dmech = plant
    else:
        dmech = discretize(plant, t_s)
    nx = dmech.phi_di.size
    z0 = np.zeros(nx)
    if initial_state is not None:
        x0 = np.asarray(initial_state, dtype=float)
        if x0.shape != (nx,):
            raise InputError("initial_state", f"must have {nx} entries, got shape {x0.shape}")
        z0 = dmech.to_modal(x0)
    if mechanical_controller is not None:
        dp = float(dmech.d[0, 0])
        if dp * float(np.asarray(mechanical_controller.d).reshape(())) == 1.0:
            raise InputError("mechanical_controller.d", "closes an algebraic loop of gain 1")
        phic, gamc, cc, dc = mechanical_controller.with_feedthrough(dp).discretize(t_s)
        cc, dc = np.asarray(mechanical_controller.c, float).reshape(-1), \
            float(np.asarray(mechanical_controller.d).reshape(()))
        xc0 = np.zeros(phic.shape[0]) if initial_controller_state is None else \
            np.asarray(initial_controller_state, dtype=float).reshape(phic.shape[0])
        has_ctrl = True
    else:
        phic, gamc, cc, xc0 = np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.zeros(0)
        dc, has_ctrl = 0.0, False
    ca = np.ascontiguousarray(dmech.c[1] @ dmech.a) if nx else np.zeros(0)
    cb = np.ascontiguousarray(dmech.c[1] @ dmech.b) if nx else np.zeros(3)
    out_v = np.empty(n, complex)
    out_fwd = np.empty(n, complex)
    out_mech = np.empty(n)
    out_y = np.empty(n)
    out_force = np.empty(n)
    z_final = np.empty(nx)
    out_pf, out_pr, out_amp, out_ph = (np.empty(n) for _ in range(4))
    v_end = _kernel(t_s, params.omega_half, params.loaded_resistance_ohm, params.eacc2_per_v2,
                    complex(initial_voltage), v_set, v_ff, i_b, float(loop.kp),
                    float(loop.ki_per_s) * t_s, delay, gate, vmax, dmech.banded,
                    np.ascontiguousarray(dmech.phi), dmech.phi_lo, dmech.phi_di, dmech.phi_up,
                    np.ascontiguousarray(dmech.gamma), dmech.h0_eacc2, dmech.hd_eacc2,
                    dmech.hp_eacc2, ca, cb,
                    np.ascontiguousarray(dmech.c), np.ascontiguousarray(dmech.d), z0, f_ext, f_mic,
                    press, offset, ext, has_ctrl, phic, gamc, cc, float(dc), xc0,
                    out_v, out_fwd, out_mech, out_y, out_force, out_pf, out_pr, out_amp, out_ph,
                    z_final)
    x_final = dmech.transform @ z_final if nx else np.zeros(0)
    return Signals(
        time_s=np.arange(n) * t_s, voltage=out_v, forward=out_fwd,
        forward_power_w=out_pf, reflected_power_w=out_pr,
        beam_current_a=i_b, detuning_hz=out_mech + ext + offset, detuning_mechanical_hz=out_mech,
        detuning_external_hz=ext, detuning_static_hz=offset, end_displacement_m=out_y,
        tuner_force_n=out_force, amplitude_error_relative=out_amp, phase_error_deg=out_ph,
        final_state=x_final, final_voltage=complex(v_end))


def pulse_tables(n_fill: int, n_flat: int, n_decay: int, v_flat, fill_drive, flat_drive,
                 beam=0.0):
    """Setpoint, feedforward and beam tables of one RF pulse (fill, flat top, decay).

    Parameters
    ----------
    n_fill, n_flat, n_decay : int
        Samples of each part.
    v_flat : complex
        Flat-top setpoint (V); the setpoint is zero during fill and decay.
    fill_drive, flat_drive : complex
        Feedforward V_fwd during fill and flat top (zero during decay).
    beam : complex
        I_b during the flat top.

    Returns
    -------
    tuple of numpy.ndarray
        (setpoint, feedforward, beam_current), complex, each of n_fill + n_flat + n_decay samples.
    """
    for name, val in (("n_fill", n_fill), ("n_flat", n_flat), ("n_decay", n_decay)):
        if int(val) < 0:
            raise InputError(name, f"must be >= 0, got {val!r}")
    n = n_fill + n_flat + n_decay
    vset = np.zeros(n, complex)
    vff = np.zeros(n, complex)
    ib = np.zeros(n, complex)
    vset[n_fill:n_fill + n_flat] = v_flat
    vff[:n_fill] = fill_drive
    vff[n_fill:n_fill + n_flat] = flat_drive
    ib[n_fill:n_fill + n_flat] = beam
    return vset, vff, ib
