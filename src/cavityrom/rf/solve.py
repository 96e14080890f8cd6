"""TM0 (monopole) eigenmodes of a body of revolution: the H_phi formulation with P2 elements.

For axisymmetric TM0 fields (E_r, E_z, H_phi) the curl-curl equation for H = H_phi e_phi has the
weak form (Superfish's formulation)

    ∫ [∂zH ∂zv + (∂rH + H/r)(∂rv + v/r)] r dA = k² ∫ H v r dA,      k = ω/c,

on the r-z section. H = 0 on the axis (regularity). On a metal wall (electric wall, n × E = 0)
the condition is natural; H = 0 is a magnetic wall. P2 with H = 0 on the axis is conforming:
near the axis H = O(r), so H/r stays bounded and the integrands above are smooth (on an element
with an edge on the axis, H = r q with q linear, so H v / r = r q_H q_v is a polynomial). The
degree-4 Gauss rule (``INTORDER``) integrates the stiffness of straight elements exactly and the
mass (degree 5) and the curved wall elements to well below the discretisation error: against a
degree-6 rule the default cavity's π frequency changes by 1e-11 and its R/Q by 1e-7 (measured).

Shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) about σ just below the TM010 band, with the
shared factorisation (:mod:`cavityrom.linalg`) of K − σM (banded Cholesky after RCM, else SuperLU). σ starts at the
pillbox estimate of the largest radius and is lowered until the inertia of K − σM (Sylvester's
law on the symmetric LU factor) shows no eigenvalue below it, so the modes nearest σ are the
lowest ones.

Examples
--------
>>> from cavityrom.rf.mesh import mesh_vacuum, pillbox_contour
>>> m = mesh_vacuum(pillbox_contour(100.0, 50.0), size_mm=10.0, wall_size_mm=10.0)
>>> modes = solve_tm0(m, count=1)
>>> from scipy.special import jn_zeros
>>> exact = jn_zeros(0, 1)[0] * C0 / (2 * np.pi * 0.1)
>>> bool(abs(modes.frequencies_hz[0] / exact - 1) < 1e-5)
True
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigsh
from threadpoolctl import threadpool_limits

from ..config import END_CLOSURES
from ..errors import InputError, SolverError
from ..geometry.mesh import CavityMesh
from ..linalg import RESIDUAL_TOL, BandedCholesky, factorise

__all__ = ["TM0Modes", "TM0System", "tm0_system", "solve_tm0", "assemble_tm0", "C0", "MU0", "EPS0", "ETA0", "X01", "INTORDER"]

logger = logging.getLogger(__name__)

#: speed of light, vacuum permeability and permittivity, free-space impedance (SI, CODATA 2018)
C0 = 299_792_458.0
MU0 = 1.25663706212e-6
EPS0 = 1.0 / (MU0 * C0**2)
ETA0 = MU0 * C0
#: first zero of J0
X01 = 2.404825557695773
#: quadrature order of the element integrals
INTORDER = 4


@dataclass
class TM0Modes:
    """TM0 modes of one mesh and end closure, ascending frequency.

    Attributes
    ----------
    frequencies_hz : (k,) array
    H : (ndof, k) array
        H_phi of each mode as a P2 dof vector of ``basis`` (zero on the axis and on magnetic
        walls), normalised to ``H^T M H = 1`` (M the r-weighted mass matrix); arbitrary units
        until scaled by the analysis.
    basis : skfem.CellBasis
        P2 basis on the isoparametric mesh ``skmesh``.
    skmesh : skfem.MeshTri2
    facets : dict
        Boundary name -> facet indices of ``skmesh``.
    mesh : CavityMesh
        The mesh the modes were computed on.
    end_closure : str
        ``electric`` or ``magnetic`` (the pipe cuts; irrelevant for a closed contour).
    residuals : (k,) array
        Backward errors of the eigenpairs (checked against the fem stage's tolerance).
    M : sparse matrix
        r-weighted mass matrix ∫ H v r dA on all dofs.
    """

    frequencies_hz: np.ndarray
    H: np.ndarray
    basis: object
    skmesh: object
    facets: dict
    mesh: CavityMesh
    end_closure: str
    residuals: np.ndarray
    M: sp.spmatrix


@dataclass
class TM0System:
    """The assembled weak form on one vacuum mesh (shared by both end closures)."""

    mesh: CavityMesh
    skmesh: object
    facets: dict
    basis: object
    K: sp.csr_matrix
    M: sp.csr_matrix


def tm0_system(mesh: CavityMesh) -> TM0System:
    """P2 basis (isoparametric, :data:`INTORDER`) and K, M of :func:`assemble_tm0` on ``mesh``."""
    from skfem import Basis, ElementTriP2

    skmesh, facets = mesh.to_skfem()
    basis = Basis(skmesh, ElementTriP2(), intorder=INTORDER)
    K, M = assemble_tm0(basis)
    return TM0System(mesh, skmesh, facets, basis, K, M)


def assemble_tm0(basis) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """K and M of the weak form in the module docstring (all dofs, no conditions yet).

    Parameters
    ----------
    basis : skfem.CellBasis
        Scalar P2 basis with global coordinates x[0] = r, x[1] = z (m).

    Returns
    -------
    K, M : scipy.sparse.csr_matrix
        ``K = ∫ [∂zH ∂zv + (∂rH + H/r)(∂rv + v/r)] r dA``, ``M = ∫ H v r dA`` (m, m³).
    """
    from skfem import BilinearForm

    @BilinearForm
    def stiffness(u, v, w):
        r = w.x[0]
        return u.grad[1] * v.grad[1] * r + (u.grad[0] + u / r) * (v.grad[0] + v / r) * r

    @BilinearForm
    def mass(u, v, w):
        return u * v * w.x[0]

    return sp.csr_matrix(stiffness.assemble(basis)), sp.csr_matrix(mass.assemble(basis))


def _dirichlet_dofs(basis, facets: dict, end_closure: str) -> np.ndarray:
    names = ["axis"] + (["end_left", "end_right"] if end_closure == "magnetic" else [])
    parts = [basis.get_dofs(facets=facets[n]).all() for n in names if n in facets]
    return np.unique(np.concatenate(parts))


def _initial_shift(mesh: CavityMesh) -> float:
    """σ = k² of the pillbox TM010 of the largest radius (about 15 % below an elliptical cell's)."""
    k = X01 / float(mesh.nodes[:, 0].max())
    return k * k


def _eigenvalues_below(lu) -> int:
    """Number of negative eigenvalues of the factored symmetric matrix K − σM (its inertia).

    A banded Cholesky exists only for a positive definite matrix (0). SuperLU with a symmetric
    permutation (perm_r = perm_c, no pivoting: ``diag_pivot_thresh = 0``) gives A = P L U Pᵀ with
    U = D Lᵀ, so by Sylvester's law the signs of diag(U) are the signs of the eigenvalues.
    """
    if isinstance(lu, BandedCholesky):
        return 0
    if not np.array_equal(lu.perm_r, lu.perm_c):  # pragma: no cover - SuperLU pivoted
        raise SolverError("rf: the LU factor of K − σM pivoted; its inertia is unknown")
    return int(np.count_nonzero(lu.U.diagonal() < 0))


def _shifted_factor(system: TM0System, Kf, Mf, shift_hz: float | None):
    """Factor of K − σM: σ from ``shift_hz``, else below the lowest mode (checked by inertia)."""
    if shift_hz is not None:
        sigma = (2 * np.pi * shift_hz / C0) ** 2
        return factorise(Kf - sigma * Mf), sigma
    sigma = _initial_shift(system.mesh)
    for _ in range(20):
        lu = factorise(Kf - sigma * Mf)
        if _eigenvalues_below(lu) == 0:
            return lu, sigma
        sigma *= 0.7
    raise SolverError("rf: no shift below the lowest TM0 mode found")


def _lanczos(Kf, Mf, lu, sigma: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """eigsh in shift-invert mode with the given factor, then one refinement step."""
    opinv = LinearOperator(Kf.shape, matvec=lu.solve, dtype=float)
    v0 = np.random.default_rng(12345).standard_normal(Kf.shape[0])
    try:
        lam, X = eigsh(Kf, k=count, M=Mf, sigma=sigma, which="LM", OPinv=opinv, v0=v0,
                       ncv=max(2 * count + 1, 20))
    except ArpackNoConvergence as exc:
        raise SolverError(f"rf: eigsh did not converge ({len(exc.eigenvalues)} of {count} modes)") from None
    except ArpackError as exc:
        raise SolverError(f"rf: ARPACK failed: {exc}") from None
    # one refinement step (shifted subspace iteration + Rayleigh-Ritz), as in the fem stage
    Y = lu.solve(np.asarray(Mf @ X))
    lam, Q = scipy.linalg.eigh(Y.T @ (Kf @ Y), Y.T @ (Mf @ Y))
    X = Y @ Q
    X /= np.sqrt(np.einsum("ik,ik->k", X, Mf @ X))
    return X, lam


def solve_tm0(mesh: CavityMesh | TM0System, count: int, end_closure: str = "electric",
              shift_hz: float | None = None) -> TM0Modes:
    """The ``count`` lowest TM0 modes of the vacuum mesh.

    Parameters
    ----------
    mesh : CavityMesh or TM0System
        Vacuum mesh from :func:`cavityrom.rf.mesh.mesh_vacuum` (boundaries ``axis``, ``wall``
        and, for an open contour, ``end_left``/``end_right``), or its assembled
        :func:`tm0_system` (to solve several closures on one assembly).
    count : int
        Number of modes (> 0).
    end_closure : {"electric", "magnetic"}
        Condition on the beam-pipe cuts: natural (electric wall) or H_phi = 0 (magnetic wall).
    shift_hz : float, optional
        Shift of the spectral transformation as a frequency: the ``count`` modes nearest to it.
        Default: the ``count`` lowest modes, about a shift started at the pillbox TM010
        frequency of the largest radius and lowered until the inertia of K − σM shows no mode
        below it.

    Returns
    -------
    TM0Modes

    Raises
    ------
    InputError
        Unknown ``end_closure`` (``rf.end_closure``), ``count`` < 1 or too large for the mesh.
    SolverError
        ARPACK did not converge or a backward error exceeds the fem stage's tolerance.
    """
    if end_closure not in END_CLOSURES:
        raise InputError("rf.end_closure", f"must be 'electric' or 'magnetic', got {end_closure!r}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError("rf.modes", f"must be an integer >= 1, got {count!r}")
    system = mesh if isinstance(mesh, TM0System) else tm0_system(mesh)
    basis, facets, K, M = system.basis, system.facets, system.K, system.M
    fixed = _dirichlet_dofs(basis, facets, end_closure)
    free = np.setdiff1d(np.arange(basis.N), fixed)
    if count >= free.size - 1:
        raise InputError("rf.modes", f"asks {count} modes of a mesh with {free.size} unknowns")
    Kf, Mf = K[free][:, free], M[free][:, free]
    # BLAS threads slow the many small vector operations of ARPACK down (2 cores: ~2x)
    with threadpool_limits(limits=1, user_api="blas"):
        lu, sigma = _shifted_factor(system, Kf, Mf, shift_hz)
        X, lam = _lanczos(Kf, Mf, lu, sigma, count)
    K_norm = float(abs(Kf).sum(axis=0).max())
    M_norm = float(abs(Mf).sum(axis=0).max())
    res = np.linalg.norm(Kf @ X - (Mf @ X) * lam, axis=0)
    res /= (K_norm + np.abs(lam) * M_norm) * np.linalg.norm(X, axis=0)
    if not np.all(res < RESIDUAL_TOL):
        raise SolverError(f"rf: backward error {res.max():.1e} > {RESIDUAL_TOL:.0e}")
    H = np.zeros((basis.N, count))
    H[free] = X
    freq = C0 * np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    logger.info("rf solve (%s ends): %d dofs, %d modes %.6g..%.6g MHz", end_closure, free.size,
                count, freq[0] / 1e6, freq[-1] / 1e6)
    return TM0Modes(freq, H, basis, system.skmesh, facets, system.mesh, end_closure, res, M)
