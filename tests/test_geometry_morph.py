"""Moving a wall mesh onto a nearby geometry (cavityrom.geometry.morph) against exact answers.

Oracles: the identity (a mesh moved onto its own geometry stays put); the exact offset wall (the
moved nodes of the inner and outer wall lie on the new inner contour and at exactly the new
thickness from it); the body's mass (a moved mesh and a fresh Gmsh mesh of the new geometry
enclose the same exact region: equal masses to 1e-6, the curved P2 mass integral being exact);
and smoothness (central differences of a frequency on moved meshes at two steps agree to
1e-3, as a smooth function's do, where fresh meshes jump).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cavityrom.config import load_config
from cavityrom.geometry import build_geometry, mesh_geometry
from cavityrom.geometry.morph import MorphError, can_morph, morph_mesh

ONE_CELL = load_config(overrides=["geometry.cells=1"]).geometry


@pytest.fixture(scope="module")
def reference():
    geom = build_geometry(ONE_CELL)
    return geom, mesh_geometry(geom, 4.0)


def test_identity_and_exact_offset_wall(reference, verification):
    """Oracles: identity to round-off; on the thicker wall every inner-wall node is on the new
    inner contour and every outer-wall node at the new thickness from it, to the 1e-6 to which
    Gmsh's outer spline put it at the old thickness (the relative depth is kept)."""
    geom, mesh = reference
    assert np.abs(morph_mesh(mesh, geom, geom).nodes - mesh.nodes).max() < 1e-15
    new = build_geometry(dataclasses.replace(ONE_CELL, wall_thickness_mm=3.3))
    moved = morph_mesh(mesh, geom, new)
    inner = new.distance_to_inner(moved.nodes[moved.boundary_nodes("inner")])
    outer = new.distance_to_inner(moved.nodes[moved.boundary_nodes("outer")])
    assert inner.max() < 1e-12
    np.testing.assert_allclose(outer, 3.3e-3, rtol=1e-6)
    assert moved.triangles is mesh.triangles or np.array_equal(moved.triangles, mesh.triangles)
    verification("mesh morphing: outer wall at the new t = 3.3 mm", "exact offset of the new inner contour",
                 np.max(np.abs(outer / 3.3e-3 - 1)), "< 1e-6 relative")


@pytest.mark.parametrize("changes", [{"wall_thickness_mm": 3.1},
                                     {"beam_pipe_length_mm": (150.0, 100.0)},
                                     {"end_cell_left": {"A": 41.0}}])
def test_moved_mesh_encloses_the_new_body(reference, changes, verification):
    """Oracle: the mass of the exact body; moved mesh = fresh Gmsh mesh of the new geometry."""
    geom, mesh = reference
    kw = {k: (dataclasses.replace(getattr(ONE_CELL, k), **v) if isinstance(v, dict) else v)
          for k, v in changes.items()}
    new = build_geometry(dataclasses.replace(ONE_CELL, **kw))
    moved = morph_mesh(mesh, geom, new)
    fresh = mesh_geometry(new, 4.0)
    assert moved.mass_kg(8570.0) == pytest.approx(fresh.mass_kg(8570.0), rel=1e-6)
    assert abs(moved.mass_kg(8570.0) / mesh.mass_kg(8570.0) - 1) > 1e-4   # it did change
    verification(f"mesh morphing: mass of the moved mesh, {', '.join(f'{k} = {v}' for k, v in changes.items())}", "a fresh Gmsh mesh of the new geometry",
                 abs(moved.mass_kg(8570.0) / fresh.mass_kg(8570.0) - 1), "< 1e-6 relative")


def test_frequencies_on_moved_meshes_are_smooth_in_the_wall(reference, verification):
    """Oracle: smoothness. d ln f / d t of the first fixed-free modes by central differences on
    moved meshes with steps 0.002 and 0.0005 mm agree to 1e-3 (O(h²) and round-off), and lie
    within 2 % of the secant of fresh meshes over ±0.05 mm (a different discretisation)."""
    from cavityrom.fem import compute_modes

    geom, mesh = reference
    material = load_config().material

    def freqs(m):
        sk, facets = m.to_skfem()
        res = compute_modes(sk, facets, material, [0, 1], ["fixed-free"], 3)
        return np.log([x.frequency_hz for x in res.modes if x.family != "rigid"])

    def moved(t):
        return morph_mesh(mesh, geom, build_geometry(dataclasses.replace(ONE_CELL,
                                                                         wall_thickness_mm=t)))

    t0 = ONE_CELL.wall_thickness_mm
    d = [(freqs(moved(t0 + h)) - freqs(moved(t0 - h))) / (2 * h) for h in (0.002, 0.0005)]
    np.testing.assert_allclose(d[0], d[1], rtol=1e-3, atol=1e-6)
    fresh = [freqs(mesh_geometry(build_geometry(dataclasses.replace(ONE_CELL, wall_thickness_mm=t)),
                                 4.0)) for t in (t0 - 0.05, t0 + 0.05)]
    np.testing.assert_allclose(d[0], (fresh[1] - fresh[0]) / 0.1, rtol=0.02, atol=1e-4)
    verification("mesh morphing: d ln f / d t by central differences at steps 0.002 and 0.0005 mm",
                 "smoothness: the two steps agree", np.max(np.abs(d[0] / d[1] - 1)), "< 1e-3 relative (atol 1e-6)")


def test_rings_cannot_be_morphed():
    """Stiffening rings are not part of the offset wall: refused, by name of the reason."""
    ringed = dataclasses.replace(load_config().geometry, stiffening_rings=dataclasses.replace(
        load_config().geometry.stiffening_rings, enabled=True))
    a, b = build_geometry(ringed), build_geometry(ringed)
    assert not can_morph(a, b)
    with pytest.raises(MorphError, match="rings"):
        morph_mesh(mesh_geometry(build_geometry(ONE_CELL), 6.0), a, b)
