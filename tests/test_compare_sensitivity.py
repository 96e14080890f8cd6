"""Sensitivity table d(ln f)/d(ln p) by central differences on the full FE path (coarse meshes).

The body is the plain tube (``geometry.cells = 0``): beam-pipe radius 39 mm, wall 2.8 mm, length
= the two pipe lengths, meshed by the geometry stage (Gmsh) like the cavity.
"""

from __future__ import annotations

import math

import pytest

from cavityrom.compare import perturbed_config, sensitivity_table
from cavityrom.config import load_config
from cavityrom.errors import InputError


@pytest.fixture(scope="module")
def tube_rows():
    cfg = load_config(overrides=["geometry.cells=0", "geometry.beam_pipe_length_mm=[200.0, 200.0]",
                                 "mesh.size_mm=2.0"])
    rows = sensitivity_table(cfg, supports=("free-free", "fixed-free"), step=0.05)
    return {(r.support, r.family, r.parameter): r for r in rows}


def test_youngs_modulus_and_density_exact(tube_rows, verification):
    """Oracle: for a homogeneous elastic body f ∝ sqrt(E/ρ) at fixed Poisson ratio, so
    d(ln f)/d(ln E) = +1/2 and d(ln f)/d(ln ρ) = −1/2 exactly, for every mode and support."""
    for (bc, fam, p), r in tube_rows.items():
        if p == "youngs_modulus":
            assert r.sensitivity == pytest.approx(0.5, abs=1e-6), (bc, fam)
        if p == "density":
            assert r.sensitivity == pytest.approx(-0.5, abs=1e-6), (bc, fam)
    for p, want in (("youngs_modulus", 0.5), ("density", -0.5)):
        verification(f"sensitivity d ln f / d ln {p}, tube, every mode and support",
                     f"f ∝ sqrt(E/rho): {want:+}", max(abs(r.sensitivity - want) for (_, _, q), r in tube_rows.items()
                                                        if q == p), "< 1e-6 absolute")


def test_tube_torsion_length_and_thickness(tube_rows):
    """Oracle: torsion of a circular tube, f_k = k/(2L)·sqrt(G/ρ) free-free and (2k−1)/(4L)·sqrt(G/ρ)
    clamped-free, independent of the radii: d(ln f)/d(ln L) = −1 and d(ln f)/d(ln t) = 0. The pipe
    length parameter scales both pipes, i.e. the whole tube. Tolerance 1e-3 (re-meshing noise)."""
    for bc in ("free-free", "fixed-free"):
        assert tube_rows[bc, "torsional", "beam_pipe_length"].sensitivity == pytest.approx(-1.0, abs=1e-3)
        assert tube_rows[bc, "torsional", "wall_thickness"].sensitivity == pytest.approx(0.0, abs=1e-3)


def test_tube_longitudinal_rod_limit(tube_rows):
    """Oracle: the Rayleigh–Love rod, f = k/(2L)·sqrt(E/ρ)·(1 − O((k π ν r/L)²)): the first
    longitudinal mode scales as 1/L and does not depend on the wall thickness, to within the
    lateral-inertia correction of a 0.4 m tube of radius 40 mm (a few per cent)."""
    for bc in ("free-free", "fixed-free"):
        assert tube_rows[bc, "longitudinal", "beam_pipe_length"].sensitivity == pytest.approx(-1.0, abs=0.03)
        assert abs(tube_rows[bc, "longitudinal", "wall_thickness"].sensitivity) < 0.01


def test_tube_bending_between_timoshenko_and_euler(tube_rows):
    """Oracle: Euler–Bernoulli f ∝ r/L² gives d(ln f)/d(ln L) = −2; shear and rotary inertia
    (Timoshenko) of a short tube lower the magnitude: −2 < S < −1. The thin-wall bending
    frequency barely depends on t (EI and ρA both ∝ t): |S_t| < 0.1."""
    for bc in ("free-free", "fixed-free"):
        s = tube_rows[bc, "bending", "beam_pipe_length"].sensitivity
        assert -2.0 < s < -1.0
        assert abs(tube_rows[bc, "bending", "wall_thickness"].sensitivity) < 0.1


def test_perturbed_config_and_bad_input():
    """Oracle: definition of the perturbation (both pipes scaled, everything else unchanged)."""
    cfg = load_config()
    pert = perturbed_config(cfg, "beam_pipe_length", math.exp(0.1))
    assert pert.geometry.beam_pipe_length_mm == pytest.approx([120 * math.exp(0.1)] * 2)
    assert pert.geometry.wall_thickness_mm == cfg.geometry.wall_thickness_mm
    with pytest.raises(InputError, match="sensitivity.parameters"):
        perturbed_config(cfg, "poisson", 1.1)
    with pytest.raises(InputError, match="sensitivity.step"):
        sensitivity_table(cfg, step=0.0)


def test_end_spring_enters_the_re_solves():
    """Oracle: a rod free at one end on an axial spring k at the other has x tan x = κ,
    x = βL, κ = kL/(EA), f = x c/(2π L); the spring does not scale with E, so
    d ln f/d ln E = 1/2 − κ / (x (tan x + x sec² x)) instead of 1/2. The fixed-free tube with
    ``supports.end_spring`` (on its clamped end) against that, to the rod model's accuracy (5e-3)
    (lateral inertia)."""
    from scipy.optimize import brentq

    L, r, t, E = 0.4, 0.039 + 0.0014, 0.0028, 104.9e9
    A = 2 * math.pi * r * t
    kappa = 1.0
    k = kappa * E * A / L
    cfg = load_config(overrides=["geometry.cells=0", "geometry.beam_pipe_length_mm=[200.0, 200.0]",
                                 "mesh.size_mm=2.0", "supports.end_spring=true",
                                 f"supports.end_spring_n_per_m={k}"])
    rows = sensitivity_table(cfg, supports=("fixed-free",), parameters=("youngs_modulus",),
                             families=("longitudinal",), step=0.05)
    x = brentq(lambda x: x * math.tan(x) - kappa, 1e-6, math.pi / 2 - 1e-9)
    want = 0.5 - kappa / (x * (math.tan(x) + x / math.cos(x) ** 2))
    assert want < 0.3
    assert rows[0].sensitivity == pytest.approx(want, abs=0.005)   # measured 0.1348 vs 0.1351


def test_eigenvalue_derivative_equals_central_differences_with_end_masses_and_spring():
    """Cross-check of two methods: d ln f/d ln E and d ln f/d ln ρ from the eigenvalue
    derivative on the computed modes (no re-solve) against central differences of full
    re-solves, on a tube with end masses and an end spring (where neither is ±1/2)."""
    from types import SimpleNamespace

    from cavityrom.compare.sensitivity import solve_config_modes

    cfg = load_config(overrides=["geometry.cells=0", "geometry.beam_pipe_length_mm=[200.0, 200.0]",
                                 "mesh.size_mm=2.8", "geometry.end_mass_kg=[0.4, 0.2]",
                                 "supports.end_spring=true", "supports.end_spring_n_per_m=2e8"])
    kw = dict(supports=("free-free", "fixed-free"), parameters=("youngs_modulus", "density"),
              families=("longitudinal", "bending"), step=0.005)
    base = solve_config_modes(cfg, [0, 1], ["free-free", "fixed-free"], 8)
    exact = {(r.support, r.family, r.parameter): r.sensitivity
             for r in sensitivity_table(cfg, base=base, **kw)}
    central = {(r.support, r.family, r.parameter): r.sensitivity
               for r in sensitivity_table(cfg, base=SimpleNamespace(modes=base.modes), **kw)}
    assert exact.keys() == central.keys() and len(exact) == 8
    for key, s in exact.items():
        # the central difference's O(h²) error: measured 1.4e-5 at h = 0.005 (2.3e-4 at 0.02)
        assert s == pytest.approx(central[key], abs=3e-5), key
    # the spring and the masses move them off ±1/2 (else the check would be vacuous)
    assert exact["fixed-free", "longitudinal", "youngs_modulus"] < 0.45
    assert exact["free-free", "longitudinal", "density"] > -0.49
