"""Observer-based design on hand-made and analytic-rod ROMs: suppression, spillover, files."""

from pathlib import Path

import numpy as np
import pytest

from cavityrom.config import ControlConfig
from cavityrom.control import (
    ControllerDesign,
    attenuation_db,
    design_controller,
    full_state_loop,
    open_loop,
    simulated_attenuation_db,
    spillover_check,
)
from cavityrom.errors import InputError
from cavityrom.rom.analytic import UniformRod, rod_rom
from cavityrom.rom.model import ModalROM

DATA = Path(__file__).parent / "data"
TESLA_LIKE = DATA / "rom_tesla_like_3modes.json"
ROD = UniformRod(1.28, 15.0, 572.0)   # mass-equivalent rod with the hand-made ROM's numbers


@pytest.fixture(scope="module")
def tesla_design():
    return design_controller(ModalROM.load(TESLA_LIKE))


def test_hand_made_rom_is_the_rod(tesla_design):
    """Oracle: paper Table 1 / eq. 16 for mid-fixed, w_n = (2n+1) pi c / L, and the analytic rod ROM
    (cavityrom.rom.analytic) - the hand-made file must be that rod, sensor-normalised (c = 1, b = 2)."""
    rom = tesla_design.rom
    ref = rod_rom(ROD, "mid-fixed", 3, normalisation="sensor", static_correction=False)
    assert np.allclose(rom.frequencies_hz, ref.frequencies_hz, rtol=1e-5)
    assert np.allclose(rom.b, ref.b) and np.allclose(rom.c, ref.c)
    assert np.allclose(rom.modal_mass_kg, ref.modal_mass_kg, rtol=1e-9)


def test_twenty_db_at_each_mode_frequency_response_and_simulation(tesla_design, verification):
    """Oracle: two methods - the closed-loop frequency response and a time simulation to steady state
    (sine at each resonance, amplitudes fitted) must agree within 1 dB, and both show >= 20 dB at
    each of the three modes (zeta = 0.01) with the default observer-based design."""
    d = tesla_design
    fr = d.design_attenuation_db()
    sim = np.array([simulated_attenuation_db(d.open_loop(), d.closed_loop(), f) for f in d.rom.frequencies_hz])
    assert np.all(fr >= 20.0), fr
    assert np.all(np.abs(sim - fr) < 1.0), (sim, fr)
    # the automatic gain is the smallest reaching the target: the binding mode sits on it
    assert abs(fr.min() - d.target_attenuation_db) < 0.01
    verification("suppression, hand-made 3-mode TESLA-like ROM: smallest attenuation at a mode [dB]",
                 "closed-loop frequency response", fr.min(), ">= 20 dB")
    verification("suppression, hand-made 3-mode TESLA-like ROM: frequency response vs simulation [dB]",
                 "steady-state time simulation at each resonance", np.abs(sim - fr).max(), "< 1 dB")


def test_attenuation_needs_ten_times_the_damping():
    """Oracle: single mode at resonance, |y| ~ 1/(2 zeta_cl): full-state feedback raising zeta from 0.01
    to 0.1 gives 20 log10(10) = 20 dB (exact to 0.05 dB for one lightly damped mode)."""
    rom = ModalROM(bc="fixed-free", normalisation="mass", frequencies_hz=[100.0], modal_mass_kg=[1.0],
                   damping_ratio=[0.01], b=[1.0], c=[1.0])
    g = 2 * (0.1 - 0.01) * rom.omega[0]           # gamma b^2 / (2 w) = 0.09
    att = attenuation_db(open_loop(rom), full_state_loop(rom, g), [100.0])[0]
    assert abs(att - 20.0) < 0.05


def test_normalisation_invariance():
    """Oracle: gamma multiplies the stroke rate b^T d', a physical quantity, so a mass- and a
    sensor-normalised ROM of the same rod give the same design (gamma, attenuations to 1e-6 dB)."""
    a = design_controller(rod_rom(ROD, "mid-fixed", 3, normalisation="mass", static_correction=False))
    b = design_controller(rod_rom(ROD, "mid-fixed", 3, normalisation="sensor", static_correction=False))
    assert np.isclose(a.gamma, b.gamma, rtol=1e-6)
    assert np.allclose(a.design_attenuation_db(), b.design_attenuation_db(), atol=1e-5)


def test_closed_loop_matches_python_control_feedback(tesla_design):
    """Oracle: an independent interconnection, control.feedback(P, K, sign=+1), gives the same
    disturbance-to-displacement response as ClosedLoop (1e-8 relative)."""
    import control

    d = tesla_design
    P = d.rom.to_statespace()
    K = d.controller.to_statespace()
    T = control.feedback(P, K, sign=+1)
    f = np.array([20.0, 223.4, 500.0, 1117.2, 3000.0])
    ref = np.array([T(2j * np.pi * x) for x in f]).ravel()
    ours = d.closed_loop().frequency_response(f)
    assert np.allclose(ours, ref, rtol=1e-8)


def test_spillover_on_the_analytic_rod(tesla_design, verification):
    """Oracle: passivity - collocated velocity feedback u = -gamma (stroke rate) is stable on any
    model, here the 11-mode rod up to 4.7 kHz; the default design's result there is reported."""
    full = rod_rom(ROD, "mid-fixed", 11, normalisation="sensor", static_correction=False)
    res = spillover_check(tesla_design, full)
    assert res.collocated.stable
    assert res.full_modes == 11
    assert res.design.stable          # default design (observer poles at 4x) survives the rod
    assert res.design.spectral_abscissa_per_s < -100
    for g in (1.0, 1e3, 1e6):
        assert full_state_loop(full, g).is_stable
    verification("spillover: default design on the 11-mode rod to 4.7 kHz, margin -max Re(pole) [1/s]",
                 "closed-loop eigenvalues (passivity for collocated sensing)", -res.design.spectral_abscissa_per_s,
                 "stable, margin > 100 1/s")


def test_spillover_instability_detected_and_remedied():
    """Oracle: closed-loop eigenvalues - an observer at 2x with a 26 dB target is unstable on the
    11-mode rod (Balas spillover); a remedy must be stable, and collocated sensing always is."""
    rom = rod_rom(ROD, "mid-fixed", 3, normalisation="mass", static_correction=False)
    full = rod_rom(ROD, "mid-fixed", 11, normalisation="mass", static_correction=False)
    des = design_controller(rom, ControlConfig(observer_frequency_ratio=2.0, target_attenuation_db=26.0))
    res = spillover_check(des, full)
    assert not res.stable and res.design.unstable_poles_hz
    remedies = [r for r in (res.lower_observer_bandwidth, res.rolloff) if r is not None]
    assert remedies and all(r.stable for r in remedies)
    assert res.collocated.stable


def test_design_file_round_trip(tmp_path, tesla_design):
    """Oracle: the compensator rebuilt from the saved ROM, gamma and L equals the saved matrices."""
    p = tesla_design.save(tmp_path / "design.json")
    back = ControllerDesign.load(p)
    assert np.isclose(back.gamma, tesla_design.gamma, rtol=1e-15)
    assert np.allclose(back.controller.A, tesla_design.controller.A, rtol=1e-12)
    assert np.allclose(back.design_attenuation_db(), tesla_design.design_attenuation_db(), atol=1e-9)


def test_all_zero_b_is_an_input_error():
    """Oracle: nothing is controllable when b = 0 (modal test) -> InputError naming rom.b."""
    rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0, 600.0],
                   modal_mass_kg=[1, 1], damping_ratio=[0.01, 0.01], b=[0.0, 0.0], c=[0.3, 0.3])
    with pytest.raises(InputError) as err:
        design_controller(rom)
    assert err.value.parameter == "rom.b"


@pytest.mark.parametrize("gamma", [0.0, -5.0])
def test_explicit_non_positive_gamma(gamma, tesla_design):
    """Oracle: gamma > 0 is required by V' = -gamma (b^T d')^2 <= 0; config gamma < 0 too."""
    with pytest.raises(InputError):
        design_controller(tesla_design.rom, gamma=gamma)
    with pytest.raises(InputError) as err:
        design_controller(tesla_design.rom, ControlConfig(gamma=-1.0))
    assert err.value.parameter == "control.gamma"


def test_unobservable_mode_rejected_by_observer():
    """Oracle: PBH - a mode with c_i = 0 cannot be moved by output injection; clear InputError."""
    rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0, 600.0],
                   modal_mass_kg=[1, 1], damping_ratio=[0.01, 0.01], b=[0.7, 0.7], c=[0.3, 0.0])
    with pytest.raises(InputError) as err:
        design_controller(rom)
    assert err.value.parameter == "rom.c" and "mode 2" in str(err.value)


def test_static_correction_rom_stays_stable():
    """Oracle: closed-loop eigenvalues - the rod ROM with the exact static correction (feedthrough)
    keeps a stable design loop and a stable loop on the 11-mode rod, >= 20 dB on each mode."""
    rom = rod_rom(ROD, "mid-fixed", 3, normalisation="mass", static_correction=True)
    full = rod_rom(ROD, "mid-fixed", 11, normalisation="mass", static_correction=False)
    assert rom.feedthrough_m_per_n > 0
    des = design_controller(rom)
    assert des.closed_loop().is_stable and des.closed_loop(full).is_stable
    assert np.all(des.design_attenuation_db() >= 20.0)


def test_compiled_forced_response_equals_python_control(tesla_design):
    """Oracle: python-control's own ``forced_response`` (the algorithm the compiled loop of
    :func:`cavityrom.lti.forced_response` runs): the closed loop's response to two measured lines
    from a non-zero state agrees to 1e-10 of its peak."""
    import control

    from cavityrom.lti import forced_response

    loop = tesla_design.closed_loop()
    t = np.linspace(0.0, 0.2, 4001)
    d = np.sin(2 * np.pi * 20.332 * t) + 0.5 * np.sin(2 * np.pi * 137.843 * t + 1.0)
    x0 = np.linspace(-1e-6, 1e-6, loop.A.shape[0])
    ref = control.forced_response(loop.to_statespace(), T=t, U=d, X0=x0, return_x=True)
    states, out = forced_response(loop.A, loop.B, loop.C, loop.D, t, d, x0)
    for mine, theirs in ((out, np.asarray(ref.outputs)), (states, np.asarray(ref.states))):
        scale = np.abs(theirs).max(axis=1, keepdims=True)
        assert np.all(np.abs(mine - theirs) <= 1e-10 * scale)
