"""Lyapunov velocity feedback u = -gamma b^T d(delta)/dt on modal ROMs."""

import numpy as np
import pytest
import scipy.integrate

from cavityrom.control import full_state_loop, lyapunov_function, lyapunov_rate, simulate, velocity_feedback_gain
from cavityrom.control.lyapunov import added_damping_ratio
from cavityrom.errors import InputError
from cavityrom.rom.model import ModalROM


def rom3(zeta=0.01, **kw):
    args = dict(bc="mid-fixed", normalisation="mass", frequencies_hz=[223.4, 670.3, 1117.2],
                modal_mass_kg=[1.0, 1.0, 1.0], damping_ratio=[zeta] * 3, b=[0.73, -0.6, 0.5],
                c=[0.365, -0.3, 0.25])
    args.update(kw)
    return ModalROM(**args)


@pytest.mark.parametrize("zeta", [0.01, 0.0])
def test_full_state_feedback_stable_for_every_gamma(zeta, verification):
    """Oracle: Lyapunov theorem (zeta > 0) and LaSalle's invariance principle (zeta = 0, all b_i != 0,
    distinct frequencies): every closed-loop pole has Re < 0 for every gamma > 0."""
    rom = rom3(zeta)
    worst = -np.inf
    for g in np.logspace(-2, 6, 33):
        p = full_state_loop(rom, g).poles()
        assert p.real.max() < 0, (g, p.real.max())
        worst = max(worst, p.real.max())
    verification(f"Lyapunov feedback, 3-mode ROM, zeta = {zeta}: largest Re(pole) over gamma 1e-2 ... 1e6 [1/s]",
                 "Lyapunov / LaSalle: every gamma > 0 stable", worst, "< 0")


def test_single_mode_added_damping_exact():
    """Oracle: characteristic polynomial s^2 + (2 zeta w + gamma b^2/m) s + w^2 of one mode."""
    rom = ModalROM(bc="fixed-free", normalisation="sensor", frequencies_hz=[50.0], modal_mass_kg=[3.0],
                   damping_ratio=[0.02], b=[1.5], c=[1.0])
    g = 40.0
    p = full_state_loop(rom, g).poles()
    zeta = -p.real / np.abs(p)
    expected = 0.02 + g * 1.5**2 / (2 * 3.0 * 2 * np.pi * 50.0)
    assert np.allclose(zeta, expected, rtol=1e-10)
    assert np.isclose(added_damping_ratio(rom, g)[0], expected - 0.02, rtol=1e-12)


def test_paper_displacement_feedback_adds_no_damping():
    """Oracle: with u = -gamma b^T delta (eqs. 46/52 as printed) the loop is M d'' + D d' + (K + gamma b b^T) d = 0:
    an undamped structure stays undamped (all poles on the imaginary axis) - velocity feedback is needed."""
    rom = rom3(0.0)
    A, B, _, _ = rom.state_matrices()
    Fpos = np.concatenate([10.0 * rom.b, np.zeros(3)])[None, :]
    assert np.abs(np.linalg.eigvals(A - B @ Fpos).real).max() < 1e-6 * np.abs(np.linalg.eigvals(A)).max()
    assert full_state_loop(rom, 10.0).poles().real.max() < 0


def test_energy_decreases_along_trajectory_and_balances(verification):
    """Oracle: V' = -d'^T D d' - gamma (b^T d')^2 <= 0 at every sample, and the energy identity
    V(T) - V(0) = integral of V' dt (trapezoid) to 0.5 % of V(0)."""
    rom = rom3(0.01)
    g = 2000.0
    loop = full_state_loop(rom, g)
    t = np.linspace(0, 0.05, 20001)
    x0 = np.concatenate([[1e-6, -2e-6, 1e-6], [0.0, 0.0, 0.0]])
    r = simulate(loop, t, None, x0)
    V = lyapunov_function(rom, r.states)
    u = -(velocity_feedback_gain(rom, g) @ r.states)[0]
    assert np.allclose(u, r.u, rtol=1e-9, atol=1e-15)
    Vdot = lyapunov_rate(rom, r.states, u)
    assert Vdot.max() <= 1e-12 * V[0]
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    balance = V[-1] - V[0] - scipy.integrate.trapezoid(Vdot, t)
    assert abs(balance) < 5e-3 * V[0]
    assert V[-1] < 1e-3 * V[0]
    verification("Lyapunov feedback: largest dV/dt along a trajectory, relative to V(0)",
                 "V' = -d'^T D d' - gamma (b^T d')^2 <= 0", Vdot.max() / V[0], "<= 1e-12")
    verification("Lyapunov feedback: energy balance V(T) - V(0) - ∫V' dt, relative to V(0)", "energy identity",
                 abs(balance) / V[0], "< 0.5 %")


@pytest.mark.parametrize("gamma", [0.0, -1.0, float("nan"), "x"])
def test_bad_gamma(gamma):
    """Oracle: the definition gamma > 0; anything else is an InputError naming control.gamma."""
    with pytest.raises(InputError) as err:
        velocity_feedback_gain(rom3(), gamma)
    assert err.value.parameter == "control.gamma"
