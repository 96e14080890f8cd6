"""Observer: pole placement, estimation error, separation principle, bad poles."""

import numpy as np
import pytest

from cavityrom.config import ControlConfig, load_config
from cavityrom.control import (
    default_observer_poles,
    design_controller,
    full_state_loop,
    kalman_observer,
    place_observer,
    poles_from_pairs,
)
from cavityrom.errors import InputError
from cavityrom.rom.model import ModalROM


def rom(k=3, zeta=0.01, feedthrough=0.0):
    """Mid-fixed-like modal model: c_i b_i > 0 (sensor at one end of the squeeze actuator)."""
    f = 223.4 * np.arange(1, 2 * k, 2)
    return ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=f, modal_mass_kg=np.ones(k),
                    damping_ratio=np.full(k, zeta), b=np.linspace(0.8, 0.6, k),
                    c=np.linspace(0.4, 0.3, k), feedthrough_m_per_n=feedthrough)


def _match(a, b):
    a = list(a)
    err = 0.0
    for x in b:
        j = int(np.argmin([abs(y - x) for y in a]))
        err = max(err, abs(a.pop(j) - x) / abs(x))
    return err


@pytest.mark.parametrize("ratio, k, tol", [(1.0, 3, 1e-8), (4.0, 3, 1e-8), (1.0, 5, 1e-8),
                                           (4.0, 5, 1e-5)])
def test_default_poles_placed_to_1e8(ratio, k, tol, verification):
    """Oracle: the requested poles themselves; eig(A - L C) must match them to 1e-8 relative on the
    three-mode design ROM. Single-output placement grows ill-conditioned with the order (5 modes,
    poles at 4x: ~1e-6; 6 modes: ~2e-4), which the design reports as a warning; held to 1e-5."""
    r = rom(k)
    req = default_observer_poles(r, 0.7, ratio)
    obs = place_observer(r, req)
    A, _, C, _ = r.state_matrices()
    assert _match(np.linalg.eigvals(A - obs.gain @ C), req) < tol
    assert obs.placement_error < tol
    assert np.allclose(np.abs(req[:k]), ratio * r.omega)      # own frequency x ratio, damping 0.7
    assert np.allclose(-req.real / np.abs(req), 0.7)
    verification(f"observer poles, {k} modes at {ratio:g}x", "the requested poles",
                 _match(np.linalg.eigvals(A - obs.gain @ C), req), f"< {tol:g} relative")


def test_user_poles_from_config_placed():
    """Oracle: user-given poles [[re, im], ...] (conjugates implied) reproduced to 1e-8."""
    cfg = load_config(overrides=["control.observer_poles=[[-900, 2000], [-3000, 5000], [-2000, 0], [-2500, 0]]"])
    r = rom(3)
    obs = place_observer(r, poles_from_pairs(cfg.control.observer_poles))
    want = np.array([-900 + 2000j, -900 - 2000j, -3000 + 5000j, -3000 - 5000j, -2000, -2500])
    assert _match(obs.poles, want) < 1e-8


def test_estimation_error_decays():
    """Oracle: e' = (A - L C) e, so |e(t)| <= cond(V) exp(max Re(lambda) t) |e(0)|; simulated plant +
    observer from a wrong estimate (zero) must obey that bound (plus a round-off floor of 1e-8 |e(0)|:
    e is the difference of two simulated states) and end below 1e-6 of the start."""
    import control

    r = rom(3)
    obs = place_observer(r, default_observer_poles(r))
    A, B, C, D = r.state_matrices()
    L = obs.gain
    n = A.shape[0]
    big = np.block([[A, np.zeros((n, n))], [L @ C, A - L @ C]])
    Bb = np.vstack([B, B])
    sys = control.ss(big, Bb, np.hstack([np.eye(n), -np.eye(n)]), np.zeros((n, 1)))
    t = np.linspace(0, 0.02, 4001)
    x0 = np.concatenate([[1e-6, 2e-6, -1e-6, 0, 0, 0], np.zeros(n)])
    res = control.forced_response(sys, T=t, U=np.sin(2 * np.pi * 200 * t), X0=x0)
    e = np.linalg.norm(res.outputs, axis=0)
    lam, V = np.linalg.eig(A - L @ C)
    bound = np.linalg.cond(V) * np.exp(lam.real.max() * t) * e[0]
    assert np.all(e <= bound * (1 + 1e-6) + 1e-8 * e[0])
    assert e[-1] < 1e-6 * e[0]


@pytest.mark.parametrize("kind", ["place", "kalman"])
@pytest.mark.parametrize("feedthrough", [0.0, 1e-8])
def test_separation_principle(kind, feedthrough, verification):
    """Oracle: separation principle - poles of the observer-based loop = eig(A - B F) U eig(A - L C),
    to 1e-6 relative. With a static-correction feedthrough in the plant, which the observer's model
    leaves out on purpose, separation is not exact; that loop must still be stable."""
    r = rom(3, feedthrough=feedthrough)
    cfg = ControlConfig(observer=kind, gamma=3000.0)
    des = design_controller(r, cfg)
    cl = des.closed_loop().poles()
    union = np.concatenate([full_state_loop(r, 3000.0).poles(), des.observer.poles])
    if feedthrough == 0.0:
        assert _match(cl, union) < 1e-6
        verification(f"observer-based loop poles ({kind})", "separation principle: eig(A - B F) U eig(A - L C)",
                     _match(cl, union), "< 1e-6 relative")
    else:
        # with D in the plant but not in the observer the loop differs; it must stay stable
        assert cl.real.max() < 0
        verification(f"observer-based loop with feedthrough {feedthrough:g} ({kind}): largest Re(pole) [1/s]",
                     "stability (separation not exact with D)", cl.real.max(), "< 0")


@pytest.mark.parametrize("poles, what", [
    ([-1 + 1j, -1 - 1j, 1.0, -3.0], "left half-plane"),
    ([-1 + 1j, -1 - 1j, -2.0, -2.0], "repeated"),
    ([-1 + 1j, -1 - 1j, -2.0], "needs 4"),
    ([-1 + 1j, -1 - 2j, -2.0, -3.0], "conjugate"),
    ([0 + 5j, 0 - 5j, -2.0, -3.0], "left half-plane"),
])
def test_bad_poles(poles, what):
    """Oracle: the rules for a single-output observer (open LHP, distinct, conjugate pairs, 2k poles)."""
    with pytest.raises(InputError, match=what) as err:
        place_observer(rom(2), poles)
    assert err.value.parameter == "control.observer_poles"


def test_rhp_pole_in_config_rejected():
    """Oracle: config validation names control.observer_poles for Re >= 0."""
    with pytest.raises(InputError) as err:
        load_config(overrides=["control.observer_poles=[[5.0, 100.0]]"])
    assert err.value.parameter == "control.observer_poles"


def test_kalman_filter_solves_riccati():
    """Oracle: the filter Riccati equation A P + P A^T - P C^T R^-1 C P + B Q B^T = 0 with L = P C^T / R."""
    import scipy.linalg

    r = rom(3)
    obs = kalman_observer(r, 1.0, 1e-9)
    A, B, C, _ = r.state_matrices()
    P = scipy.linalg.solve_continuous_are(A.T, C.T, B @ B.T * 1.0, np.array([[1e-18]]))
    L = P @ C.T / 1e-18
    assert np.allclose(obs.gain, L, rtol=1e-5, atol=1e-8 * np.abs(L).max())
    assert obs.poles.real.max() < 0


def test_weakly_driven_mode_keeps_its_frequency():
    """Oracle: the default-pole rule - a weakly controllable mode (b_2 = 1e-3 b_1, observable) keeps its
    observer pair at its own frequency with zeta_o = 0.05; the others go to 4x with zeta_o = 0.7."""
    r = ModalROM(bc="free-free", normalisation="mass", frequencies_hz=[143.0, 285.0, 424.0],
                 modal_mass_kg=[1, 1, 1], damping_ratio=[0.01] * 3, b=[0.6, 0.6e-3, 0.53],
                 c=[0.3, 0.29, 0.27])
    des = design_controller(r)
    req = des.observer.requested_poles
    up = req[req.imag > 0]
    mags = np.sort(np.abs(up))
    assert np.allclose(mags, np.sort([r.omega[1], 4 * r.omega[0], 4 * r.omega[2]]), rtol=1e-12)
    weak = up[np.argmin(np.abs(np.abs(up) - r.omega[1]))]
    assert np.isclose(-weak.real / abs(weak), 0.05, rtol=1e-12)
    assert des.closed_loop().is_stable
