"""End masses (``[geometry] end_mass_kg``) in the FE mass matrix, against exact results.

Oracles: the rigid-body mass of a free-free tube with end masses is exactly the tube mass plus
both masses (conservation of momentum: the masses move with the faces); the first longitudinal
mode of a fixed-free rod with a tip mass m_t solves βL tan(βL) = m_rod / m_t (Rayleigh's
classical result, f = βc/2π, c = sqrt(E/ρ)); and the stage hashes: a changed end mass changes the
geometry digest, so the modes stage recomputes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cavityrom.config import MaterialConfig, load_config
from cavityrom.fem import assemble, effective_axial_mass, rigid_body_fields, solve_modes, tube_mesh
from cavityrom.fem.endmass import face_area

NIOBIUM = MaterialConfig(youngs_modulus_gpa=104.9, poisson_ratio=0.397, density_kg_m3=8570.0)
A_IN, T = 0.039, 0.0028


def tube_mass(length: float) -> float:
    return NIOBIUM.density_kg_m3 * math.pi * ((A_IN + T) ** 2 - A_IN ** 2) * length


def test_face_area_is_the_annulus():
    """Oracle: the end face of the tube mesh is the annulus π(b² − a²)."""
    mesh, facets = tube_mesh(A_IN, T, 0.3, n_radial=2, n_axial=10)
    sys0 = assemble(mesh, facets, NIOBIUM, 0)
    area = math.pi * ((A_IN + T) ** 2 - A_IN ** 2)
    assert face_area(sys0.basis, facets, "end_left") == pytest.approx(area, rel=1e-12)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_end_mass_on_the_operator_pattern_equals_direct_assembly(n, verification):
    """Cross-check of two assemblies: M(n) of FourierOperators (the face matrix scattered onto the
    volume mass pattern) = the volume mass without end masses + scikit-fem's own assembly of
    the face form with the θ-weight of harmonic n (2π at n = 0, π else), to round-off."""
    from cavityrom.fem import FourierOperators, end_mass_matrix

    mesh, facets = tube_mesh(A_IN, T, 0.3, n_radial=2, n_axial=10)
    bare = FourierOperators(mesh, facets, NIOBIUM).system(n).M
    loaded = FourierOperators(mesh, facets, NIOBIUM, end_mass_kg=(0.7, 1.9)).system(n)
    direct = bare + end_mass_matrix(loaded.basis, facets, (0.7, 1.9), harmonic=n)
    assert abs(loaded.M - direct).max() < 1e-12 * abs(direct).max()
    assert loaded.M.nnz == bare.nnz          # on the same pattern: the support plans still fit
    verification(f"end masses on the operator pattern, M(n = {n})", "direct scikit-fem assembly of the face form",
                 abs(loaded.M - direct).max() / abs(direct).max(), "< 1e-12 of max |M|")


def test_rigid_free_free_mass_is_tube_plus_end_masses(verification):
    """Oracle: momentum conservation; the axial and lateral rigid mass = tube + m_left + m_right."""
    L, m1, m2 = 0.3, 0.7, 1.9
    mesh, facets = tube_mesh(A_IN, T, L, n_radial=2, n_axial=20)
    total = tube_mass(L) + m1 + m2
    s0 = assemble(mesh, facets, NIOBIUM, 0, end_mass_kg=(m1, m2))
    e = s0.axial_unit_displacement()
    assert float(e @ s0.M @ e) == pytest.approx(total, rel=1e-10)
    sol = solve_modes(s0, "free-free", 2)
    meff = effective_axial_mass(s0, sol.shapes)
    assert max(meff[sol.rigid]) == pytest.approx(total, rel=1e-8)
    s1 = assemble(mesh, facets, NIOBIUM, 1, end_mass_kg=(m1, m2))
    lateral = rigid_body_fields(s1)[:, 0]   # U_r = 1, U_θ = −1: a unit translation along x
    assert float(lateral @ s1.M @ lateral) == pytest.approx(total, rel=1e-10)
    verification("end masses: rigid-body mass, axial", "momentum: tube + both end masses",
                 abs(float(e @ s0.M @ e) / total - 1), "< 1e-10 relative")
    verification("end masses: rigid-body mass, lateral", "momentum: tube + both end masses",
                 abs(float(lateral @ s1.M @ lateral) / total - 1), "< 1e-10 relative")


@pytest.mark.parametrize("ratio", [1.0, 4.0])
def test_fixed_free_rod_with_tip_mass(ratio, verification):
    """Oracle: βL tan(βL) = m_rod / m_tip for the first longitudinal mode, within 0.5 %."""
    L = 1.0
    m_tip = tube_mass(L) / ratio
    mesh, facets = tube_mesh(A_IN, T, L, n_radial=1, n_axial=100)
    system = assemble(mesh, facets, NIOBIUM, 0, end_mass_kg=(m_tip, 0.0))  # free end = left
    sol = solve_modes(system, "fixed-free", 3)
    from cavityrom.fem import energy_shares

    shares = energy_shares(system, sol.shapes)
    f_long = [f for f, s in zip(sol.frequencies_hz, shares) if s[1] > 0.5][0]
    bl = brentq(lambda x: x * math.tan(x) - ratio, 1e-6, math.pi / 2 - 1e-9)
    c = math.sqrt(NIOBIUM.youngs_modulus_pa / NIOBIUM.density_kg_m3)
    f_exact = bl * c / (2 * math.pi * L)
    assert f_long == pytest.approx(f_exact, rel=5e-3)
    bare = math.pi / 2 * c / (2 * math.pi * L)  # the tip mass must have lowered it markedly
    assert f_long < 0.9 * bare
    verification(f"end masses: fixed-free rod with a tip mass m_rod/{ratio:g}, first longitudinal mode",
                 "Rayleigh: βL tan βL = m_rod/m_tip", abs(f_long / f_exact - 1), "< 0.5 % relative")


def test_end_mass_recomputes_the_modes_stage():
    """Oracle: the stage hashes. geometry.end_mass_kg is read by the geometry stage (its whole
    section), so the geometry digest and therefore the modes digest change with it."""
    from cavityrom.registry import stage_named
    from cavityrom.stage import stage_digest

    geo, modes = stage_named("geometry"), stage_named("modes")
    digests = []
    for m in ("[0, 0]", "[0, 1.5]"):
        cfg = load_config(overrides=[f"geometry.end_mass_kg={m}"])
        g = stage_digest(geo, cfg, {})
        digests.append((g, stage_digest(modes, cfg, {"geometry": g})))
    assert digests[0][0] != digests[1][0] and digests[0][1] != digests[1][1]


def test_end_mass_through_the_stage_lowers_the_cavity_modes():
    """Cross-check of two paths: fem.solve (the stage, reading geometry.end_mass_kg) against the
    operators of its own result (ModalResult.system, reassembled from the provenance); the
    end masses lower every n = 0 fixed-free frequency (Rayleigh: more mass, same stiffness)."""
    from cavityrom.fem import solve
    from cavityrom.geometry import build

    ov = ["geometry.cells=1", "mesh.size_mm=4", "modes.harmonics=[0]", "modes.count=3",
          'modes.supports=["fixed-free"]']
    f = {}
    for m in ("[0, 0]", "[1.0, 1.0]"):
        cfg = load_config(overrides=ov + [f"geometry.end_mass_kg={m}"])
        res = solve(build(cfg), cfg)
        f[m] = np.array([x.frequency_hz for x in res.modes])
        res.systems.clear()
        again = res.solve("fixed-free", 0, 3).frequencies_hz
        np.testing.assert_allclose(again, f[m], rtol=1e-9)
    assert np.all(f["[1.0, 1.0]"] < f["[0, 0]"] * 0.999)
