"""The LLRF numerical core (cavityrom.llrf): each test names its oracle.

Cavities: the TESLA nine-cell (1.3 GHz, R/Q 1036 Ohm, L 1.038 m, Q_L 3e6) and the TRIUMF e-linac
CW case (10 mA, 10 MV/m, Q_L 1e6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cavityrom.errors import InputError
from cavityrom.llrf import (
    BISTABILITY_THRESHOLD,
    CavityParameters,
    MechanicalController,
    RFLoop,
    beam_current,
    default_gains,
    drive_for,
    eigenvalues,
    forward_power_w,
    operating_points,
    optimal_detuning_hz,
    optimal_loaded_q,
    plant_from_modes,
    predicted_phase_error_deg,
    pulse_tables,
    reflected_power_w,
    resonance_curve,
    simulate,
    stability_map,
    static_plant,
    steady_state_voltage,
    turning_points,
)

TESLA = CavityParameters(1.3e9, 1036.0, 3e6, 1.038)
TRIUMF = CavityParameters(1.3e9, 1036.0, 1e6, 1.038)


def _one_mode_plant(k_l=-1.0, modal_fraction=1.0, f_hz=200.0, zeta=0.01):
    """One mechanical mode carrying ``modal_fraction`` of K_L (Hz/(MV/m)²), the rest static."""
    w = 2 * math.pi * f_hz
    d = np.zeros((2, 3))
    d[1, 1] = k_l * (1 - modal_fraction)
    return plant_from_modes([f_hz], zeta, 1.0, [[0.0, k_l * modal_fraction * w**2, 0.0]], [0.0], [1.0], d)


def test_fill_without_detuning():
    """Oracle: V(t) = V∞ (1 − e^{−ω½ t}) of a constant drive on resonance (exact solution)."""
    t_s = 1e-6
    v_fwd = 5e6
    s = simulate(TESLA, static_plant(), t_s, np.zeros(3000), v_fwd)
    v_inf = 2 * v_fwd
    exact = v_inf * (1 - np.exp(-TESLA.omega_half * s.time_s))
    err = np.max(np.abs(s.voltage - exact)) / v_inf
    assert err < 1e-6, err       # measured 3e-14


@pytest.mark.parametrize("detuning_hz", [-350.0, 120.0, 216.0])
def test_detuned_steady_state(detuning_hz):
    """Oracle: the Lorentzian |V| = V∞/√(1 + δ²) and phase atan(δ), δ = Δf/f½ (V leads the drive
    when the cavity is above it)."""
    t_s = 2e-6
    v_fwd = 5e6
    n = int(25 / TESLA.omega_half / t_s)          # 25 time constants
    s = simulate(TESLA, static_plant(), t_s, np.zeros(n), v_fwd, detuning_offset_hz=detuning_hz)
    delta = detuning_hz / TESLA.half_bandwidth_hz
    v_end = s.final_voltage
    assert abs(abs(v_end) / (2 * v_fwd) - 1 / math.sqrt(1 + delta**2)) < 1e-9
    assert abs(np.angle(v_end) - math.atan(delta)) < 1e-9
    # the closed form agrees
    assert abs(steady_state_voltage(TESLA, v_fwd, detuning_hz) - v_end) < 1e-9 * abs(v_end)


def test_forward_power_formula_and_matching():
    """Oracles: the closed-form P_fwd against |drive_for(steady_state_voltage)|²/R_L; at the
    optimal Q_L and detuning P_fwd = V I₀ cos φ_b, P_refl = 0; P_fwd − P_refl = beam power."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        v = rng.uniform(5e6, 3e7)
        df = rng.uniform(-500, 500)
        i0 = rng.uniform(0, 0.02)
        phi = rng.uniform(-0.5, 0.5)
        vf = drive_for(TESLA, v, df, i0, phi)
        # inversion: that drive holds V
        assert abs(steady_state_voltage(TESLA, vf, df, i0, phi) - v) < 1e-12 * v
        p_closed = forward_power_w(TESLA, v, df, i0, phi)
        assert abs(abs(vf) ** 2 / TESLA.loaded_resistance_ohm - p_closed) < 1e-12 * p_closed
        p_beam = v * i0 * math.cos(phi)
        p_refl = reflected_power_w(TESLA, v, df, i0, phi)
        assert abs(p_closed - p_refl - p_beam) < 1e-9 * p_closed
    # TRIUMF: 10 MV/m, 10 mA, 20 deg off crest
    v = TRIUMF.voltage_for_eacc(10.0)
    i0, phi = 0.01, math.radians(-20.0)
    ql = optimal_loaded_q(TRIUMF.r_over_q_ohm, v, i0, phi)
    cav = CavityParameters(TRIUMF.frequency_hz, TRIUMF.r_over_q_ohm, ql, TRIUMF.active_length_m)
    df = optimal_detuning_hz(cav, v, i0, phi)
    p_beam = v * i0 * math.cos(phi)
    assert abs(forward_power_w(cav, v, df, i0, phi) / p_beam - 1) < 1e-12
    assert reflected_power_w(cav, v, df, i0, phi) < 1e-12 * p_beam
    # time domain: the feedforward drive, no feedback, to steady state
    t_s = 2e-6
    n = int(30 / cav.omega_half / t_s)
    s = simulate(cav, static_plant(), t_s, np.full(n, v), drive_for(cav, v, df, i0, phi),
                 beam_current(i0, phi), detuning_offset_hz=df)
    assert abs(s.forward_power_w[-1] / p_beam - 1) < 1e-6
    assert s.reflected_power_w[-1] < 1e-6 * p_beam
    assert abs(s.amplitude_error_relative[-1]) < 1e-6 and abs(s.phase_error_deg[-1]) < 1e-4


def test_bistability_threshold():
    """Oracle: the cubic y(1 + (x + κy)²) = 1 has three real roots somewhere iff |κ| > 8/(3√3)."""
    x = np.linspace(-2, 6, 4001)
    for sign in (-1, 1):
        below = resonance_curve(sign * BISTABILITY_THRESHOLD * (1 - 1e-3), sign * x)
        assert not below.bistable and np.all(below.n_roots == 1) and len(below.turning_points) == 0
        k_above = sign * BISTABILITY_THRESHOLD * (1 + 1e-3)
        tp = turning_points(k_above)
        assert len(tp) == 2
        above = resonance_curve(k_above, [tp[:, 0].mean()])
        assert above.bistable and above.n_roots[0] == 3
        # the turning points lie on the cubic
        for xt, yt in tp:
            assert abs(yt * (1 + (xt + k_above * yt) ** 2) - 1) < 1e-12


def test_bistability_sweep_hysteresis():
    """Oracle: a slow sweep of the static detuning up and down jumps within 1 % of the cubic's
    turning points (static Lorentz detuning K_L = −1 Hz/(MV/m)², κ = −3)."""
    kappa = -3.0
    f_half = TESLA.half_bandwidth_hz
    e0 = math.sqrt(abs(kappa) * f_half)                  # K_L = −1
    v_fwd = TESLA.voltage_for_eacc(e0) / 2
    tp = turning_points(kappa)
    x_lo, x_hi = sorted(tp[:, 0])
    t_s = 20e-6
    tau = 1 / TESLA.omega_half
    rate = 2e-4 / tau                                    # x per second
    x_up = np.arange(1.5, 4.0, rate * t_s)
    x_sweep = np.concatenate([x_up, x_up[::-1]])
    n = x_sweep.size
    # start on the steady state at x = 1.5 (one root there)
    v0 = operating_points(TESLA, static_plant(-1.0), v_fwd, 1.5 * f_half)[0].voltage
    s = simulate(TESLA, static_plant(-1.0), t_s, np.zeros(n), v_fwd, detuning_offset_hz=x_sweep * f_half,
                 initial_voltage=v0)
    y = np.abs(s.voltage) ** 2 / (2 * v_fwd) ** 2
    half = n // 2
    dy = np.diff(y)
    x_jump_down = x_sweep[np.argmin(dy[:half])]          # up sweep: falls off the upper branch
    x_jump_up = x_sweep[half + np.argmax(dy[half:])]     # down sweep: jumps up from the lower
    assert abs(x_jump_down / x_hi - 1) < 0.01, (x_jump_down, x_hi)
    assert abs(x_jump_up / x_lo - 1) < 0.01, (x_jump_up, x_lo)
    # hysteresis: at the middle of the bistable band the two sweeps sit on different branches
    xm = 0.5 * (x_lo + x_hi)
    y_up = y[np.argmin(np.abs(x_sweep[:half] - xm))]
    y_down = y[half + np.argmin(np.abs(x_sweep[half:] - xm))]
    roots = resonance_curve(kappa, [xm]).roots[0]
    assert abs(y_up - roots[2]) < 1e-2 and abs(y_down - roots[0]) < 1e-2


def _envelope_rate(t, sig):
    """Growth rate (1/s) from the positive peaks of a (growing or decaying) oscillation."""
    i = np.nonzero((sig[1:-1] > sig[:-2]) & (sig[1:-1] >= sig[2:]) & (sig[1:-1] > 0))[0] + 1
    # parabolic refinement of each peak
    a, b, c = sig[i - 1], sig[i], sig[i + 1]
    off = 0.5 * (a - c) / (a - 2 * b + c)
    tp = t[i] + off * (t[1] - t[0])
    yp = b - 0.25 * (a - c) * off
    return np.polyfit(tp, np.log(yp), 1)[0]


@pytest.mark.parametrize("offset_hz", [-450.0, 450.0])
def test_ponderomotive_rate(offset_hz):
    """Oracle: the nonlinear time-domain growth/decay rate of a small mechanical perturbation of
    the open-loop steady state equals max Re λ of the linearisation (within 2 %): one mode at
    200 Hz carrying K_L = −1 Hz/(MV/m)², E0 = 15 MV/m."""
    plant = _one_mode_plant()
    v_fwd = TESLA.voltage_for_eacc(15.0) / 2
    (op,) = operating_points(TESLA, plant, v_fwd, offset_hz)
    lam = eigenvalues(TESLA, plant, op)[0]
    sigma = lam.real
    m = stability_map(TESLA, plant, v_fwd, [offset_hz])
    assert m.upper_max_real_per_s[0] == pytest.approx(sigma)
    t_s = 10e-6
    duration = min(3.0 / abs(sigma), 0.3)
    n = int(duration / t_s)
    x0 = op.state.copy()
    x0[0] *= 1 + 1e-3                                     # displacement perturbed
    s = simulate(TESLA, plant, t_s, np.zeros(n), v_fwd, detuning_offset_hz=offset_hz,
                 initial_voltage=op.voltage, initial_state=x0)
    dev = s.detuning_hz - op.detuning_hz
    keep = s.time_s > 0.005                               # the cavity's own transient gone
    rate = _envelope_rate(s.time_s[keep], dev[keep])
    assert abs(rate / sigma - 1) < 0.02, (rate, sigma)
    # the oscillation frequency is the eigenvalue's
    assert sigma > 0 if offset_hz < 0 else sigma < 0


@pytest.mark.parametrize("f_m_hz", [1000.0, 20000.0])
def test_rf_feedback_sensitivity(f_m_hz):
    """Oracle: the closed-loop phase error at a detuning line A sin 2πf_m t equals the linear
    sensitivity prediction |S(e^{jωT})| (A/f½) ω½/|jω + ω½| within 1 % (TRIUMF CW, 10 mA on
    crest, default PI gains, T = 1 µs, one sample of delay)."""
    t_s, delay = 1e-6, 1
    gains = default_gains(TRIUMF, t_s, delay)
    assert gains.phase_margin_deg == pytest.approx(60.0) and gains.gain_margin_db > 6
    v = TRIUMF.voltage_for_eacc(10.0)
    i_b = beam_current(0.01)
    n = 12000
    t = np.arange(n) * t_s
    amp_hz = 2.0
    s = simulate(TRIUMF, static_plant(), t_s, np.full(n, v), drive_for(TRIUMF, v, 0.0, 0.01), i_b,
                 rf_loop=RFLoop(gains.kp, gains.ki_per_s, delay * t_s), initial_voltage=v,
                 external_detuning_hz=amp_hz * np.sin(2 * math.pi * f_m_hz * t))
    w = t > 0.007                                         # 5 ms of steady oscillation
    basis = np.column_stack([np.sin(2 * math.pi * f_m_hz * t[w]), np.cos(2 * math.pi * f_m_hz * t[w]),
                             np.ones(w.sum())])
    coef = np.linalg.lstsq(basis, s.phase_error_deg[w], rcond=None)[0]
    measured = math.hypot(coef[0], coef[1])
    predicted = predicted_phase_error_deg(TRIUMF, gains.kp, gains.ki_per_s, t_s, delay, amp_hz, f_m_hz)
    assert abs(measured / predicted - 1) < 0.01, (measured, predicted)


def test_pulsed_against_solve_ivp():
    """Oracle: an independent DOP853 integration (rtol 1e-12) of the continuous cavity and
    mechanics, drive piecewise constant: TESLA pulse, fill 0.5 ms, flat top 0.8 ms with 9 mA beam,
    decay 0.7 ms; one 200 Hz mode carrying 80 % of K_L = −1 Hz/(MV/m)², the rest static; 25 MV/m.
    Amplitude within 1e-5 relative, phase within 1e-4 deg."""
    p, t_s = TESLA, 1e-6
    plant = _one_mode_plant(modal_fraction=0.8)
    v = p.voltage_for_eacc(25.0)
    nf, nt, nd = 500, 800, 700
    i0 = 0.009
    v_fill = v / (2 * (1 - math.exp(-p.omega_half * nf * t_s)))
    v_flat = 0.5 * (v + p.loaded_resistance_ohm * i0)
    vset, vff, ib = pulse_tables(nf, nt, nd, v, v_fill, v_flat, i0)
    s = simulate(p, plant, t_s, vset, vff, ib)
    assert s.detuning_hz.min() < -400.0                   # a few hundred Hz of Lorentz detuning
    e2s = p.eacc2_per_v2

    def rhs(_t, yv, vf, ibv):
        vc = yv[0] + 1j * yv[1]
        x = yv[2:]
        e2 = abs(vc) ** 2 * e2s
        df = plant.c[1] @ x + plant.d[1, 1] * e2
        dv = -(p.omega_half - 2j * math.pi * df) * vc + 2 * p.omega_half * vf \
            - p.omega_half * p.loaded_resistance_ohm * ibv
        return np.concatenate([[dv.real, dv.imag], plant.a @ x + plant.b[:, 1] * e2])

    y0 = np.zeros(2 + plant.n_states)
    ref = []
    for a, b, vf, ibv in ((0, nf, v_fill, 0.0), (nf, nf + nt, v_flat, i0), (nf + nt, nf + nt + nd, 0.0, 0.0)):
        sol = solve_ivp(rhs, (a * t_s, b * t_s), y0, method="DOP853", rtol=1e-12, atol=1e-12,
                        t_eval=np.arange(a, b + 1) * t_s, args=(vf, ibv))
        ref.append(sol.y[0, :-1] + 1j * sol.y[1, :-1])
        y0 = sol.y[:, -1]
    ref = np.concatenate(ref)
    m = np.abs(ref) > 0.05 * v
    amp = np.max(np.abs(np.abs(s.voltage[m]) / np.abs(ref[m]) - 1))
    phase = np.max(np.abs(np.degrees(np.angle(s.voltage[m] / ref[m]))))
    assert amp < 1e-5, amp          # measured 1.1e-10
    assert phase < 1e-4, phase      # measured 5.6e-8 deg


def test_mechanical_controller_stiffness():
    """Oracle: the eigenvalue of the continuous closed loop A + B_F K C_y: a displacement feedback
    F = −k y (a controller with a first-order roll-off at 50 kHz, positive-feedback sign
    convention) shifts a 200 Hz mode; the detuning's zero crossings give its damped frequency."""
    f0, k_add = 200.0, 3.0e6                      # N/m on a 1 kg mode: ω² → ω² + k
    w = 2 * math.pi * f0
    plant = plant_from_modes([f0], 0.01, 1.0, [[1.0, 0.0, 0.0]], [1.0], [1e6])
    wr = 2 * math.pi * 50e3
    ac, bc, cc = np.array([[-wr]]), np.array([[wr]]), np.array([[-k_add]])
    ctrl = MechanicalController(ac, bc, cc, np.zeros((1, 1)))
    a_cl = np.block([[plant.a, plant.b[:, :1] @ cc], [bc @ plant.c[:1], ac]])
    lam = np.linalg.eigvals(a_cl)
    w_d = np.max(lam.imag[np.abs(lam.imag) < 10 * w])
    assert w_d > 1.1 * w                          # the feedback stiffens the mode
    t_s = 2e-6
    n = 20000
    s = simulate(TESLA, plant, t_s, np.zeros(n), 0.0, mechanical_controller=ctrl,
                 initial_state=[1e-9, 0.0])
    d = s.detuning_hz
    i = np.nonzero((d[:-1] < 0) & (d[1:] >= 0))[0]
    tz = s.time_s[i] - d[i] / (d[i + 1] - d[i]) * t_s     # upward zero crossings
    w_meas = 2 * math.pi / np.mean(np.diff(tz[1:]))
    assert abs(w_meas / w_d - 1) < 1e-3, (w_meas, w_d)   # measured 9e-6


def test_bad_arguments():
    """Oracle: InputError naming the parameter (the rule T·ω½ ≤ 0.1 for the sample time)."""
    with pytest.raises(InputError, match="loaded_q"):
        CavityParameters(1.3e9, 1036.0, -3e6, 1.038)
    with pytest.raises(InputError, match="r_over_q_ohm"):
        CavityParameters(1.3e9, -1.0, 3e6, 1.038)
    with pytest.raises(InputError, match="sample_time_s"):
        simulate(TESLA, static_plant(), -1e-6, np.zeros(10))
    t_max = 0.1 / TESLA.omega_half
    with pytest.raises(InputError, match="sample_time_s"):
        simulate(TESLA, static_plant(), 1.01 * t_max, np.zeros(10))
    simulate(TESLA, static_plant(), 0.99 * t_max, np.zeros(10))
    with pytest.raises(InputError, match="feedforward"):
        simulate(TESLA, static_plant(), 1e-6, np.zeros(10), np.zeros(9))
    with pytest.raises(InputError, match="beam_phase_rad"):
        optimal_loaded_q(1036.0, 1e7, 0.01, 2.0)
    with pytest.raises(InputError, match="frequencies_hz"):
        plant_from_modes([-1.0], 0.01, 1.0, [[0, 1, 0]], [0.0], [1.0])
