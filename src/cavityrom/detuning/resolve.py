"""Direct check of Slater's theorem: re-solve the π mode on the vacuum mesh moved by u.

The wall displacement u (from the FE solution, or an analytic field) is taken at the vacuum
mesh's wall nodes and extended smoothly into the vacuum by a Laplace solve per component
(P2 on the vacuum mesh; Dirichlet on the wall, u_r = 0 on the axis, natural on the beam-pipe
cuts). The mesh nodes (corners and mid-side nodes, so the curved P2 wall moves as the wall does)
are moved by ±a·u/‖u‖_wall,max for each amplitude a and the π mode is solved again about its
old frequency. The central difference

    Δf/Δa = (f(+a) − f(−a)) / (2a)

removes the quadratic term, so its agreement with Slater (gᵀu per unit amplitude) shows the
first-order theorem; the one-sided ratio (f(+a) − f0)/(a · Slater) shows the amplitudes over
which the linear estimate holds. The same mesh topology is kept, so the discretisation error
moves smoothly with a and cancels in the differences.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..errors import InputError
from ..executor import current
from ..geometry.mesh import CavityMesh
from ..rf.fields import ModeField
from ..rf.solve import solve_tm0

__all__ = ["VacuumExtension", "extend_into_vacuum", "resolved_frequency", "min_area_ratio", "fe_wall_displacement", "slater_vs_resolve",
           "DEFAULT_AMPLITUDES_M", "MAX_AMPLITUDES", "MAX_AMPLITUDE_M", "check_amplitudes"]

logger = logging.getLogger(__name__)

#: peak wall displacements of the check (m)
DEFAULT_AMPLITUDES_M = (1e-6, 1e-5, 1e-4, 1e-3)
#: most amplitudes of one check: each costs two RF re-solves per displacement case (central
#: differences), so 12 amplitudes are 48 re-solves, about a minute on the default RF mesh
MAX_AMPLITUDES = 12
#: amplitudes are peak wall displacements below 1 cm (the wall is a few mm thick)
MAX_AMPLITUDE_M = 1e-2
#: shift of the re-solve above the old π frequency (relative): the π mode is the nearest mode
SHIFT_REL = 1e-4


def check_amplitudes(values, parameter: str = "--amplitudes") -> tuple[float, ...]:
    """The amplitudes of the Slater re-solve check, if they are few, distinct and in range.

    Parameters
    ----------
    values : sequence of float
        Peak wall displacements (m).
    parameter : str
        The option named in a refusal.

    Returns
    -------
    tuple of float

    Raises
    ------
    InputError
        No value, more than :data:`MAX_AMPLITUDES`, a value outside (0, :data:`MAX_AMPLITUDE_M`)
        m, or a repeated value (it would repeat the same re-solves).

    Examples
    --------
    >>> check_amplitudes([1e-6, 1e-5])
    (1e-06, 1e-05)
    >>> check_amplitudes([1e-6] * 2)
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: --amplitudes: 1e-06 m is given twice; each amplitude once
    """
    values = tuple(values)
    if not values:
        raise InputError(parameter, "must give at least one peak wall displacement (m)")
    if len(values) > MAX_AMPLITUDES:
        raise InputError(parameter, f"{len(values)} amplitudes given, at most {MAX_AMPLITUDES} "
                                    "allowed (each costs four RF re-solves)")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not 0 < float(v) < MAX_AMPLITUDE_M:
            raise InputError(parameter, f"must be peak displacements in (0, {MAX_AMPLITUDE_M:g}) "
                                        f"m, got {v!r}")
        if float(v) in out:
            raise InputError(parameter, f"{float(v):g} m is given twice; each amplitude once")
        out.append(float(v))
    return tuple(out)


class VacuumExtension:
    """The harmonic extension of a wall displacement into the vacuum mesh of ``field``: the
    Laplace matrix of each component factorised once (SuperLU: the vacuum is no thin strip, its
    band after RCM is about 360 wide, where a banded Cholesky is 50x slower), so every case of
    the check costs two back-substitutions."""

    def __init__(self, field: ModeField):
        from skfem import BilinearForm, asm

        @BilinearForm
        def laplace(u, v, w):
            return u.grad[0] * v.grad[0] + u.grad[1] * v.grad[1]

        self.n = field.basis.N
        self.node_dof = nd = field._node_dof
        mesh = field.mesh
        L = sp.csr_matrix(asm(laplace, field.basis))
        self.wall = wall = mesh.boundary_nodes("wall")
        axis = np.setdiff1d(mesh.boundary_nodes("axis"), wall)
        self.parts = []
        for c in range(2):   # u_r = 0 on the axis; u_z free there (natural)
            D = nd[np.concatenate([wall, axis]) if c == 0 else wall]
            I = np.setdiff1d(np.arange(self.n), D)
            lu = splu(sp.csc_matrix(L[I][:, I])) if I.size else None
            self.parts.append((D, I, lu, sp.csr_matrix(L[I][:, D])))

    def __call__(self, wall_u: np.ndarray) -> np.ndarray:
        """Node displacements (n_nodes, 2) for ``wall_u`` (n_wall_nodes, 2) on the wall nodes."""
        out = np.zeros((self.node_dof.size, 2))
        for c, (D, I, lu, L_ID) in enumerate(self.parts):
            x = np.zeros(self.n)
            x[self.node_dof[self.wall]] = wall_u[:, c]
            if lu is not None:
                x[I] = lu.solve(-(L_ID @ x[D]))
            out[:, c] = x[self.node_dof]
        return out


def extend_into_vacuum(field: ModeField, wall_u: np.ndarray) -> np.ndarray:
    """Node displacements (n_nodes, 2) of the vacuum mesh: ``wall_u`` (n_wall_nodes, 2) on the
    wall nodes (``field.mesh.boundary_nodes('wall')`` order), harmonic inside
    (:class:`VacuumExtension`)."""
    return VacuumExtension(field)(wall_u)


def min_area_ratio(mesh: CavityMesh, node_u: np.ndarray) -> float:
    """Smallest ratio of a corner triangle's signed area after / before the move (<= 0: inverted)."""
    def areas(X):
        a, b, c = (X[mesh.triangles[:, i]] for i in range(3))
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    return float(np.min(areas(mesh.nodes + node_u) / areas(mesh.nodes)))


def resolved_frequency(field: ModeField, node_u: np.ndarray, end_closure: str) -> float:
    """π-mode frequency on the vacuum mesh with nodes moved by ``node_u`` (n_nodes, 2) m."""
    mesh = field.mesh
    moved = CavityMesh(mesh.nodes + node_u, mesh.triangles, mesh.boundaries, mesh.size_mm)
    f0 = field.frequency_hz
    modes = solve_tm0(moved, 1, end_closure, shift_hz=f0 * (1 + SHIFT_REL))
    return float(modes.frequencies_hz[0])


def fe_wall_displacement(cavity_mesh: CavityMesh, system, x: np.ndarray) -> Callable:
    """(U_r, U_z) of the n = 0 dof vector ``x`` at any points (K, 2), by the exact evaluation of
    the P2 field of the mechanical mesh (extrapolated by the nearest element's polynomial for a
    point just outside it: the two meshes' P2 walls differ by their chord errors)."""
    from scipy.spatial import cKDTree

    ev = ModeField(cavity_mesh, np.zeros(cavity_mesh.n_nodes), 1.0)
    comp = system.component_dofs
    locs = system.basis.doflocs
    values = []
    for c in ("r", "z"):
        d, j = cKDTree(locs[:, comp[c]].T).query(cavity_mesh.nodes)
        values.append(x[comp[c][j]])

    def at(points: np.ndarray) -> np.ndarray:
        P = ev.probes(points, strict=False)[0]
        return np.column_stack([P @ values[0], P @ values[1]])

    return at


def slater_vs_resolve(rf, system, ops, cases: dict[str, np.ndarray], cavity_mesh=None,
                      amplitudes: tuple[float, ...] | None = None, central: bool = True) -> dict:
    """Slater (gᵀx) against the re-solved π frequency for each displacement in ``cases``.

    Parameters
    ----------
    rf : RFResult
    system : HarmonicSystem
        n = 0 mechanical system (the dof layout of ``cases``).
    ops : WallOperators
        Slater's vector.
    cases : dict
        Name -> n = 0 dof vector (m).
    cavity_mesh : CavityMesh
        The mechanical mesh (for the point evaluation of the displacement).
    amplitudes : tuple of float
        Peak wall displacements (m) of the check.
    central : bool
        Central differences (two re-solves per amplitude); else one-sided (one re-solve,
        error O(a): about 5e-5 relative at a = 1e-5 m on the TESLA cavity).

    Returns
    -------
    dict
        Per case: Slater Hz per m of peak wall displacement, and per amplitude the central
        difference, the one-sided ratio and the relative difference from Slater.
    """
    amplitudes = tuple(amplitudes or DEFAULT_AMPLITUDES_M)
    field = rf.field
    wall_nodes = field.mesh.boundary_nodes("wall")
    pts = field.mesh.nodes[wall_nodes]
    # the unmoved mesh is the rf stage's own: its solve gives the same f0 (to round-off)
    f0 = float(field.frequency_hz)
    out = {"rf_stage_hz": f0, "cases": {}}
    extend = VacuumExtension(field)
    moved = {}
    for name, x in cases.items():
        wall_u = fe_wall_displacement(cavity_mesh, system, x)(pts)
        peak = float(np.abs(wall_u).max())
        moved[name] = (extend(wall_u / peak), peak, float(ops.g @ x) / peak)
    # the re-solves are independent: all at once, one process each (the run's executor)
    shifts = [(name, a, sign) for name in cases for a in amplitudes
              for sign in ((1.0, -1.0) if central else (1.0,))]
    solved = dict(zip(shifts, current().map(
        [functools.partial(resolved_frequency, field, sign * a * moved[name][0], rf.end_closure)
         for name, a, sign in shifts], "RF re-solves")))
    for name in cases:
        node_u, peak, slater = moved[name]        # slater: Hz per m of peak wall displacement
        rows = []
        for a in amplitudes:
            fp = solved[(name, a, 1.0)]
            fm = solved[(name, a, -1.0)] if central else None
            estimate = (fp - fm) / (2 * a) if central else (fp - f0) / a
            rows.append({"amplitude_m": a, "f_plus_hz": fp, "f_minus_hz": fm,
                         "central_hz_per_m": (fp - fm) / (2 * a) if central else None,
                         "one_sided_over_slater": (fp - f0) / (a * slater),
                         "relative_difference": estimate / slater - 1,
                         "difference_of": "central" if central else "one-sided",
                         "min_element_area_ratio": min(min_area_ratio(field.mesh, a * node_u),
                                                       min_area_ratio(field.mesh, -a * node_u))})
        out["cases"][name] = {"slater_hz_per_m": slater, "peak_wall_displacement_m_per_unit": peak,
                              "amplitudes": rows}
        logger.info("Slater vs re-solve, %s: %s", name,
                    ", ".join(f"{r['amplitude_m']:.0e} m: {100 * r['relative_difference']:+.3f} %" for r in rows))
    return out
