"""Geometry stage without meshing: half-cell tangents, cavity assembly, offset, feasibility checks."""

import dataclasses

import numpy as np
import pytest

from cavityrom.config import HalfCellConfig, default_config, load_config
from cavityrom.errors import InputError
from cavityrom.geometry import CavityGeometry, EllipseArc, Line, build_geometry, solve_half_cell


@pytest.fixture(scope="module")
def tesla():
    return build_geometry(default_config().geometry)


def test_active_length_is_sum_of_published_half_cells(tesla, verification):
    """Oracle: issue 2 / TESLA table, 16 x 57.7 + 55.716 + 56.815 = 1035.731 mm."""
    assert tesla.active_length_mm == pytest.approx(1035.731, abs=0.01)
    assert tesla.total_length_mm == pytest.approx(1035.731 + 240.0, abs=0.01)
    # the contour ends exactly there, at the beam-pipe radius
    end = tesla.inner_contour()[-1] * 1e3
    assert end == pytest.approx([39.0, 1275.731], abs=1e-9)
    verification("geometry: TESLA active length [mm]", "published 16 x 57.7 + 55.716 + 56.815 = 1035.731 mm",
                 tesla.active_length_mm, "within 0.01 mm")


def test_wall_angles_match_published_tesla_values(tesla, verification):
    """Oracle: TESLA mid-cell wall angle 13.3 deg (bdsim Tesla9Cell), issue 2 figures 13.28 / 16.0 / 17.3."""
    a = tesla.wall_angle_deg
    assert a["mid"] == pytest.approx(13.28, abs=0.05)
    assert a["end_left"] == pytest.approx(16.0, abs=0.1)
    assert a["end_right"] == pytest.approx(17.3, abs=0.1)
    for key, published, bound in (("mid", 13.28, 0.05), ("end_left", 16.0, 0.1), ("end_right", 17.3, 0.1)):
        verification(f"geometry: wall angle, {key} [deg]", f"published TESLA {published} deg", a[key],
                     f"within {bound} deg")


@pytest.mark.parametrize("name", ["mid_cell", "end_cell_left", "end_cell_right"])
def test_tangent_points_satisfy_both_ellipse_equations(name):
    """Oracle: implicit ellipse equations; the wall direction is normal to both ellipse gradients."""
    p = getattr(default_config().geometry, name)
    hc = solve_half_cell(p, name)
    (r1, z1), (r2, z2) = hc.iris_tangent_mm, hc.equator_tangent_mm
    assert (z1 / p.a) ** 2 + ((r1 - p.Ri - p.b) / p.b) ** 2 == pytest.approx(1.0, abs=1e-12)
    assert ((z2 - p.L) / p.A) ** 2 + ((r2 - p.Req + p.B) / p.B) ** 2 == pytest.approx(1.0, abs=1e-12)
    d = np.array([z2 - z1, r2 - r1])
    d /= np.linalg.norm(d)
    g1 = np.array([z1 / p.a**2, (r1 - p.Ri - p.b) / p.b**2])
    g2 = np.array([(z2 - p.L) / p.A**2, (r2 - p.Req + p.B) / p.B**2])
    assert abs(d @ g1) / np.linalg.norm(g1) < 1e-10
    assert abs(d @ g2) / np.linalg.norm(g2) < 1e-10
    # internal tangent: the ellipse centres lie on opposite sides of the wall
    side = lambda c: d[0] * (c[1] - r1) - d[1] * (c[0] - z1)  # noqa: E731
    assert side((0.0, p.Ri + p.b)) * side((p.L, p.Req - p.B)) < 0
    assert np.degrees(np.arctan2(d[0], d[1])) == pytest.approx(hc.wall_angle_deg, abs=1e-9)


def test_circular_half_cell_matches_analytic_internal_tangent():
    """Oracle: two circles of radii r1, r2, centre distance D: the internal tangent makes
    acos((r1 + r2)/D) with the centre line, so alpha = acos((r1+r2)/D) - atan(H/L)."""
    p = HalfCellConfig(A=30.0, B=30.0, a=10.0, b=10.0, Ri=35.0, L=57.7, Req=103.353)
    hc = solve_half_cell(p, "x")
    H = (p.Req - p.B) - (p.Ri + p.b)
    D = np.hypot(p.L, H)
    expected = np.degrees(np.arccos((p.a + p.A) / D) - np.arctan2(H, p.L))
    assert hc.wall_angle_deg == pytest.approx(expected, abs=1e-10)


def test_reentrant_wall_is_found_too():
    """Oracle: analytic circle tangent again, for a cell whose wall leans back (alpha < 0), where
    the upper internal tangent must still be chosen (no 4-unknown fsolve landing elsewhere)."""
    p = HalfCellConfig(A=25.0, B=25.0, a=25.0, b=25.0, Ri=35.0, L=40.0, Req=140.0)
    hc = solve_half_cell(p, "x")
    H = (p.Req - p.B) - (p.Ri + p.b)
    D = np.hypot(p.L, H)
    expected = np.degrees(np.arccos((p.a + p.A) / D) - np.arctan2(H, p.L))
    assert expected < 0
    assert hc.wall_angle_deg == pytest.approx(expected, abs=1e-10)


def test_smallest_concave_radius_is_a2_over_b(tesla):
    """Oracle: radius of curvature of an ellipse at the end of its b axis is a^2/b."""
    p = default_config().geometry.mid_cell
    iris = solve_half_cell(p, "m").segments[0]
    assert iris.min_concave_radius() == pytest.approx(p.a**2 / p.b, rel=1e-12)
    assert solve_half_cell(p, "m").segments[2].min_concave_radius() == np.inf  # equator: convex


def test_contour_is_continuous_and_tangent_continuous(tesla):
    """Oracle: G1 continuity of ellipse/line/ellipse joints, checked from the segments themselves."""
    segs = tesla.segments_mm
    for s, n in zip(segs[:-1], segs[1:]):
        assert np.allclose(s.end, n.start, atol=1e-9)
        assert np.allclose(s.tangent(np.array([1.0])), n.tangent(np.array([0.0])), atol=1e-9)


def test_distance_to_inner_is_exact_on_normal_offsets(tesla):
    """Oracle: a point P + s n (|s| below the radius of curvature) is at distance |s| from the contour."""
    rng = np.random.default_rng(1)
    pts, dist = [], []
    for seg in tesla.segments_mm:
        u = rng.uniform(0.05, 0.95, 5)
        s = rng.uniform(-1.0, 2.5, 5)  # mm, both sides
        pts.append(seg.point(u) + s[:, None] * seg.normal(u))
        dist.append(np.abs(s))
    pts, dist = np.vstack(pts) * 1e-3, np.concatenate(dist) * 1e-3
    assert tesla.distance_to_inner(pts) == pytest.approx(dist, abs=1e-12)


def test_outer_contour_is_at_wall_thickness(tesla):
    """Oracle: the exact offset is at distance t from the whole inner contour (no self-intersection)."""
    d = tesla.distance_to_inner(tesla.outer_contour(41))
    assert d == pytest.approx(np.full(d.shape, 2.8e-3), rel=1e-9)


def test_mid_plane_is_middle_equator_or_iris():
    """Oracle: docs/design.md: odd cells -> equator of the middle cell, even -> middle iris, tube -> half."""
    g = default_config().geometry
    cases = {9: (120 + 55.716 + 8 * 57.7, 103.353), 2: (120 + 55.716 + 57.7, 35.0),
             1: (120 + 55.716, 103.353), 0: (120.0, 39.0)}
    for cells, (z_mm, r_mm) in cases.items():
        geom = build_geometry(dataclasses.replace(g, cells=cells))
        assert geom.mid_plane_z_m * 1e3 == pytest.approx(z_mm, abs=1e-9)
        assert geom.inner_radius_at_mid_mm() == pytest.approx(r_mm, abs=1e-9)


def test_tube_contour_mass_is_exact():
    """Oracle: a tube of radii R, R + t and length L has mass rho pi ((R+t)^2 - R^2) L."""
    geom = build_geometry(dataclasses.replace(default_config().geometry, cells=0))
    R, t, L = 39e-3, 2.8e-3, 0.24
    assert geom.contour_mass_kg(8570.0) == pytest.approx(8570.0 * np.pi * ((R + t) ** 2 - R**2) * L, rel=1e-12)


def test_thin_wall_mass_against_exact_offset_volume(tesla):
    """Oracle: exact volume of the offset wall, 2 pi ∫ds [r t + (n_r - kappa r) t^2/2 - kappa n_r t^3/3]
    (Pappus with dA = (1 - kappa s) ds ds'), integrated independently by Gauss-Legendre per segment."""
    from cavityrom.geometry.contour import gauss_legendre

    t = tesla.wall_thickness_mm
    u, w = gauss_legendre(80)
    vol = 0.0
    for s in tesla.segments_mm:
        r, nr, k, sp = s.point(u)[:, 0], s.normal(u)[:, 0], s.curvature(u), s.speed(u)
        vol += np.sum(w * sp * (r * t + (nr - k * r) * t**2 / 2 - k * nr * t**3 / 3))
    exact = 2 * np.pi * vol * 1e-9 * 8570.0
    assert tesla.contour_mass_kg(8570.0) == pytest.approx(exact, rel=1e-4)


def test_save_load_round_trip(tmp_path, tesla):
    """Oracle: the file stores the config; rebuilding from it gives the same numbers."""
    tesla.save(tmp_path / "geometry.json", mass_kg=1.0, nodes=3, elements=4)
    back = CavityGeometry.load(tmp_path / "geometry.json")
    assert back.active_length_mm == tesla.active_length_mm
    assert back.wall_angle_deg == tesla.wall_angle_deg
    assert back.mid_plane_z_m == tesla.mid_plane_z_m
    assert back.config == tesla.config


def test_segment_mirroring_preserves_shape():
    """Oracle: mirror symmetry z -> 2 m - z of points; mirrored arc traversed in reverse."""
    arc = EllipseArc(center=(54.0, 0.0), semi_r=19.0, semi_z=12.0, theta_start=-np.pi / 2, theta_end=-0.2)
    mir = arc.mirrored(10.0)
    u = np.linspace(0, 1, 7)
    p, q = arc.point(u), mir.point(1 - u)
    assert q[:, 0] == pytest.approx(p[:, 0])
    assert q[:, 1] == pytest.approx(20.0 - p[:, 1])
    # the metal side stays the metal side: curvature sign is kept
    assert np.sign(mir.curvature(u)) == pytest.approx(np.sign(arc.curvature(u)))
    line = Line((1.0, 2.0), (3.0, 5.0)).mirrored(0.0)
    assert line.start == (3.0, -5.0) and line.end == (1.0, -2.0)


# --------------------------------------------------------------------------- infeasible shapes


@pytest.mark.parametrize(
    "overrides, parameter",
    [
        # A and a so large the iris and equator ellipses overlap: no tangent wall
        (["geometry.mid_cell.A=50.0", "geometry.mid_cell.a=20.0"], "geometry.mid_cell.a"),
        (["geometry.end_cell_left.a=30.0", "geometry.end_cell_left.A=40.0"], "geometry.end_cell_left.a"),
        (["geometry.mid_cell.A=60.0"], "geometry.mid_cell.A"),
        (["geometry.mid_cell.b=40.0"], "geometry.mid_cell.b"),
        # t >= a^2/b = 7.579 mm at the mid-cell iris bottom
        (["geometry.wall_thickness_mm=7.6"], "geometry.wall_thickness_mm"),
        # right end cell a^2/b = 6.328 mm
        (["geometry.wall_thickness_mm=6.4"], "geometry.wall_thickness_mm"),
        (["geometry.beam_pipe_radius_mm=40.0"], "geometry.beam_pipe_radius_mm"),
        (["geometry.end_cell_left.Req=100.0"], "geometry.end_cell_left.Req"),
        (["geometry.cells=1", "geometry.end_cell_right.Req=100.0"], "geometry.end_cell_right.Req"),
        (["geometry.stiffening_rings.enabled=true", "geometry.stiffening_rings.outer_radius_mm=110.0"],
         "geometry.stiffening_rings.outer_radius_mm"),
        (["geometry.stiffening_rings.enabled=true", "geometry.stiffening_rings.thickness_mm=20.0"],
         "geometry.stiffening_rings.thickness_mm"),
        (["geometry.stiffening_rings.enabled=true", "geometry.cells=1"], "geometry.stiffening_rings.enabled"),
    ],
)
def test_infeasible_geometry_names_the_parameter(overrides, parameter):
    """Oracle: the feasibility conditions of issue 2 (tangent existence, t < a^2/b, joints)."""
    cfg = load_config(overrides=overrides)
    with pytest.raises(InputError) as exc:
        build_geometry(cfg.geometry)
    assert exc.value.parameter == parameter


def test_thickness_limit_is_the_smallest_a2_over_b():
    """Oracle: a^2/b of the three irises: mid 7.579, left 7.407, right 81/12.8 = 6.328 mm; just
    above the smallest the right end cell is named, just below it the exact offset is still at t."""
    cfg = load_config(overrides=["geometry.wall_thickness_mm=6.33"])
    with pytest.raises(InputError) as exc:
        build_geometry(cfg.geometry)
    assert "end_cell_right" in exc.value.message and "6.328" in exc.value.message
    cfg = load_config(overrides=["geometry.wall_thickness_mm=6.32"])
    geom = build_geometry(cfg.geometry)
    d = geom.distance_to_inner(geom.outer_contour(41))
    assert d == pytest.approx(np.full(d.shape, 6.32e-3), rel=1e-9)


def _reentrant(t_mm: float, cells: int = 3) -> list[str]:
    """Circular half-cells (A = B = a = b = 25 mm, L = 40 mm) whose walls lean back by 11-12 deg."""
    out = [f"geometry.cells={cells}", f"geometry.wall_thickness_mm={t_mm}"]
    for n in ("mid_cell", "end_cell_left", "end_cell_right"):
        ri = 35.0 if n == "mid_cell" else 39.0
        out += [f"geometry.{n}.{k}={v}" for k, v in
                dict(A=25.0, B=25.0, a=25.0, b=25.0, Ri=ri, L=40.0, Req=140.0).items()]
    return out


def test_global_self_intersection_of_a_reentrant_wall():
    """Oracle: the exact offset must lie at distance t from the *whole* contour. In a re-entrant
    cavity the metal between neighbouring cells narrows outwards, so the walls of neighbouring
    cells collide at t = 18 mm although t < a^2/b = 25 mm locally; at 15 mm they do not."""
    geom = build_geometry(load_config(overrides=_reentrant(15.0)).geometry)
    assert geom.wall_angle_deg["mid"] < -11.0
    d = geom.distance_to_inner(geom.outer_contour(41))
    assert d == pytest.approx(np.full(d.shape, 15e-3), rel=1e-9)
    with pytest.raises(InputError) as exc:
        build_geometry(load_config(overrides=_reentrant(18.0)).geometry)
    assert exc.value.parameter == "geometry.wall_thickness_mm" and "self-intersects" in exc.value.message
