"""One half-cell of an elliptical cavity: iris ellipse, equator ellipse and their tangent wall.

Local frame of a half-cell, in mm: z = 0 in the iris plane, z = L in the equator plane. The iris
ellipse has centre (r, z) = (Ri + b, 0) and semi-axes a (along z) and b (along r), so its bottom
point is the iris (Ri, 0); the equator ellipse has centre (Req - B, L) and semi-axes A (z) and B (r),
so its top is the equator (Req, L). This is the TESLA parametrisation (Aune et al., Phys. Rev. ST
Accel. Beams 3, 092001 (2000); the same as Dark-Elektron/cavsim2d).

The straight wall is the common *internal* tangent of the two ellipses: the iris ellipse (metal
inside) lies on its left, the equator ellipse (vacuum inside) on its right. For a wall of
direction ``d = (sin alpha, cos alpha)`` in the (z, r) plane -- alpha is the wall angle measured
from the plane normal to the axis, positive when the wall leans towards the equator -- the right
normal is ``n = (cos alpha, -sin alpha)`` and the tangency condition is one equation in alpha,

    f(alpha) = n . (c_eq - c_iris) - sqrt(a^2 n_z^2 + b^2 n_r^2) - sqrt(A^2 n_z^2 + B^2 n_r^2) = 0,

the gap between the two ellipses measured along n minus their support widths. f > 0 on one arc of
directions (the lines that separate the ellipses); its two ends are the two internal tangents. The
wall we want is the upper end of that arc, where f falls through zero; it is bracketed on a grid
and solved with Brent's method, so the solver cannot land on the other tangent. If f <= 0 for all
alpha the ellipses overlap and no straight wall exists.

Examples
--------
>>> from cavityrom.config import default_config
>>> hc = solve_half_cell(default_config().geometry.mid_cell, "geometry.mid_cell")
>>> round(hc.wall_angle_deg, 2)
13.28
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..config import HalfCellConfig
from ..errors import InputError
from .contour import EllipseArc, Line, Segment

__all__ = ["HalfCell", "solve_half_cell"]


@dataclass(frozen=True)
class HalfCell:
    """Solved half-cell in its local frame (mm): iris at z = 0, equator at z = L.

    Attributes
    ----------
    params : HalfCellConfig
    wall_angle_deg : float
        Angle of the straight wall from the plane normal to the axis (> 0: leaning to the equator).
    iris_tangent_mm, equator_tangent_mm : tuple
        Tangent points ``(r, z)`` on the iris and the equator ellipse.
    segments : list
        Iris arc (from the iris bottom), straight wall, equator arc (to the equator top).
    """

    params: HalfCellConfig
    wall_angle_deg: float
    iris_tangent_mm: tuple[float, float]
    equator_tangent_mm: tuple[float, float]
    segments: tuple[Segment, ...]

    @property
    def length_mm(self) -> float:
        return self.params.L


def _gap(alpha: np.ndarray, p: HalfCellConfig) -> np.ndarray:
    """f(alpha) of the module docstring (mm)."""
    nz, nr = np.cos(alpha), -np.sin(alpha)
    dz, dr = p.L, (p.Req - p.B) - (p.Ri + p.b)
    return (
        nz * dz + nr * dr
        - np.sqrt((p.a * nz) ** 2 + (p.b * nr) ** 2)
        - np.sqrt((p.A * nz) ** 2 + (p.B * nr) ** 2)
    )


def solve_half_cell(p: HalfCellConfig, prefix: str) -> HalfCell:
    """Solve the tangent wall of one half-cell and return its three segments.

    Parameters
    ----------
    p : HalfCellConfig
        The seven half-cell parameters in mm (simple range checks already done by the config).
    prefix : str
        Config name of the half-cell, used in error messages (``"geometry.mid_cell"``).

    Raises
    ------
    InputError
        When the ellipses overlap (no tangent wall), or the half-cell leaves its slab
        0 <= z <= L (an ellipse longer than the half-cell).
    """
    p.validate(prefix)
    if p.a >= p.L:
        raise InputError(f"{prefix}.a", f"iris semi-axis must be < L = {p.L} mm, got {p.a}")
    if p.A > p.L:
        raise InputError(f"{prefix}.A", f"equator semi-axis must be <= L = {p.L} mm, got {p.A}")
    if p.Ri + 2 * p.b > p.Req:
        raise InputError(
            f"{prefix}.b",
            f"the iris ellipse (Ri + 2b = {p.Ri + 2 * p.b:g} mm) reaches above the equator "
            f"Req = {p.Req} mm; need Ri + 2b < Req",
        )
    # directions n with n . (c_eq - c_iris) > 0: alpha within +-90 deg of alpha_c
    alpha_c = np.arctan2(-((p.Req - p.B) - (p.Ri + p.b)), p.L)
    grid = np.linspace(alpha_c - np.pi / 2, alpha_c + np.pi / 2, 4001)
    f = _gap(grid, p)
    overlap_msg = (
        f"iris ellipse (a={p.a:g}, b={p.b:g}) and equator ellipse (A={p.A:g}, B={p.B:g}) overlap "
        f"for Ri={p.Ri:g}, L={p.L:g}, Req={p.Req:g} mm: no straight wall is tangent to both; "
        f"reduce a, b, A or B or increase L"
    )
    if not np.any(f > 0):
        raise InputError(f"{prefix}.a", overlap_msg)
    # the separating set is one arc; its upper end is where f changes sign from + to -
    i = np.nonzero((f[:-1] > 0) & (f[1:] <= 0))[0]
    if i.size != 1:  # pragma: no cover - f > 0 is a single arc for convex bodies
        raise InputError(f"{prefix}.a", overlap_msg)
    i = int(i[0])
    alpha = brentq(_gap, grid[i], grid[i + 1], args=(p,), xtol=1e-15, rtol=4 * np.finfo(float).eps)
    if not -np.pi / 2 < alpha < np.pi / 2:
        raise InputError(
            f"{prefix}.a",
            f"the tangent wall would run downwards (angle {np.degrees(alpha):.1f} deg); "
            "check Ri, Req, b and B",
        )
    nz, nr = np.cos(alpha), -np.sin(alpha)
    s1 = np.hypot(p.a * nz, p.b * nr)
    s2 = np.hypot(p.A * nz, p.B * nr)
    th_iris = np.arctan2(p.b * nr / s1, p.a * nz / s1)
    th_eq = np.arctan2(-p.B * nr / s2, -p.A * nz / s2)
    if th_eq < 0:
        th_eq += 2 * np.pi
    iris = EllipseArc(center=(p.Ri + p.b, 0.0), semi_r=p.b, semi_z=p.a,
                      theta_start=-np.pi / 2, theta_end=float(th_iris))
    equator = EllipseArc(center=(p.Req - p.B, p.L), semi_r=p.B, semi_z=p.A,
                         theta_start=float(th_eq), theta_end=np.pi / 2)
    t_iris, t_eq = iris.end, equator.start
    d = np.array([np.cos(alpha), np.sin(alpha)])  # (r, z)
    wall_length = float((np.asarray(t_eq) - np.asarray(t_iris)) @ d)
    if wall_length <= 1e-9 * p.L:
        raise InputError(f"{prefix}.a", overlap_msg)
    z_min_eq = p.L - p.A if th_eq >= np.pi else float(equator.start[1])
    if z_min_eq < 0:
        raise InputError(
            f"{prefix}.A",
            f"the equator ellipse crosses the iris plane (z = {z_min_eq:.3f} mm < 0); reduce A",
        )
    return HalfCell(
        params=p,
        wall_angle_deg=float(np.degrees(alpha)),
        iris_tangent_mm=t_iris,
        equator_tangent_mm=t_eq,
        segments=(iris, Line(start=t_iris, end=t_eq), equator),
    )
