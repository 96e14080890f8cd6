"""The paper's uniform-rod model (Table 1, eqs. 12-34) as a ROM source."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid

from cavityrom.errors import InputError
from cavityrom.rom import UniformRod, fit_wave_speed, paper_input_vectors, rod_rom

ROD = UniformRod(length_m=1.3, mass_kg=21.8, wave_speed_m_s=1100.0)


def test_paper_vectors_exactly_as_printed(verification):
    """Oracle: the printed eqs. 26, 27, 28 and 30 of the paper, entry by entry."""
    v = paper_input_vectors(6)
    assert v["b1"].tolist() == [0, 1, 0, 1, 0, 1]
    assert v["b2"].tolist() == [1, 1, 1, 1, 1, 1]
    assert v["b3"].tolist() == [1, -1, 1, -1, 1, -1]
    assert v["C"].tolist() == [1, 1, 1, 1, 1, 1]
    assert v["C_fixed_free"].tolist() == [1, 1, 1, 1, 1, 1]
    printed = {"b1": [0, 1] * 3, "b2": [1] * 6, "b3": [1, -1] * 3, "C": [1] * 6, "C_fixed_free": [1] * 6}
    verification("paper's rod model: input and output vectors (6 modes), largest entry difference",
                 "printed eqs. 26, 27, 28 and 30 of the paper", max(np.abs(v[k] - w).max() for k, w in printed.items()),
                 "exact (entry by entry)")


def test_paper_mid_fixed_residues_alternate_but_true_ones_do_not():
    """Oracle: eq. 17 at the left end gives (-1)^(n+1), not eq. 30's 1, so the paper's residues
    b3_i C_i alternate in sign; the true squeeze measured at the end (collocated) has c_i b_i > 0."""
    v = paper_input_vectors(4)
    assert v["C_mid_fixed_left_end"].tolist() == [-1, 1, -1, 1]
    assert np.all(np.diff(np.sign(v["b3"] * v["C"])) != 0)
    true = ROD.input_vector("mid-fixed", 4) * ROD.sensor_row("mid-fixed", 4)
    assert np.all(true > 0)


@pytest.mark.parametrize("bc", ["free-free", "fixed-free", "mid-fixed"])
def test_mode_shapes_solve_eq10_with_their_boundary_conditions(bc):
    """Oracle: eq. 10 Phi'' + (w/c)^2 Phi = 0 by finite differences, zero strain at free ends,
    zero displacement at the clamp (z = L for fixed-free, z = L/2 for mid-fixed)."""
    L, c = ROD.length_m, ROD.wave_speed_m_s
    z = np.linspace(0, L, 4001)
    h = z[1] - z[0]

    def strain(n, x):  # central difference
        return (ROD.mode_shape(bc, n, x + h) - ROD.mode_shape(bc, n, x - h)) / (2 * h)

    for n, w in enumerate(ROD.omega(bc, 4), start=1):
        phi = ROD.mode_shape(bc, n, z)
        lap = (phi[2:] - 2 * phi[1:-1] + phi[:-2]) / h**2
        assert np.max(np.abs(lap + (w / c) ** 2 * phi[1:-1])) < 1e-4 * (w / c) ** 2
        assert abs(strain(n, 0.0)) < 1e-9 * w / c                  # free left end
        if bc == "fixed-free":
            assert abs(phi[-1]) < 1e-12
        else:
            assert abs(strain(n, L)) < 1e-9 * w / c                # free right end
        if bc == "mid-fixed":
            assert abs(ROD.mode_shape(bc, n, L / 2)) < 1e-12


@pytest.mark.parametrize("bc", ["free-free", "fixed-free", "mid-fixed"])
def test_modal_mass_is_half_the_rod_mass(bc):
    """Oracle: quadrature of eq. 19, integral rho A Phi_n^2 dz = m_rod / 2."""
    z = np.linspace(0, ROD.length_m, 20001)
    for n in range(1, 5):
        m = trapezoid(ROD.mass_kg / ROD.length_m * ROD.mode_shape(bc, n, z) ** 2, z)
        assert m == pytest.approx(ROD.modal_mass_kg(4)[n - 1], rel=1e-7)


def test_fixed_free_effective_masses_sum_to_rod_mass():
    """Oracle: (integral rho A Phi_n)^2 / m_n = 8 M / ((2n-1)^2 pi^2), and sum 8/((2n-1)^2 pi^2) = 1."""
    z = np.linspace(0, ROD.length_m, 20001)
    eff = []
    for n in range(1, 200):
        phi = ROD.mode_shape("fixed-free", n, z)
        gamma = trapezoid(ROD.mass_kg / ROD.length_m * phi, z)
        eff.append(gamma**2 / (ROD.mass_kg / 2))
    eff = np.array(eff)
    n = np.arange(1, 200)
    np.testing.assert_allclose(eff[:5], 8 * ROD.mass_kg / ((2 * n[:5] - 1) ** 2 * np.pi**2), rtol=1e-6)
    assert eff.sum() == pytest.approx(ROD.mass_kg, rel=2e-3)
    assert np.argmax(np.cumsum(eff) >= 0.9 * ROD.mass_kg) + 1 == 2   # 81 % + 9 %: two modes


@pytest.mark.parametrize("bc", ["free-free", "fixed-free", "mid-fixed"])
def test_rod_rom_with_static_correction_matches_exact_rod(bc):
    """Oracle: closed-form response of the continuous rod, tan(kL)/(EA k) (fixed-free) and
    tan(kL/2)/(EA k) (squeeze); exact at w = 0 with the static correction, and well below the
    first anti-resonance within 0.1 %."""
    rom = rod_rom(ROD, bc, 6, damping_ratio=0.0)
    assert rom.frequency_response([0.0])[0].real == pytest.approx(ROD.static_compliance_m_per_n(bc), rel=1e-12)
    f = np.linspace(0.05, 0.8, 40) * rom.frequencies_hz[0]
    np.testing.assert_allclose(rom.frequency_response(f).real, ROD.exact_response(bc, f), rtol=1e-3)
    no_static = rod_rom(ROD, bc, 6, damping_ratio=0.0, static_correction=False)
    assert abs(no_static.frequency_response([0.0])[0].real / ROD.static_compliance_m_per_n(bc) - 1) > 5e-3


def test_static_correction_cannot_fix_antiresonances_of_a_truncated_rod():
    """Oracle: exact rod. With 3 modes the error outside +-3 % bands exceeds 2 % below the top mode
    (the documented limit of a constant feedthrough), at about 0.35 f_K whatever K."""
    def first_bad(k):
        rom = rod_rom(ROD, "fixed-free", k, damping_ratio=0.0)
        f = np.geomspace(rom.frequencies_hz[0] / 10, 0.999 * rom.frequencies_hz[-1], 3000)
        exact = ROD.exact_response("fixed-free", f)
        err = np.abs(rom.frequency_response(f).real / exact - 1)
        zeros = (2 * np.arange(1, 2 * k + 2)) * rom.frequencies_hz[0]   # kL = m pi
        crit = np.concatenate([rom.frequencies_hz, zeros])
        mask = np.all(np.abs(f[:, None] / crit[None, :] - 1) > 0.03, axis=1)
        return f[mask & (err > 0.02)].min() / rom.frequencies_hz[-1]
    # measured: the error passes 2 % at about 0.35 f_K for both
    assert 0.2 < first_bad(3) < 0.6
    assert 0.2 < first_bad(12) < 0.6


def test_sensor_and_mass_normalisation_give_the_same_transfer_function():
    """Oracle: invariance of y/u (eq. 33) under rescaling of the modal coordinates."""
    f = np.geomspace(10, 3000, 50)
    a = rod_rom(ROD, "mid-fixed", 4, normalisation="sensor").frequency_response(f)
    b = rod_rom(ROD, "mid-fixed", 4, normalisation="mass").frequency_response(f)
    np.testing.assert_allclose(a, b, rtol=1e-12)
    assert np.all(rod_rom(ROD, "mid-fixed", 4, normalisation="sensor").c == 1.0)


def test_true_virtual_work_of_design_actuation(verification):
    """Oracle: virtual work by hand, 1 N per end face: free-free b = 1 - (-1)^n over n = 1, 3, ...;
    fixed-free b = 1; mid-fixed squeeze member b = 2; and eq. 34 for fixed-free (b = c = 1)."""
    assert rod_rom(ROD, "free-free", 3, normalisation="sensor").b.tolist() == [2, 2, 2]
    assert ROD.input_vector("free-free", 4).tolist() == [2, 0, 2, 0]
    assert rod_rom(ROD, "fixed-free", 3, normalisation="sensor").b.tolist() == [1, 1, 1]
    assert rod_rom(ROD, "mid-fixed", 3, normalisation="sensor").b.tolist() == [2, 2, 2]
    rom = rod_rom(ROD, "fixed-free", 3, normalisation="sensor", damping_ratio=0.0, static_correction=False)
    s = 2j * np.pi * 50.0
    eq34 = np.sum(1 / (rom.modal_mass_kg * s**2 + rom.modal_stiffness_n_per_m))
    assert rom.frequency_response([50.0])[0] == pytest.approx(eq34, rel=1e-12)
    verification("paper's rod model: fixed-free transfer function at 50 Hz, 3 modes", "eq. 34 of the paper (b = c = 1)",
                 abs(rom.frequency_response([50.0])[0] / eq34 - 1), "< 1e-12 relative (exact to round-off)")


def test_fit_wave_speed_round_trip_and_bad_input():
    """Oracle: a rod fitted to f_1 has f_1 as its first Table 1 frequency; bad values are refused."""
    for bc in ("free-free", "fixed-free", "mid-fixed"):
        rod = UniformRod.fitted(bc, 143.2, 1.2757, 21.76)
        assert rod.frequencies_hz(bc, 1)[0] == pytest.approx(143.2, rel=1e-12)
    with pytest.raises(InputError):
        fit_wave_speed("fixed-free", -1.0, 1.0)
    with pytest.raises(InputError):
        UniformRod(1.0, 0.0, 100.0)
    with pytest.raises(InputError, match="fixed-fixed"):
        rod_rom(ROD, "fixed-fixed", 2)
