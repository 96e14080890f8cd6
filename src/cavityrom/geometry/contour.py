"""Exact contour segments in the r-z half plane: straight lines and elliptic arcs.

A contour is a list of segments traversed from the left end (z = 0) to the right end, tangent
continuous at every joint. The metal lies to the *left* of the direction of travel in the (z, r)
plane, i.e. on the side of larger r for a beam pipe. Every segment knows its points, its unit
normal towards the metal, its signed curvature (positive where the contour is concave on the
metal side, i.e. where the centre of curvature lies in the metal) and the exact distance from
any point. Coordinates are ``[r, z]`` in whatever length unit the segment was built in.

Examples
--------
>>> import numpy as np
>>> line = Line(start=(39.0, 0.0), end=(39.0, 120.0))
>>> line.normal(np.array([0.5]))            # metal side of a beam pipe is +r
array([[ 1., -0.]])
>>> arc = EllipseArc(center=(54.0, 0.0), semi_r=19.0, semi_z=12.0,
...                  theta_start=-np.pi / 2, theta_end=0.0)
>>> round(float(arc.curvature(np.array([0.0]))[0]), 6) == round(19.0 / 12.0**2, 6)
True
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Line", "EllipseArc", "Segment", "contour_distance", "gauss_legendre"]


@lru_cache(maxsize=8)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on [0, 1] (copies; the table is cached)."""
    x, w = _leggauss(n)
    return x.copy(), w.copy()


class _SegmentBase:
    """Shared geometry from ``point``, ``derivative`` and ``second_derivative`` in u in [0, 1]."""

    def point(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def derivative(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def second_derivative(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def tangent(self, u: np.ndarray) -> np.ndarray:
        """Unit tangent ``[t_r, t_z]`` in the direction of travel."""
        d = self.derivative(u)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def normal(self, u: np.ndarray) -> np.ndarray:
        """Unit normal ``[n_r, n_z]`` pointing into the metal (left of travel in the z-r plane)."""
        t = self.tangent(u)
        return np.column_stack([t[:, 1], -t[:, 0]])

    def curvature(self, u: np.ndarray) -> np.ndarray:
        """Signed curvature; > 0 where the contour is concave on the metal side."""
        d = self.derivative(u)
        dd = self.second_derivative(u)
        # left turn in the (z, r) plane: z' r'' - r' z''
        cross = d[:, 1] * dd[:, 0] - d[:, 0] * dd[:, 1]
        return cross / np.linalg.norm(d, axis=1) ** 3

    def speed(self, u: np.ndarray) -> np.ndarray:
        """|dP/du|."""
        return np.linalg.norm(self.derivative(u), axis=1)

    def offset_point(self, u: np.ndarray, distance: float) -> np.ndarray:
        """Points moved by ``distance`` along the normal into the metal (exact offset curve)."""
        return self.point(u) + distance * self.normal(u)

    def sample(self, n: int) -> np.ndarray:
        """``n`` points, uniform in the segment parameter, both ends included."""
        return self.point(np.linspace(0.0, 1.0, n))

    def length(self) -> float:
        """Arc length (64-point Gauss-Legendre, exact to round-off for these smooth curves)."""
        u, w = gauss_legendre(64)
        return float(np.sum(w * self.speed(u)))

    def integrate_r_ds(self, offset: float = 0.0, order: int = 64) -> float:
        """∫ r ds along the curve offset by ``offset`` into the metal (Pappus-Guldin integrand).

        On the offset curve ``ds' = (1 - kappa * offset) ds`` and ``r' = r + offset * n_r``.
        """
        u, w = gauss_legendre(order)
        p = self.point(u)
        n = self.normal(u)
        r = p[:, 0] + offset * n[:, 0]
        ds = self.speed(u) * (1.0 - self.curvature(u) * offset)
        return float(np.sum(w * r * ds))

    def min_concave_radius(self) -> float:
        """Smallest radius of curvature where the segment is concave on the metal side (inf if none)."""
        return np.inf


@dataclass(frozen=True)
class Line(_SegmentBase):
    """Straight segment from ``start`` to ``end`` (each ``(r, z)``)."""

    start: tuple[float, float]
    end: tuple[float, float]

    def point(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))[:, None]
        return (1.0 - u) * np.asarray(self.start) + u * np.asarray(self.end)

    def derivative(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return np.tile(np.asarray(self.end) - np.asarray(self.start), (u.size, 1))

    def second_derivative(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return np.zeros((u.size, 2))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact Euclidean distance from each of ``points`` (K, 2) to the segment."""
        a = np.asarray(self.start, dtype=float)
        d = np.asarray(self.end, dtype=float) - a
        s = np.clip(((points - a) @ d) / (d @ d), 0.0, 1.0)
        return np.linalg.norm(points - (a + s[:, None] * d), axis=1)

    def mirrored(self, z_mirror: float) -> "Line":
        """Mirror image in the plane z = z_mirror, traversed in the opposite direction."""
        return Line(
            start=(self.end[0], 2 * z_mirror - self.end[1]),
            end=(self.start[0], 2 * z_mirror - self.start[1]),
        )

    def shifted(self, dz: float) -> "Line":
        """The segment moved by ``dz`` along the axis."""
        return Line((self.start[0], self.start[1] + dz), (self.end[0], self.end[1] + dz))


@dataclass(frozen=True)
class EllipseArc(_SegmentBase):
    """Arc of the ellipse ``r = c_r + semi_r sin(theta)``, ``z = c_z + semi_z cos(theta)``.

    Traversed from ``theta_start`` to ``theta_end`` (either direction), ``center = (c_r, c_z)``.
    """

    center: tuple[float, float]
    semi_r: float
    semi_z: float
    theta_start: float
    theta_end: float

    def _theta(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return self.theta_start + u * (self.theta_end - self.theta_start)

    def _at(self, theta: np.ndarray) -> np.ndarray:
        return np.column_stack([
            self.center[0] + self.semi_r * np.sin(theta),
            self.center[1] + self.semi_z * np.cos(theta),
        ])

    def point(self, u: np.ndarray) -> np.ndarray:
        return self._at(self._theta(u))

    def derivative(self, u: np.ndarray) -> np.ndarray:
        th = self._theta(u)
        k = self.theta_end - self.theta_start
        return k * np.column_stack([self.semi_r * np.cos(th), -self.semi_z * np.sin(th)])

    def second_derivative(self, u: np.ndarray) -> np.ndarray:
        th = self._theta(u)
        k = (self.theta_end - self.theta_start) ** 2
        return k * np.column_stack([-self.semi_r * np.sin(th), -self.semi_z * np.cos(th)])

    @property
    def start(self) -> tuple[float, float]:
        return tuple(self._at(np.array([self.theta_start]))[0])

    @property
    def end(self) -> tuple[float, float]:
        return tuple(self._at(np.array([self.theta_end]))[0])

    def min_concave_radius(self) -> float:
        """Smallest radius of curvature on the arc if it turns towards the metal, else inf.

        The radius of curvature of the ellipse at theta is
        ``(semi_r^2 cos^2 + semi_z^2 sin^2)^(3/2) / (semi_r semi_z)``; at the bottom of an iris
        ellipse (theta = -pi/2) it is ``a^2 / b``.
        """
        if self.curvature(np.array([0.5]))[0] <= 0:
            return np.inf

        def rho(th: np.ndarray) -> np.ndarray:
            return (self.semi_r**2 * np.cos(th) ** 2 + self.semi_z**2 * np.sin(th) ** 2) ** 1.5 / (
                self.semi_r * self.semi_z
            )

        # rho has its extrema only at the axis points theta = k pi/2: check those and the ends
        lo, hi = sorted((self.theta_start, self.theta_end))
        axis = np.arange(-4, 5) * np.pi / 2
        candidates = np.concatenate([[lo, hi], axis[(axis >= lo) & (axis <= hi)]])
        return float(rho(candidates).min())

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact distance from each of ``points`` (K, 2) to the arc.

        A dense sample gives the starting parameter, then Newton's method on
        ``(P(theta) - x) . P'(theta) = 0`` converges to the foot point; the ends are candidates too.
        """
        points = np.asarray(points, dtype=float)
        lo, hi = self.theta_start, self.theta_end
        th_s = np.linspace(lo, hi, 97)
        ps = self._at(th_s)
        d2 = ((points[:, None, :] - ps[None, :, :]) ** 2).sum(axis=2)
        th = th_s[np.argmin(d2, axis=1)]
        tmin, tmax = min(lo, hi), max(lo, hi)
        x = points[:, 0] - self.center[0]
        y = points[:, 1] - self.center[1]
        a, b = self.semi_r, self.semi_z
        for _ in range(30):
            s, c = np.sin(th), np.cos(th)
            dr, dz = a * s - x, b * c - y
            g = dr * a * c - dz * b * s
            gp = (a * c) ** 2 + (b * s) ** 2 - dr * a * s - dz * b * c
            # Newton where the squared distance is convex in theta, a damped step elsewhere
            gp = np.where(gp > 0, gp, np.abs(gp) + (a + b) ** 2)
            th_new = np.clip(th - g / gp, tmin, tmax)
            if np.max(np.abs(th_new - th)) < 1e-15:
                th = th_new
                break
            th = th_new
        dist = np.linalg.norm(points - self._at(th), axis=1)
        ends = np.minimum(
            np.linalg.norm(points - np.asarray(self.start), axis=1),
            np.linalg.norm(points - np.asarray(self.end), axis=1),
        )
        return np.minimum(dist, ends)

    def mirrored(self, z_mirror: float) -> "EllipseArc":
        """Mirror image in the plane z = z_mirror (theta -> pi - theta), traversed in reverse."""
        return EllipseArc(
            center=(self.center[0], 2 * z_mirror - self.center[1]),
            semi_r=self.semi_r,
            semi_z=self.semi_z,
            theta_start=np.pi - self.theta_end,
            theta_end=np.pi - self.theta_start,
        )

    def shifted(self, dz: float) -> "EllipseArc":
        """The arc moved by ``dz`` along the axis."""
        return EllipseArc(
            (self.center[0], self.center[1] + dz), self.semi_r, self.semi_z,
            self.theta_start, self.theta_end,
        )


Segment = Line | EllipseArc


def contour_distance(segments: list[Segment], points: np.ndarray) -> np.ndarray:
    """Exact distance from ``points`` (K, 2) ``[r, z]`` to a contour made of ``segments``."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    # upper bound: nearest sample point of any segment; then the exact distance only to the
    # segments whose padded bounding box is closer than that bound (pruning, same result)
    samples = [seg.sample(33) for seg in segments]
    out, _ = cKDTree(np.vstack(samples)).query(points)
    for seg, smp in zip(segments, samples):
        pad = seg.length() / 32  # every curve point is within this of a sample point
        lo, hi = smp.min(axis=0) - pad, smp.max(axis=0) + pad
        box = np.linalg.norm(np.maximum(np.maximum(lo - points, points - hi), 0.0), axis=1)
        near = np.nonzero(box <= out)[0]
        if near.size:
            out[near] = np.minimum(out[near], seg.distance(points[near]))
    return out
