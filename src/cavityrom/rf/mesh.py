"""Gmsh mesh of the vacuum between the axis and the inner (RF) contour, second-order triangles.

The contour is the geometry stage's own list of exact segments (:attr:`CavityGeometry.segments_mm`,
lines and elliptic arcs, mm); each becomes the same exact OCC curve the wall mesh uses
(:func:`cavityrom.geometry.mesh.add_contour_curve`). An open contour (a cavity with beam pipes,
ends at r > 0) is closed by two radial lines at its end planes and the axis; a closed one (a
pillbox, ends on the axis) by the axis alone. The element size grows from ``wall_size_mm`` on the
metal wall to ``size_mm`` in the vacuum (gmsh Distance + Threshold fields).

Boundaries of the returned :class:`~cavityrom.geometry.CavityMesh`: ``axis`` (r = 0), ``wall``
(the metal contour), ``end_left`` and ``end_right`` (the beam-pipe cuts; absent for a closed
contour). Coordinates [r, z] in m.

Examples
--------
>>> m = mesh_vacuum(pillbox_contour(100.0, 50.0), size_mm=20.0, wall_size_mm=20.0)
>>> sorted(m.boundaries)
['axis', 'wall']
>>> float(m.nodes[:, 0].max()), float(m.nodes[:, 1].max())
(0.1, 0.05)
"""

from __future__ import annotations

import logging
import numbers

import numpy as np
from scipy.integrate import trapezoid

from ..errors import InputError, SolverError
from ..geometry.contour import Line, Segment
from ..geometry.mesh import CavityMesh, add_contour_curve, gmsh_session, mesh_from_gmsh

__all__ = ["mesh_vacuum", "pillbox_contour", "is_closed", "VACUUM_BOUNDARIES", "estimate_vacuum_elements",
           "check_vacuum_mesh", "MAX_VACUUM_ELEMENTS"]

logger = logging.getLogger(__name__)

#: Named boundaries of the vacuum mesh.
VACUUM_BOUNDARIES = ("axis", "wall", "end_left", "end_right")
#: largest estimated vacuum mesh (triangles): about ten times the default mesh of the TESLA
#: cavity, a few minutes of RF solves on the 2-core reference machine
MAX_VACUUM_ELEMENTS = 250_000


def pillbox_contour(radius_mm: float, length_mm: float) -> list[Segment]:
    """The metal contour of a closed cylinder (pillbox): end plate, side wall, end plate, mm."""
    R, d = float(radius_mm), float(length_mm)
    return [Line((0.0, 0.0), (R, 0.0)), Line((R, 0.0), (R, d)), Line((R, d), (0.0, d))]


def is_closed(segments_mm: list[Segment]) -> bool:
    """True when the contour starts and ends on the axis (no beam-pipe openings)."""
    scale = max(abs(c) for s in segments_mm for c in (*s.start, *s.end))
    return abs(segments_mm[0].start[0]) <= 1e-12 * scale and abs(segments_mm[-1].end[0]) <= 1e-12 * scale


def estimate_vacuum_elements(segments_mm: list[Segment], size_mm: float,
                             wall_size_mm: float) -> float:
    """Triangles of :func:`mesh_vacuum` on ``segments_mm``, estimated without meshing.

    ``E = 2.3 (A / h^2 + 2.5 L / w - 2 L / h)`` for the area ``A = ∫ r dz`` under the contour of
    length ``L``, the vacuum size ``h`` and the wall size ``w``: 2.3 equilateral triangles per
    ``h^2`` of area, plus the graded layer along the wall, where the size grows from ``w`` with
    slope 1/2 up to ``h`` (``∫ dd / (w + d/2)^2 = 2 (1/w - 1/h)`` per unit length, and the
    ``w/2`` band at size ``w``). Within 5 % of Gmsh on the TESLA cavity (4/1 mm: 22 600
    estimated, 23 353 made; 2/0.5 mm: 71 900, 73 098).

    Parameters
    ----------
    segments_mm : list of Line / EllipseArc
        Metal contour, [r, z] in mm.
    size_mm, wall_size_mm : float
        ``rf.mesh_size_mm`` and ``rf.wall_mesh_size_mm`` (both > 0).

    Returns
    -------
    float
        Estimated triangle count.
    """
    pts = np.vstack([s.sample(65) for s in segments_mm])
    area = abs(trapezoid(pts[:, 0], pts[:, 1]))
    length = sum(s.length() for s in segments_mm)
    h, w = float(size_mm), float(min(wall_size_mm, size_mm))
    return float(2.3 * (area / h**2 + 2.5 * length / w - 2.0 * length / h))


def check_vacuum_mesh(segments_mm: list[Segment], size_mm: float, wall_size_mm: float,
                      limit: float | None = None) -> float:
    """Refuse mesh sizes whose vacuum mesh (:func:`estimate_vacuum_elements`) exceeds ``limit``.

    Parameters
    ----------
    segments_mm : list of Line / EllipseArc
        Metal contour, [r, z] in mm.
    size_mm, wall_size_mm : float
        ``rf.mesh_size_mm`` and ``rf.wall_mesh_size_mm``.
    limit : float, optional
        Largest estimated triangle count (default :data:`MAX_VACUUM_ELEMENTS`).

    Returns
    -------
    float
        The estimate, when it fits.

    Raises
    ------
    InputError
        A size not > 0, or an estimate over ``limit``, naming the key whose term dominates
        (``rf.mesh_size_mm`` for the volume, ``rf.wall_mesh_size_mm`` for the wall layer).
    """
    limit = MAX_VACUUM_ELEMENTS if limit is None else limit
    for key, v in (("rf.mesh_size_mm", size_mm), ("rf.wall_mesh_size_mm", wall_size_mm)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not v > 0:
            raise InputError(key, f"must be a number > 0 mm, got {v!r}")
    estimate = estimate_vacuum_elements(segments_mm, size_mm, wall_size_mm)
    if estimate > limit:
        volume = estimate_vacuum_elements(segments_mm, size_mm, size_mm)
        key = "rf.mesh_size_mm" if volume >= estimate - volume else "rf.wall_mesh_size_mm"
        raise InputError(key, f"{size_mm:g} mm (wall {wall_size_mm:g} mm) would give about "
                              f"{estimate:.2g} triangles in the vacuum mesh, more than the "
                              f"{limit:.3g} allowed (the default 4/1 mm gives about 2.3e+04 on "
                              f"the TESLA cavity); use a larger {key}")
    return estimate


def mesh_vacuum(segments_mm: list[Segment], size_mm: float, wall_size_mm: float) -> CavityMesh:
    """Second-order triangle mesh of the vacuum under the metal contour ``segments_mm``.

    Parameters
    ----------
    segments_mm : list of Line / EllipseArc
        Metal contour, left to right, [r, z] in mm, tangent continuous where it is smooth
        (``CavityGeometry.segments_mm`` or :func:`pillbox_contour`).
    size_mm : float
        Element size far from the wall (``rf.mesh_size_mm``).
    wall_size_mm : float
        Element size on the wall (``rf.wall_mesh_size_mm``); the size grows linearly with the
        distance from the wall up to ``size_mm``.

    Returns
    -------
    CavityMesh
        triangle6 elements (mid-side nodes on the exact curves), boundaries ``axis``, ``wall``,
        ``end_left``, ``end_right`` (no ends for a closed contour), metres.

    Raises
    ------
    InputError
        A size not > 0, or so small the mesh would exceed :data:`MAX_VACUUM_ELEMENTS`
        (:func:`check_vacuum_mesh`).
    SolverError
        Gmsh failed.
    """
    check_vacuum_mesh(segments_mm, size_mm, wall_size_mm)
    closed = is_closed(segments_mm)
    with gmsh_session() as gmsh:
        occ = gmsh.model.occ
        try:
            pts = [segments_mm[0].start] + [s.end for s in segments_mm]
            tags = [occ.addPoint(r, z, 0.0) for r, z in pts]
            wall = [add_contour_curve(occ, s, tags[k], tags[k + 1]) for k, s in enumerate(segments_mm)]
            groups: dict[str, list[int]] = {"wall": wall}
            if closed:
                groups["axis"] = [occ.addLine(tags[-1], tags[0])]
                loop = wall + groups["axis"]
            else:
                z0, z1 = pts[0][1], pts[-1][1]
                a1 = occ.addPoint(0.0, z1, 0.0)
                a0 = occ.addPoint(0.0, z0, 0.0)
                groups["end_right"] = [occ.addLine(tags[-1], a1)]
                groups["axis"] = [occ.addLine(a1, a0)]
                groups["end_left"] = [occ.addLine(a0, tags[0])]
                loop = wall + groups["end_right"] + groups["axis"] + groups["end_left"]
            surface = occ.addPlaneSurface([occ.addCurveLoop(loop)])
            occ.synchronize()
            for i, name in enumerate(VACUUM_BOUNDARIES):
                if name in groups:
                    gmsh.model.addPhysicalGroup(1, groups[name], tag=10 + i, name=name)
            gmsh.model.addPhysicalGroup(2, [surface], tag=1, name="vacuum")
            field = gmsh.model.mesh.field
            dist = field.add("Distance")
            field.setNumbers(dist, "CurvesList", wall)
            field.setNumber(dist, "Sampling", 100)
            thr = field.add("Threshold")
            field.setNumber(thr, "InField", dist)
            field.setNumber(thr, "SizeMin", wall_size_mm)
            field.setNumber(thr, "SizeMax", size_mm)
            field.setNumber(thr, "DistMin", 0.5 * wall_size_mm)
            # size grows with slope about 1/2 away from the wall: a smooth grading
            field.setNumber(thr, "DistMax", 0.5 * wall_size_mm + 2.0 * (size_mm - wall_size_mm))
            field.setAsBackgroundMesh(thr)
            opt = gmsh.option.setNumber
            opt("Mesh.MeshSizeMax", size_mm)
            opt("Mesh.MeshSizeMin", 0.0)
            opt("Mesh.MeshSizeFromPoints", 0)
            opt("Mesh.MeshSizeFromCurvature", 0)
            opt("Mesh.MeshSizeExtendFromBoundary", 0)
            opt("Mesh.Algorithm", 6)  # Frontal-Delaunay
            opt("Mesh.ElementOrder", 2)
            opt("Mesh.SecondOrderLinear", 0)  # mid-side nodes on the exact curves
            opt("Mesh.SecondOrderIncomplete", 0)
            gmsh.model.mesh.generate(2)
            mesh = mesh_from_gmsh(gmsh, groups, size_mm)
        except (InputError, SolverError):
            raise
        except Exception as exc:  # gmsh raises bare Exception with its last error message
            raise SolverError(f"gmsh failed on the vacuum region: {exc}") from exc
    logger.info("rf mesh: %d nodes, %d triangle6 (size %g mm, wall %g mm)",
                mesh.n_nodes, mesh.n_elements, size_mm, wall_size_mm)
    return mesh
