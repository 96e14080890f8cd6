"""Plain-tube verification of the Fourier-harmonic FE stage against exact and classical solutions.

Each test names its oracle. The tube is meshed directly in scikit-fem (``cavityrom.fem.tube``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from cavityrom.config import MaterialConfig
from cavityrom.fem import SUPPORTS, assemble, compute_modes, effective_axial_mass, modes_of, solve_modes, tube_mesh

NIOBIUM = MaterialConfig(youngs_modulus_gpa=104.9, poisson_ratio=0.397, density_kg_m3=8570.0)
E, NU, RHO = NIOBIUM.youngs_modulus_pa, NIOBIUM.poisson_ratio, NIOBIUM.density_kg_m3
G = E / (2 * (1 + NU))
A_IN, T = 0.039, 0.0028          # TESLA beam pipe: inner radius, wall (m)
B_OUT = A_IN + T


@pytest.fixture(scope="module")
def half_metre():
    """0.5 m tube, 2 x 120 P2 elements (torsion and longitudinal modes)."""
    mesh, facets = tube_mesh(A_IN, T, 0.5, n_radial=2, n_axial=120)
    return 0.5, {n: assemble(mesh, facets, NIOBIUM, n) for n in (0, 1, 2)}


@pytest.fixture(scope="module")
def one_metre():
    """1 m tube (L/D = 12), harmonics 0 and 1, for the rod and beam checks."""
    mesh, facets = tube_mesh(A_IN, T, 1.0, n_radial=2, n_axial=300)
    return 1.0, {n: assemble(mesh, facets, NIOBIUM, n) for n in (0, 1)}


def elastic(system, bc, count, family=None):
    rows, _ = modes_of(system, bc, count)
    return np.array([m.frequency_hz for m in rows
                     if m.family != "rigid" and (family is None or m.family == family)])


# ----------------------------------------------------------------------------- torsion
@pytest.mark.parametrize("bc", SUPPORTS)
def test_torsion_equals_shaft_theory(half_metre, bc, verification):
    """Oracle: torsional waves in a circular tube are exact shaft modes, c_T = √(G/ρ):
    free-free and fixed-fixed f_k = k/(2L)·c_T, fixed-free f_k = (2k−1)/(4L)·c_T, mid-fixed two
    fixed-free halves of length L/2 (each frequency twice). Tolerance 1e-4 relative."""
    L, systems = half_metre
    c_t = np.sqrt(G / RHO)
    f = elastic(systems[0], bc, 10, "torsional")[:3]
    k = np.arange(1, 4)
    expected = {
        "free-free": k / (2 * L) * c_t,
        "fixed-fixed": k / (2 * L) * c_t,
        "fixed-free": (2 * k - 1) / (4 * L) * c_t,
        "mid-fixed": np.array([1, 1, 3]) / (4 * (L / 2)) * c_t,
    }[bc]
    np.testing.assert_allclose(f, expected, rtol=1e-4)
    verification(f"torsion of a 0.5 m tube, {bc}, first 3 modes", "shaft theory k/(2L) sqrt(G/rho) (per support)",
                 np.max(np.abs(f / expected - 1)), "< 1e-4 relative")


# ----------------------------------------------------------------------------- longitudinal
def test_longitudinal_free_free_matches_rayleigh_love_rod(one_metre, verification):
    """Oracle: Rayleigh–Love rod (lateral inertia), ω² = E k² / (ρ (1 + ν² r_p² k²)),
    k = jπ/L, r_p² = (a² + b²)/2 the polar radius of gyration; first three free-free modes of a
    1 m tube (wavelengths >= 0.67 m = 16 diameters, where the rod theory holds) within 0.5 %
    (issue 3)."""
    L, systems = one_metre
    f = elastic(systems[0], "free-free", 10, "longitudinal")[:3]
    k = np.arange(1, 4) * np.pi / L
    rp2 = (A_IN**2 + B_OUT**2) / 2
    f_love = np.sqrt(E * k**2 / (RHO * (1 + NU**2 * rp2 * k**2))) / (2 * np.pi)
    np.testing.assert_allclose(f, f_love, rtol=5e-3)
    # the correction matters: Love's rod is >= 5x closer than the elementary rod j·c/(2L)
    assert np.all(np.abs(f / f_love - 1) < 0.2 * np.abs(f / (np.arange(1, 4) / (2 * L) * np.sqrt(E / RHO)) - 1))
    verification("longitudinal modes of a 1 m tube, free-free, first 3", "Rayleigh-Love rod",
                 np.max(np.abs(f / f_love - 1)), "< 0.5 % relative")


def test_fixed_free_effective_axial_mass_is_rod_value(one_metre):
    """Oracle: rod theory, fixed-free mode j has effective mass 8 m / ((2j−1)² π²); the tube
    mass m = πρ(b² − a²)L is exact. Within 1 % for the first two longitudinal modes."""
    L, systems = one_metre
    rows, X = modes_of(systems[0], "fixed-free", 8)
    m_tube = np.pi * RHO * (B_OUT**2 - A_IN**2) * L
    m_eff = [m.effective_axial_mass_kg for m in rows if m.family == "longitudinal"][:2]
    np.testing.assert_allclose(m_eff, 8 * m_tube / (np.array([1, 3]) ** 2 * np.pi**2), rtol=1e-2)
    tors = [m.effective_axial_mass_kg for m in rows if m.family == "torsional"]
    assert max(tors) < 1e-12 * m_tube  # torsion does not move the body along the axis


# ----------------------------------------------------------------------------- bending
def timoshenko_frequencies(L, ends, count, f_max=2500.0):
    """Natural frequencies (Hz) of a Timoshenko tube from the exact solution of its ODEs.

    κGA(w'' − ψ') + ρAω²w = 0, EIψ'' + κGA(w' − ψ) + ρIω²ψ = 0; general solution Σ c_j e^{λ_j x};
    the frequencies are the zeros of the smallest singular value of the 4 x 4 boundary matrix
    (clamped: w = ψ = 0; free: EIψ' = κGA(w' − ψ) = 0). Cowper's shear coefficient for a hollow
    circle.
    """
    A = np.pi * (B_OUT**2 - A_IN**2)
    I = np.pi * (B_OUT**4 - A_IN**4) / 4
    m = A_IN / B_OUT
    kappa = 6 * (1 + NU) * (1 + m * m) ** 2 / ((7 + 6 * NU) * (1 + m * m) ** 2 + (20 + 12 * NU) * m * m)
    kGA = kappa * G * A

    def smin(f):
        w2 = (2 * np.pi * f) ** 2
        c2 = kGA * E * I
        c1 = kGA * (-kGA + RHO * I * w2) + RHO * A * w2 * E * I + kGA**2
        c0 = RHO * A * w2 * (-kGA + RHO * I * w2)
        s = np.sqrt(np.roots([c2, c1, c0]).astype(complex))
        lam = np.concatenate([s, -s])
        ratio = (kGA * lam**2 + RHO * A * w2) / (kGA * lam)     # ψ/w of each exponential
        x0 = np.where(lam.real > 0, L, 0.0)                       # no overflow
        rows = []
        for x, end in zip((0.0, L), ends):
            e = np.exp(lam * (x - x0))
            pair = (e, ratio * e) if end == "clamped" else (E * I * ratio * lam * e, kGA * (lam - ratio) * e)
            rows += [r / np.linalg.norm(r) for r in pair]
        return np.linalg.svd(np.array(rows), compute_uv=False)[-1]

    grid = np.linspace(1.0, f_max, 2500)
    vals = np.array([smin(f) for f in grid])
    out = []
    for i in range(1, grid.size - 1):
        if vals[i] < vals[i - 1] and vals[i] <= vals[i + 1]:
            r = minimize_scalar(smin, bracket=(grid[i - 1], grid[i], grid[i + 1]), tol=1e-12)
            if r.fun < 1e-6:
                out.append(r.x)
        if len(out) == count:
            break
    return np.array(out)


@pytest.mark.parametrize("bc, ends", [("free-free", ("free", "free")),
                                      ("fixed-free", ("free", "clamped"))])
def test_bending_matches_timoshenko_beam(one_metre, bc, ends, verification):
    """Oracle: exact Timoshenko beam (shear + rotary inertia, Cowper κ) for a 1 m tube,
    L/D = 12: the first three n = 1 modes within 1 % (issue 3)."""
    L, system = one_metre[0], one_metre[1][1]
    f = elastic(system, bc, 3, "bending")
    f_timo = timoshenko_frequencies(L, ends, 3)
    np.testing.assert_allclose(f, f_timo, rtol=1e-2)
    verification(f"bending of a 1 m tube, {bc}, first 3 n = 1 modes", "exact Timoshenko beam (Cowper kappa)",
                 np.max(np.abs(f / f_timo - 1)), "< 1 % relative")


# ----------------------------------------------------------------------------- shell / ring
@pytest.mark.parametrize("n", [2, 3])
def test_short_ring_modes_match_thin_ring_theory(n, verification):
    """Oracle: thin ring of mean radius R, square section t x t (t/R = 0.025).
    In-plane (inextensional): ω² = EI/(ρAR⁴) · n²(n²−1)²/(n²+1).
    Out-of-plane (bending-torsion): ω² = EI/(ρAR⁴) · n²(n²−1)²/(n² + EI/GJ), J = 0.1406 t⁴.
    Both within 2 % (issue 3); the in-plane mode is the one with no axial motion."""
    t = 0.001
    mesh, facets = tube_mesh(A_IN, t, t, n_radial=3, n_axial=3)
    rows, _ = modes_of(assemble(mesh, facets, NIOBIUM, n), "free-free", 2)
    R, A, I, J = A_IN + t / 2, t * t, t**4 / 12, 0.1406 * t**4
    base = E * I / (RHO * A * R**4) * n**2 * (n**2 - 1) ** 2
    f_in = np.sqrt(base / (n**2 + 1)) / (2 * np.pi)
    f_out = np.sqrt(base / (n**2 + E * I / (G * J))) / (2 * np.pi)
    in_plane = [m for m in rows if m.energy_share["z"] < 0.01]
    out_plane = [m for m in rows if m.energy_share["z"] > 0.9]
    assert len(in_plane) == 1 and len(out_plane) == 1
    assert in_plane[0].family == out_plane[0].family == "shell"
    assert in_plane[0].frequency_hz == pytest.approx(f_in, rel=2e-2)
    assert out_plane[0].frequency_hz == pytest.approx(f_out, rel=2e-2)
    verification(f"ring mode n = {n}, in-plane", "thin-ring theory, inextensional",
                 abs(in_plane[0].frequency_hz / f_in - 1), "< 2 % relative")
    verification(f"ring mode n = {n}, out-of-plane", "thin-ring theory, bending-torsion",
                 abs(out_plane[0].frequency_hz / f_out - 1), "< 2 % relative")


# ----------------------------------------------------------------------------- rigid modes
@pytest.mark.parametrize("n, expected", [(0, 2), (1, 2), (2, 0)])
def test_rigid_mode_counts_are_exact(half_metre, n, expected, verification):
    """Oracle: rigid-body motions of an axisymmetric body per harmonic — free-free 2 at n = 0
    (axial translation, axial rotation), 2 at n = 1 (lateral translation, tilt), none at n >= 2;
    any support removes them. The rigid shapes have zero strain energy, and the n = 0 axial
    translation carries the whole tube mass πρ(b² − a²)L as effective axial mass."""
    L, systems = half_metre
    system = systems[n]
    counts = {}
    for bc in SUPPORTS:
        sol = solve_modes(system, bc, 4)
        n_rigid = counts[bc] = int(sol.rigid.sum())
        assert n_rigid == (expected if bc == "free-free" else 0)
        assert np.sum(~sol.rigid) == 4  # count is elastic modes
        if n_rigid:
            X = sol.shapes[:, sol.rigid]
            strain_energy = np.einsum("ik,ik->k", X, system.K @ X)
            assert np.all(strain_energy < 1e-8 * sol.eigenvalues[~sol.rigid][0])
            np.testing.assert_array_equal(sol.frequencies_hz[sol.rigid], 0.0)
    if n == 0:
        sol = solve_modes(system, "free-free", 1)
        m_eff = effective_axial_mass(system, sol.shapes)
        assert m_eff[0] == pytest.approx(np.pi * RHO * (B_OUT**2 - A_IN**2) * L, rel=1e-10)
    verification(f"rigid modes at n = {n}, free-free (count)", "2 at n = 0, 2 at n = 1, none above; none supported",
                 counts["free-free"], f"exactly {expected} (and 0 with each support)")


def test_shapes_mass_orthonormal_and_clamped(half_metre):
    """Oracle: M-orthonormality φᵢᵀMφⱼ = δᵢⱼ of the returned shapes and exact zeros on the
    clamped dofs; backward error ‖Kφ − λMφ‖/((‖K‖ + |λ|‖M‖)‖φ‖) below 1e-12 for every mode
    and the relative residual ‖Kφ − λMφ‖/‖Kφ‖ below 1e-6 for the elastic ones."""
    L, systems = half_metre
    system = systems[1]
    for bc in ("free-free", "mid-fixed"):
        sol = solve_modes(system, bc, 6)
        G_m = sol.shapes.T @ (system.M @ sol.shapes)
        np.testing.assert_allclose(G_m, np.eye(G_m.shape[0]), atol=1e-9)
        assert np.all(sol.shapes[system.clamped_dofs(bc)] == 0.0)
        assert np.all(sol.residuals < 1e-12)
        assert np.all(sol.relative_residuals[~sol.rigid] < 1e-6)


def test_families_and_multiplicity(half_metre):
    """Oracle: the n = 0 problem decouples into pure U_θ (torsion, share_θ = 1) and pure r-z
    motion; n >= 1 modes stand for 2 3-D modes each; energy shares sum to 1."""
    L, systems = half_metre
    mesh, facets = tube_mesh(A_IN, T, L, n_radial=1, n_axial=60)
    res = compute_modes(mesh, facets, NIOBIUM, [0, 1, 2], ["fixed-free"], 4)
    for m in res.modes:
        assert sum(m.energy_share.values()) == pytest.approx(1.0, abs=1e-12)
        assert m.multiplicity == (1 if m.harmonic == 0 else 2)
        if m.family == "torsional":
            assert m.energy_share["theta"] > 1 - 1e-9
        if m.harmonic == 0 and m.family != "torsional":
            assert m.energy_share["theta"] < 1e-9
    assert {m.family for m in res.select(harmonic=1)} == {"bending"}
    assert {m.family for m in res.select(harmonic=2)} == {"shell"}
    assert {m.family for m in res.select(harmonic=0)} == {"torsional", "longitudinal"}


def test_ring_breathing_mode_is_a_shell_mode_at_ring_frequency():
    """Oracle: breathing (n = 0, radial) mode of a thin ring, ω² = E/(ρR²) (Love), within 2 %;
    the classifier must call it ``shell`` (radial breathing), never ``longitudinal``."""
    t = 0.001
    mesh, facets = tube_mesh(A_IN, t, t, n_radial=3, n_axial=3)
    rows, _ = modes_of(assemble(mesh, facets, NIOBIUM, 0), "free-free", 4)
    breathing = [m for m in rows if m.energy_share["r"] > 0.9]
    assert len(breathing) >= 1
    R = A_IN + t / 2
    assert breathing[0].frequency_hz == pytest.approx(np.sqrt(E / RHO) / R / (2 * np.pi), rel=2e-2)
    assert breathing[0].family == "shell"


def test_scalar_mass_expansion_equals_vector_mass_form(half_metre):
    """Oracle: two assemblies of the same mass — the vector BilinearForm on
    ElementVector(ElementTriP2(), 3) and the scalar P2 mass ⊗ I₃ used by assemble — agree to
    round-off."""
    from skfem import asm

    from cavityrom.fem.forms import mass_form

    L, systems = half_metre
    system = systems[2]
    M_vec = asm(mass_form(2, RHO), system.basis)
    assert abs(M_vec - system.M).max() < 1e-12 * abs(M_vec).max()


def test_slender_tube_rigid_modes_exact_next_to_a_sub_hertz_mode():
    """Oracle: Euler–Bernoulli free-free beam, f_j = (β_jL)²/(2πL²)·√(EI/ρA), β₁L = 4.7300,
    β₂L = 7.8532, for a 20 m tube (L/D = 240) whose first elastic mode (0.89 Hz) lies below the
    1 Hz shift: the two n = 1 rigid modes must still be found exactly (round-off makes their
    ω² ≈ 1e-3, no ratio test would separate them) and the beam modes within 0.1 %."""
    L = 20.0
    mesh, facets = tube_mesh(A_IN, T, L, n_radial=2, n_axial=1000)
    system = assemble(mesh, facets, NIOBIUM, 1)
    sol = solve_modes(system, "free-free", 2)
    assert sol.rigid.tolist() == [True, True, False, False]
    A = np.pi * (B_OUT**2 - A_IN**2)
    I = np.pi * (B_OUT**4 - A_IN**4) / 4
    f_eb = np.array([4.730040745, 7.853204624]) ** 2 / (2 * np.pi * L**2) * np.sqrt(E * I / (RHO * A))
    np.testing.assert_allclose(sol.frequencies_hz[2:], f_eb, rtol=1e-3)
    G_m = sol.shapes.T @ (system.M @ sol.shapes)
    np.testing.assert_allclose(G_m, np.eye(4), atol=1e-9)
