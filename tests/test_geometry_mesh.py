"""Gmsh mesh of the wall: accuracy of the boundary, mass, named boundaries in scikit-fem, files."""

import dataclasses

import numpy as np
import pytest

from cavityrom.config import default_config, load_config
from cavityrom.geometry import BOUNDARY_NAMES, CavityMesh, build_geometry, mesh_geometry
from cavityrom.geometry.mesh import outer_offset_error

RHO = 8570.0


@pytest.fixture(scope="module")
def tesla():
    geom = build_geometry(default_config().geometry)
    return geom, mesh_geometry(geom, default_config().mesh.size_mm)


@pytest.fixture(scope="module")
def tube():
    geom = build_geometry(dataclasses.replace(default_config().geometry, cells=0))
    return geom, mesh_geometry(geom, 1.4)


def _facet_lengths(skmesh, facets):
    from skfem import ElementTriP2, FacetBasis, Functional

    @Functional
    def one(w):
        return 1.0 + 0.0 * w.x[0]

    return one.assemble(FacetBasis(skmesh, ElementTriP2(), facets=facets))


def test_outer_boundary_nodes_at_wall_thickness(tesla, verification):
    """Oracle: exact distance to the analytic inner contour; issue 2 asks for t within 0.5 %."""
    geom, mesh = tesla
    d = geom.distance_to_inner(mesh.nodes[mesh.boundary_nodes("outer")])
    assert np.max(np.abs(d / geom.wall_thickness_m - 1)) < 5e-3
    assert outer_offset_error(geom, mesh) < 1e-4  # what the exact offset actually achieves
    inner = geom.distance_to_inner(mesh.nodes[mesh.boundary_nodes("inner")])
    assert np.max(inner) < 1e-9  # inner nodes (mid-side ones too) lie on the exact contour
    verification("wall offset: outer nodes at t, TESLA default mesh", "exact distance to the analytic inner contour",
                 np.max(np.abs(d / geom.wall_thickness_m - 1)), "< 0.5 % relative")


def test_mesh_mass_matches_thin_wall_contour_mass(tesla, verification):
    """Oracle: 2 pi rho t ∫ r ds on the mid-surface (independent of the mesh); issue 2: within 1 %."""
    geom, mesh = tesla
    m_mesh, m_contour = mesh.mass_kg(RHO), geom.contour_mass_kg(RHO)
    assert m_mesh == pytest.approx(m_contour, rel=1e-2)
    assert m_mesh == pytest.approx(m_contour, rel=1e-5)  # curved P2 elements are that good
    verification("mesh mass, TESLA default mesh [kg]", f"thin-wall surface-of-revolution mass {m_contour:.4f} kg",
                 m_mesh, "< 1 % relative (1e-5 asserted too)")
    verification("mesh mass vs thin-wall contour mass, relative error", "2 pi rho t ∫ r ds on the mid-surface",
                 abs(m_mesh / m_contour - 1), "< 1 % relative (1e-5 asserted too)")


def test_tube_mesh_is_exact(tube):
    """Oracle: tube of radii 39 / 41.8 mm, 240 mm long: mass rho pi (R2^2 - R1^2) L, boundary
    lengths L (inner, outer) and t (end faces, mid), mid at z = L/2."""
    geom, mesh = tube
    R1, R2, L = 39e-3, 41.8e-3, 0.24
    assert mesh.mass_kg(RHO) == pytest.approx(RHO * np.pi * (R2**2 - R1**2) * L, rel=1e-12)
    sk, facets = mesh.to_skfem()
    for name, length in {"inner": L, "outer": L, "end_left": R2 - R1, "end_right": R2 - R1,
                         "mid": R2 - R1}.items():
        assert _facet_lengths(sk, facets[name]) == pytest.approx(length, rel=1e-12)
    mid = sk.p[:, sk.facets[:, facets["mid"]].ravel()]
    assert mid[1] == pytest.approx(np.full(mid.shape[1], L / 2), abs=1e-15)


def test_skfem_mesh_and_facets(tesla):
    """Oracle: Euler counts (P2 dofs = vertices + edges = all gmsh nodes), the boundary facets of
    skfem are exactly inner + outer + end faces, mid is interior, and the gmsh mid-side nodes are
    skfem's facet dof locations; arc length of `inner` equals the analytic contour length."""
    from skfem import Basis, ElementTriP2, ElementVector

    geom, mesh = tesla
    sk, facets = mesh.to_skfem()
    assert set(facets) == set(BOUNDARY_NAMES) and set(sk.boundaries) == set(BOUNDARY_NAMES)
    basis = Basis(sk, ElementVector(ElementTriP2(), 3))
    assert basis.N == 3 * mesh.n_nodes
    boundary = np.sort(np.concatenate([facets[k] for k in ("inner", "outer", "end_left", "end_right")]))
    assert np.array_equal(boundary, np.sort(sk.boundary_facets()))
    assert np.all(sk.f2t[1, facets["mid"]] >= 0)  # interior line
    for name, lines in mesh.boundaries.items():
        loc = sk.doflocs[:, sk.nvertices + facets[name]].T
        mids = mesh.nodes[lines[:, 2]]
        key = lambda a: np.lexsort(a.T)  # noqa: E731
        assert loc[key(loc)] == pytest.approx(mids[key(mids)], abs=1e-15)
    contour_length = sum(s.length() for s in geom.segments_mm) * 1e-3
    assert _facet_lengths(sk, facets["inner"]) == pytest.approx(contour_length, rel=1e-7)
    # mid: a radial line across the wall at the mid-plane, t long, >= 2 elements through it
    assert _facet_lengths(sk, facets["mid"]) == pytest.approx(geom.wall_thickness_m, rel=1e-12)
    assert len(facets["mid"]) >= 2
    zmid = sk.p[1, sk.facets[:, facets["mid"]].ravel()]
    assert zmid == pytest.approx(np.full(zmid.size, geom.mid_plane_z_m), abs=1e-15)
    assert sk.p[1, sk.facets[:, facets["end_left"]].ravel()] == pytest.approx(0.0, abs=1e-15)


def test_elements_are_valid_and_counter_clockwise(tesla):
    """Oracle: the Jacobian of every curved P2 element is positive at all quadrature points."""
    from skfem import Basis, ElementTriP2

    _, mesh = tesla
    sk, _ = mesh.to_skfem()
    det = sk._mapping().detDF(Basis(sk, ElementTriP2(), intorder=4).X)
    assert np.all(det > 0)


def test_msh_round_trip_keeps_names(tmp_path, tesla):
    """Oracle: identity after write/read (the names are what skfem's own reader would drop)."""
    _, mesh = tesla
    mesh.save(tmp_path / "mesh.msh", tmp_path / "mesh.vtu")
    back = CavityMesh.load(tmp_path / "mesh.msh")
    assert np.array_equal(back.triangles, mesh.triangles)
    assert back.nodes == pytest.approx(mesh.nodes, abs=1e-15)
    for name in BOUNDARY_NAMES:
        assert np.array_equal(back.boundaries[name], mesh.boundaries[name])
    f1, f2 = mesh.to_skfem()[1], back.to_skfem()[1]
    assert all(np.array_equal(f1[k], f2[k]) for k in BOUNDARY_NAMES)
    import meshio

    vtu = meshio.read(tmp_path / "mesh.vtu")
    assert vtu.cells_dict["triangle6"].shape == mesh.triangles.shape


def test_repeated_meshing_in_one_process(tube):
    """Oracle: determinism -- a second gmsh session gives the identical mesh; gmsh is finalised."""
    import gmsh

    geom, mesh = tube
    again = mesh_geometry(geom, 1.4)
    assert np.array_equal(again.triangles, mesh.triangles)
    assert not gmsh.isInitialized()


@pytest.mark.parametrize("cells", [1, 2])
def test_small_cavities_and_rings(cells):
    """Oracle: thin-wall contour mass (with the ring plates' annulus volume added) and the
    wall thickness of the outer nodes; with rings at an even count the mid line runs up the ring."""
    cfg = load_config(overrides=[f"geometry.cells={cells}", "geometry.beam_pipe_length_mm=[30.0, 0.0]"]
                      + (["geometry.stiffening_rings.enabled=true"] if cells == 2 else []))
    geom = build_geometry(cfg.geometry)
    mesh = mesh_geometry(geom, 2.0)
    assert mesh.mass_kg(RHO) == pytest.approx(geom.contour_mass_kg(RHO), rel=1e-4)
    assert outer_offset_error(geom, mesh) < 5e-3
    sk, facets = mesh.to_skfem()
    length = _facet_lengths(sk, facets["mid"])
    if cells == 2:
        assert len(geom.rings) == 1
        assert length == pytest.approx((54.0 - 35.0) * 1e-3, rel=1e-12)
    else:
        assert length == pytest.approx(geom.wall_thickness_m, rel=1e-12)
    # no beam pipe on the right: the right end face is at the iris radius
    r = sk.p[0, sk.facets[:, facets["end_right"]].ravel()]
    assert r.min() == pytest.approx(39e-3, abs=1e-12)


def test_bad_mesh_size_is_input_error(tube):
    """Oracle: the parameter is named (issue 2: bad input -> InputError, not a gmsh traceback)."""
    from cavityrom.errors import InputError

    geom, _ = tube
    for size in (0.0, -1.0, 1e-4):
        with pytest.raises(InputError) as exc:
            mesh_geometry(geom, size)
        assert exc.value.parameter == "mesh.size_mm"


def test_reentrant_cavity_meshes_exactly():
    """Oracle: thin-wall contour mass and exact offset distance, for a cavity whose walls lean back
    (the z-profile is not a graph r(z), so nothing in the meshing may assume one)."""
    from test_geometry import _reentrant

    geom = build_geometry(load_config(overrides=_reentrant(5.0, cells=2)).geometry)
    mesh = mesh_geometry(geom, 2.0)
    assert outer_offset_error(geom, mesh) < 1e-4
    assert mesh.mass_kg(RHO) == pytest.approx(geom.contour_mass_kg(RHO), rel=1e-5)
