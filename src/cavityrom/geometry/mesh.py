"""Gmsh OCC model and second-order mesh of the cavity wall in the r-z half plane.

Gmsh coordinates: x = r, y = z, in mm while meshing; the :class:`CavityMesh` holds metres.
The inner contour is built from exact OCC ellipse/circle arcs and lines; the outer contour is
the exact normal offset of each segment (lines offset as lines, arcs as splines through
offset points with the exact offset tangents). Rings are fused to the wall; a radial line in the
mid-plane is fragmented into the wall so that ``mid`` is an interior mesh line.

Boundary curves are classified geometrically after the OCC booleans (end faces by z, ``mid`` by
z and being shared by two surfaces, ``inner`` by zero distance to the inner contour, the rest
``outer``), and the names are kept by reading elements straight from the Gmsh API -- skfem's
meshio reader drops the physical curve groups of second-order meshes (scikit-fem #1179, #1203).

Examples
--------
>>> from cavityrom.config import default_config
>>> cfg = default_config().geometry
>>> import dataclasses
>>> from cavityrom.geometry import build_geometry
>>> tube = build_geometry(dataclasses.replace(cfg, cells=0))
>>> mesh = mesh_geometry(tube, size_mm=2.0)
>>> sorted(mesh.boundaries)
['end_left', 'end_right', 'inner', 'mid', 'outer']
>>> skmesh, facets = mesh.to_skfem()
>>> type(skmesh).__name__, len(facets["mid"]) > 0
('MeshTri2', True)
"""

from __future__ import annotations

import contextlib
import logging
import numbers
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import atomic_path
from .._progress import timed
from ..errors import InputError, SolverError
from .cavity import CavityGeometry
from .contour import EllipseArc, Line

logger = logging.getLogger(__name__)

if TYPE_CHECKING:  # pragma: no cover
    import meshio
    import skfem

__all__ = ["CavityMesh", "mesh_geometry", "outer_offset_error", "BOUNDARY_NAMES", "gmsh_session",
           "triangle6_shape_functions", "add_contour_curve", "mesh_from_gmsh", "MAX_MESH_BYTES"]

#: Named boundary lines of every cavity mesh (physical curve groups in the .msh file).
BOUNDARY_NAMES = ("end_left", "end_right", "mid", "inner", "outer")
_MM = 1e-3
_TRIANGLE6 = 9  # gmsh element type codes
_LINE3 = 8


def triangle6_shape_functions(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadratic triangle shape functions in gmsh/meshio node order, and their derivatives.

    ``x``, ``y``: reference coordinates (same shape); returns ``N``, ``dN/dx``, ``dN/dy``, each
    ``(6, *x.shape)``: 3 corners (0,0), (1,0), (0,1), then the mid-side nodes of edges 0-1, 1-2, 2-0.
    """
    l1 = 1 - x - y
    N = np.array([l1 * (2 * l1 - 1), x * (2 * x - 1), y * (2 * y - 1), 4 * l1 * x, 4 * x * y, 4 * y * l1])
    dNx = np.array([-(4 * l1 - 1), 4 * x - 1, 0 * x, 4 * (l1 - x), 4 * y, -4 * y])
    dNy = np.array([-(4 * l1 - 1), 0 * x, 4 * y - 1, -4 * x, 4 * x, 4 * (l1 - y)])
    return N, dNx, dNy


def _triangle_nodes_only(
    nodes: np.ndarray, triangles: np.ndarray, boundaries: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Drop the nodes no triangle uses (gmsh keeps geometry points) and renumber the rest."""
    used = np.unique(triangles)
    new = np.full(nodes.shape[0], -1, dtype=np.int64)
    new[used] = np.arange(used.size)
    return (np.ascontiguousarray(nodes[used]), new[triangles],
            {k: new[v] for k, v in boundaries.items()})


@contextlib.contextmanager
def gmsh_session() -> Iterator[object]:
    """Initialise gmsh if needed (quiet), start a fresh model, finalise afterwards if we started it."""
    import gmsh

    started = not gmsh.isInitialized()
    if started:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("cavityrom")
    try:
        yield gmsh
    finally:
        try:
            gmsh.model.remove()
        finally:
            if started:
                gmsh.finalize()


@dataclass
class CavityMesh:
    """Second-order triangle mesh of the wall, [r, z] in metres.

    Attributes
    ----------
    nodes : (N, 2) array
        Node coordinates [r, z] in m, corner and mid-side nodes.
    triangles : (M, 6) int array
        triangle6 connectivity (gmsh/meshio order: 3 corners counter-clockwise, then the mid-side
        nodes of edges 0-1, 1-2, 2-0).
    boundaries : dict
        name -> (K, 3) line3 connectivity (2 end nodes, then the mid node); names
        ``end_left``, ``end_right``, ``mid``, ``inner``, ``outer``.
    size_mm : float
        Target element size the mesh was made with.
    """

    nodes: np.ndarray
    triangles: np.ndarray
    boundaries: dict[str, np.ndarray] = field(default_factory=dict)
    size_mm: float = float("nan")

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_elements(self) -> int:
        return int(self.triangles.shape[0])

    # ------------------------------------------------------------------ scikit-fem
    def to_skfem(self) -> tuple["skfem.MeshTri2", dict[str, np.ndarray]]:
        """The mesh as ``skfem.MeshTri2`` (p[0] = r, p[1] = z, m) and facet indices per name.

        Returns
        -------
        mesh : skfem.MeshTri2
            With the named boundaries attached as well (``mesh.boundaries[name]``).
        facets : dict
            name -> sorted array of facet indices of ``mesh`` (``mid`` is an interior line).
        """
        from skfem import MeshTri2

        mesh = MeshTri2(np.ascontiguousarray(self.nodes.T), np.ascontiguousarray(self.triangles.T))
        # MeshTri2 renumbers the corner nodes to 0..nvertices-1 in sorted order of their old index
        corners = np.unique(self.triangles[:, :3])
        vertex_of = np.full(self.n_nodes, -1, dtype=np.int64)
        vertex_of[corners] = np.arange(corners.size)
        nv = corners.size
        f = np.sort(mesh.facets, axis=0).astype(np.int64)
        keys = f[0] * nv + f[1]
        order = np.argsort(keys)
        facets = {}
        for name, lines in self.boundaries.items():
            a = vertex_of[lines[:, 0]]
            b = vertex_of[lines[:, 1]]
            if np.any(a < 0) or np.any(b < 0):
                raise SolverError(f"boundary {name!r} has nodes that are not triangle corners")
            k = np.minimum(a, b) * nv + np.maximum(a, b)
            pos = np.searchsorted(keys, k, sorter=order)
            pos = np.clip(pos, 0, keys.size - 1)
            idx = order[pos]
            if np.any(keys[idx] != k):
                raise SolverError(f"boundary {name!r} has lines that are not mesh facets")
            facets[name] = np.sort(idx).astype(np.int32)
        mesh = mesh.with_boundaries(facets)
        return mesh, facets

    # ------------------------------------------------------------------ integrals
    def mass_kg(self, density_kg_m3: float) -> float:
        """Mass of the body of revolution, ``2 pi rho ∫ r dA``, exact for the curved P2 elements."""
        from skfem.quadrature import get_quadrature
        from skfem.refdom import RefTri

        X, W = get_quadrature(RefTri, 6)  # degree 6 > 4 = degree of r det(J): exact
        N, dNx, dNy = triangle6_shape_functions(*X)
        P = self.nodes[self.triangles]  # (M, 6, 2)
        r = np.einsum("mk,kq->mq", P[:, :, 0], N)
        J11 = np.einsum("mk,kq->mq", P[:, :, 0], dNx)
        J12 = np.einsum("mk,kq->mq", P[:, :, 0], dNy)
        J21 = np.einsum("mk,kq->mq", P[:, :, 1], dNx)
        J22 = np.einsum("mk,kq->mq", P[:, :, 1], dNy)
        det = np.abs(J11 * J22 - J12 * J21)
        return float(2 * np.pi * density_kg_m3 * np.sum(r * det * W))

    def boundary_nodes(self, name: str) -> np.ndarray:
        """Indices of all nodes (corners and mid-side) on a named boundary."""
        return np.unique(self.boundaries[name])

    # ------------------------------------------------------------------ files
    def to_meshio(self) -> "meshio.Mesh":
        """meshio.Mesh with the triangles and one line3 block per boundary, physical names kept."""
        import meshio

        pts = np.column_stack([self.nodes, np.zeros(self.n_nodes)])
        cells = [("triangle6", self.triangles)]
        phys = [np.full(self.n_elements, 1, dtype=np.int32)]
        field_data = {"wall": np.array([1, 2])}
        for i, name in enumerate(BOUNDARY_NAMES):
            if name not in self.boundaries:
                continue
            lines = self.boundaries[name]
            cells.append(("line3", lines))
            phys.append(np.full(lines.shape[0], 10 + i, dtype=np.int32))
            field_data[name] = np.array([10 + i, 1])
        return meshio.Mesh(
            pts, cells,
            cell_data={"gmsh:physical": phys, "gmsh:geometrical": [p.copy() for p in phys]},
            field_data=field_data,
        )

    def save(self, msh_path: str | Path, vtu_path: str | Path | None = None) -> Path:
        """Write the mesh as Gmsh ``.msh`` (format 2.2, physical names kept), optionally ``.vtu``."""
        import meshio

        m = self.to_meshio()
        with atomic_path(msh_path) as tmp:
            meshio.write(tmp, m, file_format="gmsh22", binary=False)
        if vtu_path is not None:
            v = meshio.Mesh(
                m.points, m.cells,
                cell_data={"physical": m.cell_data["gmsh:physical"]},
            )
            with atomic_path(vtu_path) as tmp:
                meshio.write(tmp, v, file_format="vtu")
        return Path(msh_path)

    @classmethod
    def load(cls, msh_path: str | Path) -> "CavityMesh":
        """Read a ``.msh`` written by :meth:`save` (or by gmsh with the same physical names).

        The file must be a Gmsh mesh (at most :data:`MAX_MESH_BYTES`) of second-order triangles
        with the five named boundaries; coordinates must be finite with r > 0 (the wall of a body
        of revolution), every triangle must have a positive area (clockwise ones are turned).

        Raises
        ------
        InputError
            Naming the file and what is wrong with it (meshio's own errors and exits included).
        """
        path = Path(msh_path)
        where = str(path)
        if not path.exists():
            raise InputError(where, "no such file")
        if not path.is_file():
            raise InputError(where, "is not a file")
        if path.stat().st_size > MAX_MESH_BYTES:
            raise InputError(where, f"is {path.stat().st_size / 1e6:.3g} MB, larger than any mesh "
                                    f"cavityrom writes (at most {MAX_MESH_BYTES / 1e6:g} MB)")
        m = _read_gmsh(path)
        names = {int(v[0]): k for k, v in m.field_data.items() if len(v) >= 2 and int(v[1]) == 1}
        tri = [c.data for c in m.cells if c.type == "triangle6"]
        if not tri:
            raise InputError(where, "holds no second-order triangles (triangle6)")
        triangles = np.vstack(tri).astype(np.int64)
        points = np.asarray(m.points, dtype=float)
        if points.ndim != 2 or points.shape[1] < 2:
            raise InputError(where, "has no 2-D node coordinates")
        if triangles.size and (triangles.min() < 0 or triangles.max() >= points.shape[0]):
            raise InputError(where, "has triangles that refer to nodes it does not hold")
        boundaries: dict[str, list[np.ndarray]] = {}
        phys = m.cell_data.get("gmsh:physical")
        if phys is None:
            raise InputError(where, "has no physical groups (boundary names)")
        for block, tags in zip(m.cells, phys):
            if block.type != "line3":
                continue
            for tag in np.unique(tags):
                if int(tag) in names:
                    boundaries.setdefault(names[int(tag)], []).append(block.data[tags == tag])
        missing = [name for name in BOUNDARY_NAMES if name not in boundaries]
        if missing:
            raise InputError(where, f"lacks the named boundaries {', '.join(missing)} (a mesh.msh "
                                    "from `cavityrom geometry` has end_left, end_right, mid, inner, "
                                    "outer)")
        lines = {k: np.vstack(v).astype(np.int64) for k, v in boundaries.items()}
        if any(v.min() < 0 or v.max() >= points.shape[0] for v in lines.values()):
            raise InputError(where, "has boundary lines that refer to nodes it does not hold")
        nodes, triangles, lines = _triangle_nodes_only(points[:, :2], triangles, lines)
        if any(np.any(v < 0) for v in lines.values()):
            raise InputError(where, "has boundary lines whose nodes belong to no triangle")
        _check_elements(nodes, triangles, where)
        return cls(nodes=nodes, triangles=triangles, boundaries=lines)


#: Largest mesh file read (bytes); the default cavity's mesh.msh is about 2 MB.
MAX_MESH_BYTES = 500_000_000


def _read_gmsh(path: Path) -> "meshio.Mesh":
    """meshio's Gmsh reader, with its printed messages and ``sys.exit`` turned into InputError."""
    import io

    import meshio

    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            return meshio.read(path, file_format="gmsh")
    except (Exception, SystemExit) as exc:  # meshio raises many types, or exits, on corrupt files
        if isinstance(exc, UnicodeDecodeError):
            reason = "it is not a text or binary Gmsh file (undecodable bytes)"
        elif isinstance(exc, SystemExit):  # meshio printed its reason, then exited
            reason = " ".join(sink.getvalue().split())[:160] or "not a Gmsh file"
        else:
            text = " ".join((str(exc) or sink.getvalue() or type(exc).__name__).split())
            reason = text[:160]
        raise InputError(str(path), f"cannot be read as a Gmsh mesh: {reason}") from None


def _check_elements(nodes: np.ndarray, triangles: np.ndarray, where: str) -> None:
    """Finite coordinates with r > 0, no collapsed triangle; turn clockwise ones (in place)."""
    if not np.all(np.isfinite(nodes)):
        k = int(np.argwhere(~np.isfinite(nodes))[0, 0])
        raise InputError(where, f"node {k} has a coordinate that is not a finite number")
    if np.any(nodes[:, 0] <= 0):
        k = int(np.argmin(nodes[:, 0]))
        raise InputError(where, f"node {k} lies at r = {nodes[k, 0]:g} m: the wall of a body of "
                                "revolution must lie at r > 0 (x = r, y = z)")
    p = nodes[triangles[:, :3]]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1])
    edge = np.max(np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2), axis=1)
    collapsed = np.abs(area2) <= 1e-8 * edge**2
    if np.any(collapsed):
        k = int(np.argmax(collapsed))
        raise InputError(where, f"triangle {k} has zero area ({int(collapsed.sum())} collapsed "
                                "elements): the mesh is degenerate")
    flip = area2 < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1, 5, 4, 3]]


# ---------------------------------------------------------------------------- gmsh model


def _arc_points_per_offset(seg: EllipseArc, spacing_mm: float) -> int:
    return int(max(9, np.ceil(seg.length() / spacing_mm) + 1))


def add_contour_curve(occ, seg: Line | EllipseArc, start: int, end: int) -> int:
    """Exact OCC curve of one contour segment (mm, x = r, y = z) between two point tags.

    Lines stay lines; arcs become OCC circle or ellipse arcs. ``addEllipseArc`` takes only the
    direction of the major axis from its third point and rebuilds the radii from the end points
    (it refuses arcs of pi or more), so every arc must be one quarter or less of its ellipse --
    as the half-cell arcs are (iris bottom -> tangent point -> equator top).
    """
    if isinstance(seg, Line):
        return occ.addLine(start, end)
    c = occ.addPoint(seg.center[0], seg.center[1], 0.0)
    if abs(seg.semi_r - seg.semi_z) <= 1e-12 * seg.semi_r:
        return occ.addCircleArc(start, c, end)
    if seg.semi_r > seg.semi_z:
        major = occ.addPoint(seg.center[0] + seg.semi_r, seg.center[1], 0.0)
    else:
        major = occ.addPoint(seg.center[0], seg.center[1] + seg.semi_z, 0.0)
    return occ.addEllipseArc(start, c, major, end)


def _build_occ(gmsh, geom: CavityGeometry, size_mm: float) -> None:
    """OCC surfaces of the wall (mm, x = r, y = z), rings fused, mid line fragmented in."""
    occ = gmsh.model.occ
    t = geom.wall_thickness_mm
    segs = geom.segments_mm
    # junction points, inner and outer (offset along the common normal: exact at joints)
    inner_pts = [segs[0].start] + [s.end for s in segs]
    outer_pts = [tuple(segs[0].offset_point(np.array([0.0]), t)[0])] + [
        tuple(s.offset_point(np.array([1.0]), t)[0]) for s in segs
    ]
    ip = [occ.addPoint(r, z, 0.0) for r, z in inner_pts]
    op = [occ.addPoint(r, z, 0.0) for r, z in outer_pts]
    inner_curves, outer_curves = [], []
    spacing = min(0.5, size_mm / 2)
    for k, s in enumerate(segs):
        inner_curves.append(add_contour_curve(occ, s, ip[k], ip[k + 1]))
        if isinstance(s, Line):
            outer_curves.append(occ.addLine(op[k], op[k + 1]))
            continue
        n = _arc_points_per_offset(s, spacing)
        u = np.linspace(0.0, 1.0, n)
        q = s.offset_point(u, t)
        # tangent of the offset curve: (1 - kappa t) times the curve tangent, per unit u
        tan = s.derivative(u) * (1.0 - s.curvature(u) * t)[:, None]
        tags = [op[k]] + [occ.addPoint(r, z, 0.0) for r, z in q[1:-1]] + [op[k + 1]]
        tangents = np.column_stack([tan, np.zeros(n)]).ravel().tolist()
        outer_curves.append(occ.addSpline(tags, tangents=tangents))
    end_left = occ.addLine(op[0], ip[0])
    end_right = occ.addLine(ip[-1], op[-1])
    loop = occ.addCurveLoop(inner_curves + [end_right] + outer_curves[::-1] + [end_left])
    wall = occ.addPlaneSurface([loop])
    bodies = [(2, wall)]
    if geom.rings:
        tools = [
            (2, occ.addRectangle(g.r_inner_mm, g.z_center_mm - g.thickness_mm / 2, 0.0,
                                 g.r_outer_mm - g.r_inner_mm, g.thickness_mm))
            for g in geom.rings
        ]
        bodies, _ = occ.fuse(bodies, tools)
    # radial line across the wall (and a ring there) in the mid-plane
    z_mid = geom.mid_plane_z_m / _MM
    r_in = geom.inner_radius_at_mid_mm()
    r_out = r_in + t
    for g in geom.rings:
        if abs(g.z_center_mm - z_mid) < 1e-9 * z_mid:
            r_out = max(r_out, g.r_outer_mm)
    a = occ.addPoint(r_in, z_mid, 0.0)
    b = occ.addPoint(r_out, z_mid, 0.0)
    mid_line = occ.addLine(a, b)
    occ.fragment(bodies, [(1, mid_line)])
    occ.removeAllDuplicates()
    occ.synchronize()


def _classify_curves(gmsh, geom: CavityGeometry) -> dict[str, list[int]]:
    """Sort the boundary curves of the OCC model into the five named boundaries."""
    z_mid = geom.mid_plane_z_m / _MM
    z_end = geom.total_length_mm
    tol = 1e-6 * max(z_end, 1.0)
    groups: dict[str, list[int]] = {n: [] for n in BOUNDARY_NAMES}
    dangling = []
    walls: list[tuple[int, np.ndarray]] = []  # single-surface curves: inner or outer
    for _, tag in gmsh.model.getEntities(1):
        up, _ = gmsh.model.getAdjacencies(1, tag)
        if len(up) == 0:
            dangling.append(tag)
            continue
        lo, hi = gmsh.model.getParametrizationBounds(1, tag)
        u = np.linspace(lo[0], hi[0], 7)
        rz = np.asarray(gmsh.model.getValue(1, tag, u)).reshape(-1, 3)[:, :2]
        if np.all(np.abs(rz[:, 1] - z_mid) < tol) and len(up) == 2:
            groups["mid"].append(tag)
        elif np.all(np.abs(rz[:, 1]) < tol):
            groups["end_left"].append(tag)
        elif np.all(np.abs(rz[:, 1] - z_end) < tol):
            groups["end_right"].append(tag)
        elif len(up) != 1:
            continue  # interior curve between a ring and the wall: no boundary
        else:
            walls.append((tag, rz))
    if walls:
        d = geom.distance_to_inner(np.vstack([rz for _, rz in walls]) * _MM) / _MM
        d = d.reshape(len(walls), -1).max(axis=1)
        for (tag, _), dist in zip(walls, d):
            groups["inner" if dist < 1e-5 * geom.wall_thickness_mm else "outer"].append(tag)
    if dangling:
        gmsh.model.occ.remove([(1, c) for c in dangling], recursive=True)
        gmsh.model.occ.synchronize()
    for name, tags in groups.items():
        if not tags:
            raise SolverError(f"gmsh model has no curve for boundary {name!r}")
    return groups


def mesh_from_gmsh(gmsh, groups: dict[str, list[int]], size_mm: float) -> CavityMesh:
    """The current gmsh second-order mesh as a :class:`CavityMesh`: ``groups`` maps each
    boundary name to its curve tags; corners counter-clockwise, unused nodes dropped."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    coords = coords.reshape(-1, 3)[:, :2] * _MM
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    _, tri_nodes = gmsh.model.mesh.getElementsByType(_TRIANGLE6)
    tri = index[tri_nodes.astype(np.int64)].reshape(-1, 6)
    boundaries = {}
    for name, curves in groups.items():
        blocks = []
        for c in curves:
            etypes, _, enodes = gmsh.model.mesh.getElements(1, c)
            for et, en in zip(etypes, enodes):
                if et != _LINE3:
                    raise SolverError(f"unexpected element type {et} on curve {c}")
                blocks.append(index[np.asarray(en, dtype=np.int64)].reshape(-1, 3))
        boundaries[name] = np.vstack(blocks)
    nodes, tri, boundaries = _triangle_nodes_only(coords, tri, boundaries)
    # counter-clockwise corners (flip: 0,2,1 with mid nodes of 0-2, 2-1, 1-0)
    p = nodes[tri[:, :3]]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    flip = area2 < 0
    tri[flip] = tri[flip][:, [0, 2, 1, 5, 4, 3]]
    return CavityMesh(nodes=nodes, triangles=tri, boundaries=boundaries, size_mm=float(size_mm))


def mesh_geometry(geom: CavityGeometry, size_mm: float) -> CavityMesh:
    """Mesh the wall with Gmsh (OCC kernel): second-order triangles of target size ``size_mm``.

    Parameters
    ----------
    geom : CavityGeometry
    size_mm : float
        Target element size in mm (config ``mesh.size_mm``); the default 1.4 mm gives two
        quadratic elements through the 2.8 mm wall.

    Returns
    -------
    CavityMesh
        Nodes [r, z] in m (mid-side nodes on the exact curves), triangle6 elements, and the
        named line3 boundaries ``end_left``, ``end_right``, ``mid`` (interior), ``inner``,
        ``outer``.

    Raises
    ------
    InputError
        ``mesh.size_mm`` not > 0 or so small that the mesh would exceed ~5 million elements.
    SolverError
        Gmsh failed.
    """
    if (isinstance(size_mm, bool) or not isinstance(size_mm, numbers.Real)
            or not (np.isfinite(size_mm) and size_mm > 0)):
        raise InputError("mesh.size_mm", f"must be a finite number > 0 mm, got {size_mm!r}")
    t = geom.wall_thickness_mm
    area_mm2 = sum(s.length() for s in geom.segments_mm) * t + sum(
        (g.r_outer_mm - g.r_inner_mm) * g.thickness_mm for g in geom.rings)
    estimate = 2.3 * area_mm2 / size_mm**2  # equilateral triangles of side h: 4/sqrt(3) per h^2
    if estimate > 5e6:
        raise InputError(
            "mesh.size_mm",
            f"{size_mm:g} mm would give about {estimate:.2g} elements (limit 5e6); use a larger size",
        )
    if size_mm > t / 2:
        logger.info(f"mesh: size {size_mm:g} mm gives fewer than 2 elements through the {t:g} mm wall")
    with gmsh_session() as gmsh:
        try:
            with timed(logger, f"gmsh: OCC wall model ({len(geom.segments_mm)} contour segments, "
                      f"{len(geom.rings)} rings)"):
                _build_occ(gmsh, geom, size_mm)
                groups = _classify_curves(gmsh, geom)
                for i, name in enumerate(BOUNDARY_NAMES):
                    gmsh.model.addPhysicalGroup(1, groups[name], tag=10 + i, name=name)
                surfaces = [tag for _, tag in gmsh.model.getEntities(2)]
                gmsh.model.addPhysicalGroup(2, surfaces, tag=1, name="wall")
            opt = gmsh.option.setNumber
            opt("Mesh.MeshSizeMax", size_mm)
            opt("Mesh.MeshSizeMin", 0.0)
            opt("Mesh.MeshSizeFromPoints", 0)
            opt("Mesh.MeshSizeFromCurvature", 0)
            opt("Mesh.MeshSizeExtendFromBoundary", 1)
            opt("Mesh.Algorithm", 6)  # Frontal-Delaunay
            opt("Mesh.ElementOrder", 2)
            opt("Mesh.SecondOrderLinear", 0)  # mid-side nodes on the exact curves
            opt("Mesh.SecondOrderIncomplete", 0)
            with timed(logger, f"gmsh: meshing, size {size_mm:g} mm, second order"):
                gmsh.model.mesh.generate(2)
            mesh = mesh_from_gmsh(gmsh, groups, size_mm)
        except (InputError, SolverError):
            raise
        except Exception as exc:  # gmsh raises bare Exception with its last error message
            raise SolverError(f"gmsh failed: {exc}") from exc
    logger.info(f"mesh: {mesh.n_nodes} nodes, {mesh.n_elements} triangle6 elements")
    return mesh


def outer_offset_error(geom: CavityGeometry, mesh: CavityMesh) -> float:
    """Largest ``|d - t| / t`` over the nodes of the ``outer`` boundary on the wall surface.

    ``d`` is the exact distance of a node (corner or mid-side) to the inner contour and ``t`` the
    wall thickness; nodes on the faces of stiffening rings (the plate slabs) are left out.
    """
    nodes = mesh.nodes[mesh.boundary_nodes("outer")]
    keep = np.ones(nodes.shape[0], dtype=bool)
    for g in geom.rings:
        keep &= np.abs(nodes[:, 1] / _MM - g.z_center_mm) > g.thickness_mm / 2 * (1 + 1e-9)
    d = geom.distance_to_inner(nodes[keep])
    return float(np.max(np.abs(d / geom.wall_thickness_m - 1.0)))
