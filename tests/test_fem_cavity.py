"""FE stage on the TESLA nine-cell cavity mesh from the geometry stage."""

from __future__ import annotations

import os

import numpy as np
import pytest

from cavityrom.config import SUPPORTS, default_config
from cavityrom.fem import assemble, compute_modes, effective_axial_mass, solve_modes
from cavityrom.geometry import build_geometry, mesh_geometry

REDUCED = bool(os.environ.get("CAVITYROM_REDUCED"))
CFG = default_config()


@pytest.fixture(scope="module")
def coarse():
    cmesh = mesh_geometry(build_geometry(CFG.geometry), 3.0)
    return cmesh, *cmesh.to_skfem()


def test_rigid_translation_carries_the_cavity_mass(coarse):
    """Oracle: mass conservation — the free-free n = 0 rigid axial translation has effective
    axial mass Γ² = total mass, which the geometry stage integrates independently
    (CavityMesh.mass_kg, 2πρ∫r dA); the rigid rotation about the axis has Γ = 0."""
    cmesh, mesh, facets = coarse
    system = assemble(mesh, facets, CFG.material, 0)
    sol = solve_modes(system, "free-free", 2)
    m_eff = effective_axial_mass(system, sol.shapes)
    assert m_eff[0] == pytest.approx(cmesh.mass_kg(CFG.material.density_kg_m3), rel=1e-9)
    assert m_eff[1] < 1e-12 * m_eff[0]


def test_fixed_free_effective_masses_sum_below_total(coarse):
    """Oracle: the effective axial masses of one support are the squared components of e_z in
    an M-orthonormal basis (Bessel's inequality): their sum over any set of modes is at most
    the body mass, and the first longitudinal mode of the clamped cavity carries most of it
    (a uniform rod: 8/π² = 81 %)."""
    cmesh, mesh, facets = coarse
    res = compute_modes(mesh, facets, CFG.material, [0], ["fixed-free"], 12)
    m_tot = cmesh.mass_kg(CFG.material.density_kg_m3)
    m_eff = np.array([m.effective_axial_mass_kg for m in res.modes])
    assert m_eff.sum() <= m_tot * (1 + 1e-9)
    first = res.select(family="longitudinal")[0]
    assert first.index == 1 and first.effective_axial_mass_kg > 0.7 * m_tot


@pytest.mark.slow
def test_mesh_convergence_halving_size_changes_less_than_0p1_percent(verification):
    """Oracle: mesh convergence of P2 elements — at the default size (1.4 mm) halving the
    element size changes the first 10 frequencies of every support and harmonic by < 0.1 %.
    Reduced form (CAVITYROM_REDUCED): fixed-free, n = 0 only."""
    geom = build_geometry(CFG.geometry)
    h = CFG.mesh.size_mm
    supports = ["fixed-free"] if REDUCED else list(SUPPORTS)
    harmonics = [0] if REDUCED else [0, 1]
    freqs = []
    for size in (h, h / 2):
        mesh, facets = mesh_geometry(geom, size).to_skfem()
        res = compute_modes(mesh, facets, CFG.material, harmonics, supports, 10)
        freqs.append(np.array([m.frequency_hz for m in res.modes if m.family != "rigid"]))
    change = np.abs(freqs[0] / freqs[1] - 1)
    assert change.max() < 1e-3, change.max()
    assert np.all(freqs[0] >= freqs[1] * (1 - 1e-6))  # conforming P2: converges from above
    verification(f"mesh convergence, TESLA, first 10 modes ({', '.join(supports)}; n = {harmonics})",
                 f"halving the mesh size ({h} -> {h / 2} mm)", change.max(), "< 0.1 % relative")
