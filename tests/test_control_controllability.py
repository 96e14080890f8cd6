"""Controllability/observability: modal test, PBH test, Gramians, Kalman rank (for the record)."""

import numpy as np

from cavityrom.control import assess, gramian_closed_form, gramians, kalman_rank
from cavityrom.rom.model import ModalROM


def rom(b=(0.73, 0.6, 0.5), c=(0.36, 0.3, 0.25), f=(223.4, 670.3, 1117.2), zeta=0.01, norm="mass", m=None):
    k = len(f)
    return ModalROM(bc="mid-fixed", normalisation=norm, frequencies_hz=f,
                    modal_mass_kg=np.ones(k) if m is None else m, damping_ratio=np.full(k, zeta),
                    b=b, c=c)


def test_gramians_match_closed_form():
    """Oracle: per-mode closed form of the Lyapunov equations, W_dd = beta^2/(4 zeta w^3),
    W_vv = beta^2/(4 zeta w) (controllability), c^2/(4 zeta w) + zeta c^2/w and c^2/(4 zeta w^3)
    (observability); A is block diagonal so each mode's block is exact: 1e-9 relative."""
    r = rom(m=[2.0, 3.0, 0.5], norm="sensor", c=(1.0, 1.0, 1.0))
    Wc, Wo = gramians(r)
    cf = gramian_closed_form(r)
    k = r.n_modes
    assert np.allclose(np.diag(Wc)[:k], cf["ctrb_position"], rtol=1e-9)
    assert np.allclose(np.diag(Wc)[k:], cf["ctrb_velocity"], rtol=1e-9)
    assert np.allclose(np.diag(Wo)[:k], cf["obsv_position"], rtol=1e-9)
    assert np.allclose(np.diag(Wo)[k:], cf["obsv_velocity"], rtol=1e-9)
    # brief's mass-normalised form b^2/(4 zeta w^3): with m = 1
    r1 = rom()
    w = r1.omega
    assert np.allclose(np.diag(gramians(r1)[0])[:3], np.array([0.73, 0.6, 0.5])**2 / (4 * 0.01 * w**3), rtol=1e-9)
    assert all(m.gramian_closed_form_rel_error < 1e-9 for m in assess(r).modes)


def test_zero_b_and_zero_c_are_flagged_by_modal_and_pbh():
    """Oracle: PBH theorem - a mode with b_i = 0 (c_i = 0) is uncontrollable (unobservable); the
    PBH singular value must be ~0 there and O(0.1) for the healthy modes."""
    rep = assess(rom(b=(0.73, 0.0, 0.5), c=(0.36, 0.3, 0.0)))
    v = [(m.controllable, m.observable) for m in rep.modes]
    assert v == [("controllable", "observable"), ("uncontrollable", "observable"),
                 ("controllable", "unobservable")]
    assert rep.modes[1].pbh_controllability < 1e-12 and rep.modes[0].pbh_controllability > 1e-2
    assert rep.modes[2].pbh_observability < 1e-12 and rep.modes[0].pbh_observability > 1e-2
    assert any("mode 2" in w for w in rep.weak_modes())


def test_weak_mode_named():
    """Oracle: the relative threshold (1e-2 of the largest participation) - b_2 = 1e-4 b_1 is weak."""
    rep = assess(rom(b=(0.73, 0.73e-4, 0.5)))
    assert rep.modes[1].controllable == "weakly controllable"
    assert rep.weak_modes() == ["mode 2 (670.300 Hz): weakly controllable"]


def test_repeated_frequency_is_uncontrollable_with_one_input():
    """Oracle: with a single input two modes at one frequency cannot both be controlled (PBH:
    rank [lambda I - A, B] <= 2n - 1); both tests must say so although every b_i != 0."""
    rep = assess(rom(f=(223.4, 223.4, 1117.2)))
    assert [m.controllable for m in rep.modes] == ["uncontrollable", "uncontrollable", "controllable"]
    assert rep.modes[0].pbh_controllability < 1e-10


def test_normalisation_does_not_change_the_verdict():
    """Oracle: the physics is invariant under mode scaling - a sensor-normalised copy (c = 1,
    m = 1/c^2, b = b/c) gives identical relative participations and PBH measures."""
    a = rom()
    c = a.c
    s = rom(b=a.b / c, c=np.ones(3), m=1 / c**2, norm="sensor")
    ra, rs = assess(a), assess(s)
    for x, y in zip(ra.modes, rs.modes):
        assert np.isclose(x.b_relative, y.b_relative, rtol=1e-12)
        assert np.isclose(x.pbh_controllability, y.pbh_controllability, rtol=1e-8)
        assert np.isclose(x.pbh_observability, y.pbh_observability, rtol=1e-8)


def test_kalman_rank_is_ill_conditioned():
    """Oracle: the Kalman matrix's columns scale like w^k; for 6 lightly damped modes up to 5 kHz its
    condition number exceeds 1e20, which is why it is shown for the record only."""
    f = 223.4 * np.arange(1, 12, 2)
    r = rom(b=np.full(6, 0.7), c=np.full(6, 0.35), f=f)
    A, B, C, _ = r.state_matrices()
    rank, cond, _, _ = kalman_rank(A, B, C)
    assert cond > 1e20
    assert all(m.controllable == "controllable" for m in assess(r).modes)


def test_undamped_rom_has_no_gramians_but_a_verdict():
    """Oracle: A with zeta = 0 is not Hurwitz, so the infinite-horizon Gramian does not exist."""
    rep = assess(rom(zeta=0.0))
    assert gramians(rom(zeta=0.0)) is None and not rep.gramians_available
    assert rep.fully_controllable and rep.fully_observable
