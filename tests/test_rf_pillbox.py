"""RF solver against the closed pillbox (radius R, length d), where everything is in closed form.

Oracles: TM0mp frequencies f = (c/2π) sqrt((x0m/R)² + (pπ/d)²) with x0m the zeros of J0
(scipy.special.jn_zeros); TM010 fields E_z = E0 J0(kr), H_phi ∝ J1(kr); R/Q = 2 d T² η /
(π x01 R J1(x01)²) with the transit-time factor T = sin(kd/2)/(kd/2); G = η x01 / (2 (1 + R/d)).
"""

import numpy as np
import pytest
from scipy.special import j0, j1, jn_zeros

from cavityrom.rf import C0, EPS0, ETA0, MU0, X01, ModeField, mesh_vacuum, mode_figures, pillbox_contour, solve_tm0

R_MM, D_MM = 100.0, 50.0
R, D = R_MM * 1e-3, D_MM * 1e-3


@pytest.fixture(scope="module")
def pillbox():
    # 1 mm: the on-axis E_z (a gradient on the boundary, O(h^2)) sets the R/Q error, 5e-5 here
    mesh = mesh_vacuum(pillbox_contour(R_MM, D_MM), size_mm=1.0, wall_size_mm=1.0)
    return solve_tm0(mesh, count=3)


def _exact(m: int, p: int) -> float:
    x = jn_zeros(0, m)[-1]
    return C0 / (2 * np.pi) * np.hypot(x / R, p * np.pi / D)


def test_mesh_boundaries_closed_contour(pillbox):
    mesh = pillbox.mesh
    assert sorted(mesh.boundaries) == ["axis", "wall"]   # no pipe ends on a closed contour
    axis = mesh.nodes[np.unique(mesh.boundaries["axis"])]
    assert np.all(axis[:, 0] == 0.0)
    wall = mesh.nodes[np.unique(mesh.boundaries["wall"])]
    # every wall node lies on the side wall r = R or on an end plate z = 0, d
    on = np.isclose(wall[:, 0], R) | np.isclose(wall[:, 1], 0.0) | np.isclose(wall[:, 1], D)
    assert on.all()


def test_tm010_frequency(pillbox, verification):
    f = pillbox.frequencies_hz[0]
    assert abs(f / (X01 * C0 / (2 * np.pi * R)) - 1) < 1e-4
    verification("RF pillbox: TM010 frequency", "closed form x01 c / (2 pi R)",
                 abs(f / (X01 * C0 / (2 * np.pi * R)) - 1), "< 1e-4 relative")


def test_tm020_and_tm011_against_bessel_roots(pillbox, verification):
    # R = 2d: TM020 (x02/R = 55.2 /m) lies below TM011 (sqrt((x01/R)^2 + (pi/d)^2) = 67.3 /m)
    f = pillbox.frequencies_hz
    assert abs(f[1] / _exact(2, 0) - 1) < 1e-4
    assert abs(f[2] / _exact(1, 1) - 1) < 1e-4
    verification("RF pillbox: TM020 frequency", "closed form (Bessel root x02)", abs(f[1] / _exact(2, 0) - 1),
                 "< 1e-4 relative")
    verification("RF pillbox: TM011 frequency", "closed form (x01, p = 1)", abs(f[2] / _exact(1, 1) - 1),
                 "< 1e-4 relative")


def test_tm010_fields_are_bessel(pillbox, verification):
    """E_z(r) = E0 J0(kr) and no E_r anywhere inside (TM010 has no z dependence)."""
    field = ModeField.from_modes(pillbox, 0)
    k = 2 * np.pi * field.frequency_hz / C0
    r = np.linspace(0.005, 0.095, 10)
    pts = np.column_stack([r, np.full_like(r, 0.3 * D)])
    H, Er, Ez = field.evaluate(pts)
    E0 = field.evaluate(np.array([[1e-9, 0.3 * D]]))[2][0]
    assert np.max(np.abs(Ez / E0 - j0(k * r))) < 5e-4   # pointwise gradient of P2: O(h^2)
    assert np.max(np.abs(Er)) < 1e-3 * abs(E0)
    # H_phi = -(E0/eta) J1(kr) in magnitude (Ampère: rH = i omega eps0 ∫ Ez r dr)
    assert np.max(np.abs(np.abs(H) * ETA0 / abs(E0) - j1(k * r))) < 2e-4
    verification("RF pillbox: TM010 E_z(r) / E0", "J0(kr)", np.max(np.abs(Ez / E0 - j0(k * r))), "< 5e-4")
    verification("RF pillbox: TM010 eta |H_phi(r)| / E0", "J1(kr)",
                 np.max(np.abs(np.abs(H) * ETA0 / abs(E0) - j1(k * r))), "< 2e-4")


def test_r_over_q_and_geometry_factor_closed_form(pillbox, verification):
    fom = mode_figures(ModeField.from_modes(pillbox, 0))
    k = 2 * np.pi * fom.frequency_hz / C0
    T = np.sin(k * D / 2) / (k * D / 2)
    r_over_q = 2 * D * T**2 * ETA0 / (np.pi * X01 * R * j1(X01) ** 2)
    G = ETA0 * X01 / (2 * (1 + R / D))
    assert abs(fom.r_over_q_ohm / r_over_q - 1) < 1e-4
    assert abs(fom.geometry_factor_ohm / G - 1) < 1e-4
    verification("RF pillbox: TM010 R/Q", "closed form 2 d T² eta / (pi x01 R J1(x01)²)",
                 abs(fom.r_over_q_ohm / r_over_q - 1), "< 1e-4 relative")
    verification("RF pillbox: TM010 geometry factor G", "closed form eta x01 / (2 (1 + R/d))",
                 abs(fom.geometry_factor_ohm / G - 1), "< 1e-4 relative")


def test_energy_equipartition(pillbox, verification):
    """At resonance the electric and magnetic stored energies are equal (Poynting)."""
    from skfem import Functional

    field = ModeField.from_modes(pillbox, 0)
    w = field.omega

    @Functional
    def e2(v):
        r = v.x[0]
        h = v["h"]
        return ((h.grad[1]) ** 2 + (h.grad[0] + h / r) ** 2) * r

    h = field.basis.interpolate(field.dofs)
    We = 0.5 * EPS0 * 2 * np.pi * e2.assemble(field.basis, h=h) / (w * EPS0) ** 2
    Wm = 0.5 * MU0 * field.volume_h2()
    assert abs(We / Wm - 1) < 1e-6
    verification("RF pillbox: TM010 We/Wm", "energy equipartition at resonance", abs(We / Wm - 1), "< 1e-6")
