"""A separable decomposition of the Fourier operators over a reduced study's box (issue 22).

The online phase of a reduced-basis model must not depend on the mesh. The parameters a
production study of a cavity varies enter the operators in a form that separates:

- Young's modulus scales K and the density scales the volume part of M exactly (Poisson's ratio
  fixed);
- an end mass m_i adds m_i M_end,i, with M_end,i the end-face mass matrix per kilogram
  (:mod:`cavityrom.fem.endmass`);
- a beam-pipe length L_i moves only the elements of that pipe and the few next to it
  (:class:`cavityrom.geometry.morph.MeshMorph` stretches the pipe's segment and translates the
  rest, and a translated element keeps its matrices: the operators depend on r, not z). The
  elements it moves form the group of side i, found by moving the mesh (:func:`element_groups`);
- the wall thickness τ moves every node along its normal, x = P(u) + (τ/τ₀) d n(u), so the node
  positions are affine in τ and the element matrices rational in τ, with poles where elements
  degenerate (τ → 0, or an offset surface reaching a centre of curvature, several wall
  thicknesses away).

So, with Lagrange polynomials ℓ_j at Chebyshev points of the box,

    K(μ) ≈ (E/E₀) Σ_j ℓ_j(τ) [K_rest(τ_j) + Σ_i Σ_k ℓ_k(L_i) K_side,i(τ_j, L_i,k)],
    M(μ) ≈ (ρ/ρ₀) Σ_j ℓ_j(τ) [M_rest(τ_j) + Σ_i Σ_k ℓ_k(L_i) M_side,i(τ_j, L_i,k)]
           + Σ_i m_i Σ_j ℓ_j(τ) M_end,i(τ_j),

each term the operators of one element group on the nominal mesh moved onto one node of the
grid. The error of an interpolant of a function analytic in a Bernstein ellipse of parameter ρ
falls as ρ⁻ᴺ; the nearest singularity lies at τ = 0 (and L = 0), far from the box, so a few
points reach the float64 floor: :func:`node_count` takes the N that the pole bounds, and
:class:`cavityrom.rb.model.ReducedModel` measures the interpolation error against exactly
assembled operators at the box's corners (its estimate adds it).

A coordinate that the box does not vary has one node (its nominal value) and costs nothing.
A parameter outside :data:`AFFINE_KEYS` (a half-cell dimension, Poisson's ratio) has no such
decomposition: the model then moves and assembles the mesh per sample instead.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..config import Config

__all__ = ["AFFINE_KEYS", "COORDINATES", "coordinates", "chebyshev_points", "lagrange_weights",
           "node_count", "element_groups", "AffineOperators", "EndTerm", "is_affine"]

logger = logging.getLogger(__name__)

#: the keys whose operators separate (module docstring)
AFFINE_KEYS = ("geometry.wall_thickness_mm", "geometry.beam_pipe_length_mm",
               "geometry.end_mass_kg", "material.youngs_modulus_gpa", "material.density_kg_m3")
#: the coordinates of a sample, in this order
COORDINATES = ("wall_thickness_mm", "pipe_left_mm", "pipe_right_mm", "youngs_modulus_gpa",
               "density_kg_m3", "end_mass_left_kg", "end_mass_right_kg")
#: the geometric coordinates (interpolated) and the pipe side each moves
GEOMETRIC = {"wall_thickness_mm": None, "pipe_left_mm": 0, "pipe_right_mm": 1}
#: most and fewest Chebyshev points per varied geometric coordinate (:func:`node_count`) where
#: more than one varies (the terms multiply)
MAX_POINTS, MIN_POINTS = 9, 3
#: most points of one coordinate varied alone, and after
#: :meth:`cavityrom.rb.ReducedModel.refine_interpolation`
REFINED_MAX_POINTS = 25
#: interpolation error aimed at by :func:`node_count`, relative to the frequency tolerance
TARGET_FRACTION = 1e-3
#: a node moved by a pipe length is in that pipe's group when its element deforms by more than
#: this fraction of the length change (a translated element deforms by round-off only)
DEFORMED = 1e-9
#: the constant of the interpolation error Cρ⁻ᴺ (:func:`node_count`)
INTERPOLATION_CONSTANT = 100.0
#: the length change used to find the groups (mm)
PROBE_MM = 1.0


def is_affine(parameters: Sequence[Any]) -> bool:
    """Every parameter (``key``, ``item``) is one of :data:`AFFINE_KEYS`."""
    return all(p.key in AFFINE_KEYS for p in parameters)


def coordinates(config: Config) -> np.ndarray:
    """The :data:`COORDINATES` of ``config``."""
    g, m = config.geometry, config.material
    return np.array([g.wall_thickness_mm, *g.beam_pipe_length_mm, m.youngs_modulus_gpa,
                     m.density_kg_m3, *g.end_mass_kg], dtype=float)


def _with_geometry(config: Config, tau_mm: float, pipes_mm: Sequence[float]) -> Any:
    """The geometry config of ``config`` with the wall thickness and pipe lengths set."""
    return dataclasses.replace(config.geometry, wall_thickness_mm=float(tau_mm),
                               beam_pipe_length_mm=tuple(float(x) for x in pipes_mm))


def chebyshev_points(lo: float, hi: float, count: int) -> np.ndarray:
    """``count`` Chebyshev points of the first kind on [lo, hi], ascending; an odd count has the
    centre itself as its middle point (cos(π/2) is 6e-17 in float64, not 0)."""
    k = np.arange(count)
    x = 0.5 * (lo + hi) - 0.5 * (hi - lo) * np.cos((2 * k + 1) * np.pi / (2 * count))
    if count % 2:
        x[count // 2] = 0.5 * (lo + hi)
    return x


def lagrange_weights(points: np.ndarray, x: float) -> np.ndarray:
    """ℓ_j(x) of the Lagrange basis on Chebyshev points of the first kind (barycentric form,
    stable for any x; exactly one-hot at a point)."""
    points = np.asarray(points, dtype=float)
    n = points.size
    if n == 1:
        return np.ones(1)
    hit = np.flatnonzero(x == points)
    if hit.size:
        out = np.zeros(n)
        out[hit[0]] = 1.0
        return out
    k = np.arange(n)
    w = (-1.0) ** k * np.sin((2 * k + 1) * np.pi / (2 * n))
    # ascending points are the descending cosines: the weights' sign pattern is unchanged
    terms = w / (x - points)
    return terms / terms.sum()


def node_count(lo: float, hi: float, target: float, most: int = MAX_POINTS) -> int:
    """Chebyshev points for an interpolation error ``target`` of a function of x ∈ [lo, hi]
    analytic except at x = 0: Cρ⁻ᴺ ≤ target, with ρ the Bernstein parameter of the pole and
    C = :data:`INTERPOLATION_CONSTANT` (measured on one cell: the frequencies' interpolation
    error falls as ρ⁻ᴺ with C of 20 for the wall thickness and 55 for a pipe length), between
    :data:`MIN_POINTS` and ``most``."""
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    if half <= 0:
        return 1
    t = abs(centre) / half
    rho = t + np.sqrt(t * t - 1.0)
    n = int(np.ceil(np.log(INTERPOLATION_CONSTANT / target) / np.log(rho)))
    return int(min(max(n, MIN_POINTS), most))


def element_groups(morph: Any, config: Config) -> dict[str, np.ndarray]:
    """Triangles moved by each pipe length (``pipe0``, ``pipe1``) and the others (``rest``).

    Each pipe is lengthened by :data:`PROBE_MM` alone; a triangle whose nodes do not all move
    by one translation is in that pipe's group.

    Raises
    ------
    ValueError
        A triangle deformed by both pipes (no separate decomposition).
    """
    from ..geometry import build_geometry

    g = config.geometry
    tri = np.asarray(morph.mesh.triangles)
    nominal = np.asarray(morph.mesh.nodes)
    moved = []
    for side in (0, 1):
        pipes = list(g.beam_pipe_length_mm)
        pipes[side] += PROBE_MM
        nodes = np.asarray(morph.onto(build_geometry(_with_geometry(config, g.wall_thickness_mm,
                                                                    pipes))).nodes)
        d = (nodes - nominal)[tri]                                   # (E, 6, 2) in m
        spread = np.abs(d - d.mean(axis=1, keepdims=True)).max(axis=(1, 2))
        moved.append(spread > DEFORMED * PROBE_MM * 1e-3)
    if np.any(moved[0] & moved[1]):
        raise ValueError("a triangle is deformed by both beam-pipe lengths")
    rest = ~(moved[0] | moved[1])
    return {"rest": np.flatnonzero(rest), "pipe0": np.flatnonzero(moved[0]),
            "pipe1": np.flatnonzero(moved[1])}


@dataclasses.dataclass
class EndTerm:
    """The end-face mass matrix per kilogram of one side at one thickness point, on ``dofs``
    (θ-weight π, as M1 of :class:`~cavityrom.fem.system.FourierOperators`)."""

    side: int
    dofs: np.ndarray
    matrix: sp.csr_matrix

    def mass(self, n: int) -> sp.csr_matrix:
        """s_n M_end on :attr:`dofs` (kg per kg of end mass)."""
        return sp.csr_matrix((2.0 if n == 0 else 1.0) * self.matrix)


class AffineOperators:
    """The terms of the decomposition (module docstring) on the nominal mesh of a model.

    Parameters
    ----------
    config : Config
        The nominal config (the box centre).
    cavity : Cavity
        Its geometry artifact; every term lives on its mesh moved.
    morph : MeshMorph
        The nominal mesh with its wall coordinates.
    box : dict
        Varied geometric coordinate (:data:`GEOMETRIC`) -> (lo, hi).
    target : float
        Relative interpolation error aimed at (:func:`node_count`).
    template : FourierOperators
        The nominal operators (their sparsity pattern is reused).
    counts : dict, optional
        Coordinate name -> Chebyshev points, instead of :func:`node_count`'s.

    Attributes
    ----------
    points : dict
        Geometric coordinate -> its Chebyshev points (one nominal point when not varied).
    groups : dict
        Group name -> triangle indices (:func:`element_groups`; a pipe not varied is in
        ``rest``).
    volume : list of (GroupOperators, tuple)
        The K and M terms: the group's operators at one grid point, and the point's indices
        (j_τ, side, k_L) with side None for ``rest``.
    ends : list of (EndTerm, int)
        The end-mass terms and their thickness index j_τ.
    """

    def __init__(self, config: Config, cavity: Any, morph: Any, box: dict[str, tuple[float, float]],
                 target: float, template: Any, counts: dict[str, int] | None = None):
        from ..fem.endmass import end_mass_matrix
        from ..fem.system import group_operators, harmonic_basis
        from ..geometry import build_geometry

        self.nominal = coordinates(config)
        self.material = config.material
        self.box = dict(box)
        self.points = {}
        # the terms multiply over the coordinates: fewer points each where several vary
        most = MAX_POINTS if sum(name in self.box for name in GEOMETRIC) > 1 else REFINED_MAX_POINTS
        for name, index in zip(COORDINATES[:3], range(3)):
            if name in self.box:
                lo, hi = self.box[name]
                count = (counts or {}).get(name) or node_count(lo, hi, target, most)
                self.points[name] = chebyshev_points(lo, hi, count)
            else:
                self.points[name] = np.array([self.nominal[index]])
        groups = element_groups(morph, config)
        varied_sides = [s for s, name in ((0, "pipe_left_mm"), (1, "pipe_right_mm"))
                        if name in self.box]
        rest = np.concatenate([groups["rest"]] + [groups[f"pipe{s}"] for s in (0, 1)
                                                  if s not in varied_sides])
        self.groups = {"rest": np.sort(rest), **{f"pipe{s}": groups[f"pipe{s}"] for s in varied_sides}}
        self.volume: list[tuple[Any, tuple]] = []
        self.ends: list[tuple[EndTerm, int]] = []
        pipes0 = self.nominal[1:3]
        for j, tau in enumerate(self.points["wall_thickness_mm"]):
            cav = _moved(morph, build_geometry(_with_geometry(config, tau, pipes0)))
            mesh, facets = cav.to_skfem()
            ops = group_operators(mesh, self.material, {"rest": self.groups["rest"]},
                                  template=template)
            self.volume.append((ops["rest"], (j, None, 0)))
            basis = harmonic_basis(mesh)
            for side in (0, 1):
                face = sp.csr_matrix(end_mass_matrix(basis, facets, (1.0, 0.0) if side == 0
                                                     else (0.0, 1.0), harmonic=1))
                dofs = np.unique(face.nonzero()[0])
                self.ends.append((EndTerm(side, dofs, sp.csr_matrix(face[dofs][:, dofs])), j))
            for side in varied_sides:
                name = ("pipe_left_mm", "pipe_right_mm")[side]
                for k, length in enumerate(self.points[name]):
                    pipes = list(pipes0)
                    pipes[side] = length
                    cav = _moved(morph, build_geometry(_with_geometry(config, tau, pipes)))
                    mesh, _ = cav.to_skfem()
                    ops = group_operators(mesh, self.material,
                                          {"side": self.groups[f"pipe{side}"]}, template=template)
                    self.volume.append((ops["side"], (j, side, k)))
        logger.info("rb affine: %d volume terms and %d end terms (Chebyshev points: %s)",
                    len(self.volume), len(self.ends),
                    {k: int(v.size) for k, v in self.points.items()})

    def __getstate__(self) -> dict:
        """What a Dask worker receives: the points and the term indices (all :meth:`weights`
        needs), not the operators of the terms (a worker does not enrich)."""
        state = dict(self.__dict__)
        state["volume"] = [(None, index) for _, index in self.volume]
        state["ends"] = [(EndTerm(t.side, np.zeros(0, dtype=np.int64), sp.csr_matrix((0, 0))), j)
                         for t, j in self.ends]
        return state

    @property
    def volume_operators_present(self) -> bool:
        """The terms' operators are here (not on a worker's copy)."""
        return all(op is not None for op, _ in self.volume)

    def contains(self, coords: np.ndarray, slack: float = 1e-12) -> bool:
        """The geometric coordinates of ``coords`` lie in the box (or at a coordinate's nominal
        value where it is not varied)."""
        for index, name in enumerate(COORDINATES[:3]):
            x = coords[index]
            if name in self.box:
                lo, hi = self.box[name]
                tol = slack * max(abs(lo), abs(hi))
                if not lo - tol <= x <= hi + tol:
                    return False
            elif abs(x - self.nominal[index]) > slack * abs(self.nominal[index]):
                return False
        return True

    def weights(self, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The coefficients of the terms at ``coords``: stiffness and volume-mass weights (one per
        :attr:`volume` term, with E/E₀ and ρ/ρ₀) and end weights (one per :attr:`ends` term)."""
        lt = lagrange_weights(self.points["wall_thickness_mm"], coords[0])
        ll = [lagrange_weights(self.points["pipe_left_mm"], coords[1]),
              lagrange_weights(self.points["pipe_right_mm"], coords[2])]
        geo = np.array([lt[j] * (1.0 if side is None else ll[side][k])
                        for _, (j, side, k) in self.volume])
        e_scale = coords[3] / self.nominal[3]
        rho_scale = coords[4] / self.nominal[4]
        ends = np.array([lt[j] * coords[5 + term.side] for term, j in self.ends])
        return e_scale * geo, rho_scale * geo, ends


def _moved(morph: Any, geometry: Any) -> Any:
    """The nominal mesh of ``morph`` moved onto ``geometry`` as a geometry artifact."""
    from ..geometry import Cavity

    mesh = morph.onto(geometry)
    return Cavity(geometry=geometry, mesh=mesh, density_kg_m3=0.0, mass_kg=0.0, contour_mass_kg=0.0,
                  outer_offset_error=None)
