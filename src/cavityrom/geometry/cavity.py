"""The multi-cell cavity: inner (RF) contour, wall, feasibility checks, ``geometry.json``.

The inner contour runs from the left end (z = 0) to the right: left beam pipe, left end
half-cell (iris -> equator), ``2 cells - 2`` mid half-cells mirrored in turn, the right end
half-cell (equator -> iris), right beam pipe. ``cells = 0`` is a plain tube of beam-pipe radius.
The wall is the exact normal offset of that contour by the wall thickness into the metal; optional
stiffening rings are annular plates at the irises between neighbouring cells.

Examples
--------
>>> from cavityrom.config import default_config
>>> geom = build_geometry(default_config().geometry)
>>> round(geom.active_length_mm, 3)
1035.731
>>> {k: round(v, 2) for k, v in geom.wall_angle_deg.items()}
{'mid': 13.28, 'end_left': 16.03, 'end_right': 17.31}
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json, write_json
from ..config import GeometryConfig, StiffeningRingsConfig, build_section
from ..errors import InputError
from .contour import Line, Segment, contour_distance, gauss_legendre
from .halfcell import HalfCell, solve_half_cell

__all__ = ["CavityGeometry", "Ring", "build_geometry", "SCHEMA", "HALF_CELL_SECTIONS"]

SCHEMA = "cavityrom.geometry/1"
_MM = 1e-3
#: half-cell key (``CavityGeometry.half_cells``) -> its config section, named in errors
HALF_CELL_SECTIONS = {"mid": "geometry.mid_cell", "end_left": "geometry.end_cell_left",
                      "end_right": "geometry.end_cell_right"}


@dataclass(frozen=True)
class Ring:
    """Stiffening ring in the r-z plane (mm): plate ``z_center +- thickness/2``, ``r_inner .. r_outer``.

    ``r_inner`` lies inside the wall (half the wall thickness above the iris) so that the plate
    and the wall overlap and fuse into one body.
    """

    z_center_mm: float
    r_inner_mm: float
    r_outer_mm: float
    thickness_mm: float


@dataclass
class CavityGeometry:
    """The cavity wall in the r-z half plane.

    Attributes
    ----------
    active_length_mm : float
        Sum of the half-cell lengths (iris to iris of the end cells).
    total_length_mm : float
        Active length plus both beam pipes; the left end face is z = 0, the right z = total.
    wall_thickness_m : float
    mid_plane_z_m : float
        z of the mid-plane cross-section (``mid`` boundary): equator of the middle cell for an
        odd cell count, middle iris for an even one, half the length for a plain tube.
    wall_angle_deg : dict
        Wall angle from the plane normal to the axis for ``mid``, ``end_left``, ``end_right``
        half-cells (None where the cavity has no such half-cell, e.g. a plain tube).
    config : GeometryConfig
        The configuration this geometry was built from (``save``/``load`` rebuild from it).
    segments_mm : list
        Inner contour segments, left to right, [r, z] in mm, tangent continuous.
    rings : list of Ring
    half_cells : dict
        Solved half-cells by name (``mid``, ``end_left``, ``end_right``).
    """

    active_length_mm: float
    total_length_mm: float
    wall_thickness_m: float
    mid_plane_z_m: float
    wall_angle_deg: dict[str, float | None]
    config: GeometryConfig
    segments_mm: list[Segment] = field(repr=False)
    rings: list[Ring] = field(default_factory=list)
    half_cells: dict[str, HalfCell] = field(default_factory=dict, repr=False)
    mid_segment_index: int = field(default=0, repr=False)

    # ------------------------------------------------------------------ contour queries
    @property
    def wall_thickness_mm(self) -> float:
        return self.wall_thickness_m / _MM

    @property
    def cells(self) -> int:
        return self.config.cells

    def inner_contour(self, n_per_segment: int = 33) -> np.ndarray:
        """Points of the inner (RF) contour, ``(N, 2)`` [r, z] in m, left to right.

        Each segment contributes ``n_per_segment`` points uniform in its parameter; shared end
        points appear once.
        """
        return self._offset_contour(n_per_segment, 0.0)

    def outer_contour(self, n_per_segment: int = 33) -> np.ndarray:
        """The exact offset of the inner contour by the wall thickness (no rings), m."""
        return self._offset_contour(n_per_segment, self.wall_thickness_mm)

    def _offset_contour(self, n_per_segment: int, offset_mm: float) -> np.ndarray:
        """The inner contour offset by ``offset_mm`` into the metal, sampled as :meth:`inner_contour`."""
        u = np.linspace(0.0, 1.0, n_per_segment)
        pts = [seg.offset_point(u, offset_mm) for seg in self.segments_mm]
        return np.vstack([pts[0]] + [q[1:] for q in pts[1:]]) * _MM

    def distance_to_inner(self, points: np.ndarray) -> np.ndarray:
        """Exact distance (m) from ``points`` (K, 2) [r, z] in m to the inner contour."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        return contour_distance(self.segments_mm, points / _MM) * _MM

    def inner_radius_at_mid_mm(self) -> float:
        return float(self.segments_mm[self.mid_segment_index].start[0])

    def contour_mass_kg(self, density_kg_m3: float) -> float:
        """Thin-wall mass ``2 pi rho t ∫ r ds`` along the mid-surface of the wall (Pappus-Guldin).

        The mid-surface is the inner contour offset by t/2; on it ``r_m = r + (t/2) n_r`` and
        ``ds_m = (1 - kappa t/2) ds``. Against the exact volume of the offset wall this misses only
        ``2 pi ∫ kappa n_r t^3/12 ds`` (relative error of order (kappa t)^2/12 where curved),
        so it is an independent check of the meshed mass, not a copy of it. Rings add their
        annular plate volume outside the wall (computed by the same offset geometry).
        """
        t = self.wall_thickness_mm
        integral = sum(seg.integrate_r_ds(offset=t / 2) for seg in self.segments_mm)  # mm^2
        volume_mm3 = 2 * np.pi * t * integral
        if self.rings:
            outer_mm = self.outer_contour(n_per_segment=801) / _MM
            for ring in self.rings:
                volume_mm3 += self._ring_extra_volume_mm3(ring, outer_mm)
        return float(density_kg_m3 * volume_mm3 * _MM**3)

    def _ring_extra_volume_mm3(self, ring: Ring, outer_mm: np.ndarray) -> float:
        """Volume of a ring plate outside the wall: ∫ over the plate of 2 pi r, minus the overlap.

        ``outer_mm`` is a dense sample of the outer wall surface, [r, z] in mm.
        """
        # plate slab z in [z0, z1], r in [r_in, r_out]; the part inside the wall or the vacuum is
        # r below the outer surface r_o(z). Integrate 2 pi r dr over [max(r_o(z), r_in), r_out] dz.
        z0 = ring.z_center_mm - ring.thickness_mm / 2
        z1 = ring.z_center_mm + ring.thickness_mm / 2
        u, w = gauss_legendre(200)
        zq = u * (z1 - z0) + z0
        wq = w * (z1 - z0)
        # near an iris the outer surface is a graph r_o(z)
        near = ((outer_mm[:, 1] >= z0 - 1.0) & (outer_mm[:, 1] <= z1 + 1.0)
                & (outer_mm[:, 0] < self.config.mid_cell.Req))
        pts = outer_mm[near][np.argsort(outer_mm[near, 1])]
        r_o = np.interp(zq, pts[:, 1], pts[:, 0])
        lo = np.clip(np.maximum(r_o, ring.r_inner_mm), None, ring.r_outer_mm)
        return float(np.sum(wq * np.pi * (ring.r_outer_mm**2 - lo**2)))

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "active_length_mm": self.active_length_mm,
            "total_length_mm": self.total_length_mm,
            "wall_thickness_mm": self.wall_thickness_mm,
            "mid_plane_z_mm": self.mid_plane_z_m / _MM,
            "wall_angle_deg": self.wall_angle_deg,
            "config": dataclasses.asdict(self.config),
        }

    def save(self, path: str | Path, **extra: Any) -> Path:
        """Write ``geometry.json`` (docs/design.md keys plus the config that rebuilds it).

        ``extra`` adds keys such as ``mass_kg``, ``nodes``, ``elements`` from the mesh.
        """
        data = self.to_dict()
        data.update(extra)
        return write_json(path, data)

    @classmethod
    def load(cls, path: str | Path) -> "CavityGeometry":
        """Rebuild the geometry from the ``config`` stored in ``geometry.json``."""
        data = read_json(path)
        if not isinstance(data, dict) or data.get("schema") != SCHEMA or not isinstance(
                data.get("config"), dict):
            raise InputError(str(path), f"is not a {SCHEMA} file")
        cfg = build_section(GeometryConfig, data["config"], "geometry")
        return build_geometry(cfg)


# ---------------------------------------------------------------------- assembly


def _placed(hc: HalfCell, z0: float, falling: bool) -> list[Segment]:
    """Half-cell segments moved to start at z0; ``falling`` = mirrored (equator first)."""
    segs = [s.shifted(z0) for s in hc.segments]
    if falling:
        zm = z0 + hc.length_mm / 2
        segs = [s.mirrored(zm) for s in reversed(segs)]
    return segs


def _place_rings(cfg: GeometryConfig, placed: list[HalfCell]) -> list[Ring]:
    """Validate the stiffening rings and place one at every iris between two cells.

    ``placed`` are the half-cells in contour order (left end, mid ..., right end; empty for a
    plain tube); the plate faces must sit on the mid-cell iris ellipse, inside the wall.
    """
    rc: StiffeningRingsConfig = cfg.stiffening_rings
    if not rc.enabled:
        return []
    p = "geometry.stiffening_rings"
    if cfg.cells < 2:
        raise InputError(f"{p}.enabled", f"rings sit between neighbouring cells: need cells >= 2, got {cfg.cells}")
    m = cfg.mid_cell
    t = cfg.wall_thickness_mm
    if not m.Ri + t < rc.outer_radius_mm < m.Req:
        raise InputError(
            f"{p}.outer_radius_mm",
            f"must lie between the outer wall at the iris (Ri + t = {m.Ri + t:g} mm) "
            f"and the equator Req = {m.Req:g} mm, got {rc.outer_radius_mm}",
        )
    if not rc.thickness_mm < m.L:
        raise InputError(f"{p}.thickness_mm", f"must be < the half-cell length L = {m.L:g} mm, got {rc.thickness_mm}")
    # inner surface at the faces of the plate, z = +-h/2 from the iris (iris ellipse)
    half = rc.thickness_mm / 2
    if half >= m.a:
        raise InputError(
            f"{p}.thickness_mm",
            f"must be < 2a = {2 * m.a:g} mm (the plate must sit on the iris), got {rc.thickness_mm}",
        )
    r_face = m.Ri + m.b * (1 - np.sqrt(1 - (half / m.a) ** 2))
    if r_face >= m.Ri + t:
        raise InputError(
            f"{p}.thickness_mm",
            f"a plate {rc.thickness_mm:g} mm thick reaches below the wall at its faces "
            f"(inner surface r = {r_face:.3f} mm >= Ri + t = {m.Ri + t:g} mm); use a thinner plate",
        )
    r_in = 0.5 * (r_face + m.Ri + t)  # inside the wall over the whole plate: the two fuse
    rings = []
    z = cfg.beam_pipe_length_mm[0]
    for k, hc in enumerate(placed[:-1]):
        z += hc.length_mm
        if k % 2 == 1:  # a falling half-cell ends at an iris between two cells
            rings.append(Ring(z, r_in, rc.outer_radius_mm, rc.thickness_mm))
    return rings


def build_geometry(cfg: GeometryConfig) -> CavityGeometry:
    """Build and validate the cavity geometry from its configuration.

    Parameters
    ----------
    cfg : GeometryConfig

    Returns
    -------
    CavityGeometry

    Raises
    ------
    InputError
        Any infeasible shape, naming the parameter: non-positive sizes, Req <= Ri, overlapping
        ellipses (no tangent wall), half-cells that do not join (Req or Ri mismatch, beam-pipe
        radius != end-cell iris radius), a wall thickness at or above the smallest radius of
        curvature of a part of the contour that is concave on the metal side (a^2/b at an iris
        bottom), or any other self-intersection of the offset wall; bad ring sizes.
    """
    if isinstance(cfg.cells, bool) or not isinstance(cfg.cells, (int, np.integer)):
        raise InputError("geometry.cells", f"must be an integer >= 0, got {cfg.cells!r}")
    cfg.validate("geometry")
    t = cfg.wall_thickness_mm
    rp = cfg.beam_pipe_radius_mm
    lp_left, lp_right = cfg.beam_pipe_length_mm
    segments: list[Segment] = []
    half_cells: dict[str, HalfCell] = {}
    angles: dict[str, float | None] = {"mid": None, "end_left": None, "end_right": None}
    kinds: list[HalfCell] = []  # half-cells in contour order
    if cfg.cells == 0:
        total = lp_left + lp_right
        z_mid = total / 2
        segments = [Line((rp, 0.0), (rp, z_mid)), Line((rp, z_mid), (rp, total))]
        mid_index = 1
        active = 0.0
    else:
        left = solve_half_cell(cfg.end_cell_left, HALF_CELL_SECTIONS["end_left"])
        right = solve_half_cell(cfg.end_cell_right, HALF_CELL_SECTIONS["end_right"])
        half_cells.update(end_left=left, end_right=right)
        angles["end_left"] = left.wall_angle_deg
        angles["end_right"] = right.wall_angle_deg
        mids: list[HalfCell] = []
        if cfg.cells >= 2:
            mid = solve_half_cell(cfg.mid_cell, HALF_CELL_SECTIONS["mid"])
            half_cells["mid"] = mid
            angles["mid"] = mid.wall_angle_deg
            mids = [mid] * (2 * cfg.cells - 2)
        _check_joints(cfg)
        kinds = [left, *mids, right]
        z = lp_left
        if lp_left > 0:
            segments.append(Line((rp, 0.0), (rp, lp_left)))
        mid_index = -1
        for k, hc in enumerate(kinds):
            segments.extend(_placed(hc, z, falling=bool(k % 2)))
            z += hc.length_mm
            if k == cfg.cells - 1:
                z_mid = z
                mid_index = len(segments)
        active = z - lp_left
        if lp_right > 0:
            segments.append(Line((rp, z), (rp, z + lp_right)))
        total = z + lp_right
    rings = _place_rings(cfg, kinds)
    geom = CavityGeometry(
        active_length_mm=float(active),
        total_length_mm=float(total),
        wall_thickness_m=t * _MM,
        mid_plane_z_m=float(z_mid) * _MM,
        wall_angle_deg=angles,
        config=cfg,
        segments_mm=segments,
        rings=rings,
        half_cells=half_cells,
        mid_segment_index=mid_index,
    )
    _check_offset(geom)
    return geom


def _check_joints(cfg: GeometryConfig) -> None:
    """Neighbouring half-cells must meet: same Req at equators, same Ri at irises."""
    left, right, mid = cfg.end_cell_left, cfg.end_cell_right, cfg.mid_cell
    rp = cfg.beam_pipe_radius_mm
    for name, hc in (("end_cell_left", left), ("end_cell_right", right)):
        if abs(hc.Ri - rp) > 1e-9 * rp:
            raise InputError(
                "geometry.beam_pipe_radius_mm",
                f"must equal the iris radius of the end half-cells (geometry.{name}.Ri = {hc.Ri:g} mm) "
                f"so that the beam pipe joins the cell, got {rp:g}",
            )
    if cfg.cells == 1:
        if abs(left.Req - right.Req) > 1e-9 * left.Req:
            raise InputError(
                "geometry.end_cell_right.Req",
                f"must equal geometry.end_cell_left.Req = {left.Req:g} mm (one cell: the two end "
                f"half-cells meet at the equator), got {right.Req:g}",
            )
        return
    for name, hc in (("end_cell_left", left), ("end_cell_right", right)):
        if abs(hc.Req - mid.Req) > 1e-9 * mid.Req:
            raise InputError(
                f"geometry.{name}.Req",
                f"must equal geometry.mid_cell.Req = {mid.Req:g} mm (the half-cells meet at the "
                f"equator), got {hc.Req:g}",
            )


def _check_offset(geom: CavityGeometry) -> None:
    """The wall (inner contour offset by t) must not self-intersect.

    Locally: t below the smallest radius of curvature of every arc that is concave on the metal
    side (a^2/b at an iris bottom). Globally: every point of the offset curve lies at distance
    t from the whole inner contour (a fold or an overlap with another part of the wall brings
    some offset point closer than t to the contour).
    """
    t = geom.wall_thickness_mm
    radii = {key: min(s.min_concave_radius() for s in hc.segments) for key, hc in geom.half_cells.items()}
    if radii:
        key = min(radii, key=lambda name: radii[name])
        rho, p = radii[key], geom.half_cells[key].params
        if t >= rho:
            raise InputError(
                "geometry.wall_thickness_mm",
                f"must be < {rho:.4g} mm, the smallest concave radius of curvature of the iris of "
                f"{HALF_CELL_SECTIONS[key]} (a^2/b = {p.a**2 / p.b:.4g} mm at the iris bottom): a thicker wall "
                f"self-intersects; got {t:g}",
            )
    outer = geom.outer_contour(n_per_segment=65) / _MM
    d = contour_distance(geom.segments_mm, outer)
    if np.min(d) < t * (1 - 1e-6):
        k = int(np.argmin(d))
        raise InputError(
            "geometry.wall_thickness_mm",
            f"the wall offset by {t:g} mm self-intersects near (r, z) = ({outer[k, 0]:.1f}, "
            f"{outer[k, 1]:.1f}) mm (it comes within {d[k]:.3f} mm of the inner contour); "
            "use a thinner wall",
        )
