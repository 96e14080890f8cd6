"""Generalised eigen solve K φ = ω² M φ of one harmonic and one support.

Shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) about a small negative shift σ = −(2π·1 Hz)²:
K − σM is positive definite even with the free-free rigid-body modes present (σ = 0 would make
it singular), and the modes nearest the shift — the lowest ones — converge first. One
factorisation of K − σM on the free dofs (banded Cholesky after reverse Cuthill–McKee, or
SuperLU) serves the whole solve (passed as ``OPinv``) and one refinement step after it.

Free-free rigid-body modes are verified against, then replaced by, the exact rigid fields
(:func:`cavityrom.fem.supports.rigid_body_fields`), reported with frequency exactly 0; the
elastic modes are made exactly M-orthogonal to them. ``count`` counts elastic modes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigsh, splu

from ..errors import InputError, SolverError
from .supports import check_count, check_support, rigid_body_fields, rigid_mode_count
from .system import HarmonicSystem

__all__ = ["EigenSolution", "solve_modes", "RESIDUAL_TOL", "RIGID_SUBSPACE_TOL"]

#: largest accepted backward error ‖Kφ − λMφ‖ / ((‖K‖ + |λ|‖M‖)‖φ‖) of a returned mode
RESIDUAL_TOL = 1e-9
#: eigenvalues closer than this (relative) are treated as one degenerate cluster
DEGENERACY_GAP = 1e-7
#: the lowest free-free modes must lie in the exact rigid-body subspace to this M-norm distance
#: (an elastic mode is M-orthogonal to it, i.e. at distance 1)
RIGID_SUBSPACE_TOL = 1e-3


class EigenSolution(NamedTuple):
    """Modes of one (harmonic, support) pair, rigid ones first, ascending frequency.

    ``shapes`` are full-length dof vectors (zeros on clamped dofs), mass-normalised
    (φᵀMφ = 1), with the largest entry positive.
    """

    frequencies_hz: np.ndarray  # (k,)
    shapes: np.ndarray          # (ndof, k)
    rigid: np.ndarray           # (k,) bool
    residuals: np.ndarray       # (k,) backward error ‖Kφ − λMφ‖ / ((‖K‖ + |λ|‖M‖)‖φ‖), checked
    eigenvalues: np.ndarray     # (k,) ω² (rad²/s²)
    relative_residuals: np.ndarray  # (k,) ‖Kφ − λMφ‖ / ‖Kφ‖ (NaN for rigid modes), information


class _BandedCholesky:
    """Cholesky factor of an SPD matrix in banded storage after reverse Cuthill–McKee ordering.

    The r-z section of a cavity wall is a long thin strip, so RCM gives a tiny bandwidth
    (about 60 at 54 k unknowns) and LAPACK's banded Cholesky (dpbtrf/dpbtrs) factors and solves
    faster than a general sparse LU with half its memory.
    """

    def __init__(self, Ap: sp.coo_matrix, perm: np.ndarray, bandwidth: int):
        """``Ap``: the matrix with rows and columns already in the order ``perm``."""
        low = Ap.row >= Ap.col
        ab = np.zeros((bandwidth + 1, Ap.shape[0]))
        ab[(Ap.row - Ap.col)[low], Ap.col[low]] = Ap.data[low]
        self.factor = scipy.linalg.cholesky_banded(ab, lower=True, check_finite=False)
        self.perm = perm

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = np.empty_like(b, dtype=float)
        x[self.perm] = scipy.linalg.cho_solve_banded((self.factor, True), b[self.perm],
                                                     check_finite=False)
        return x


#: use the banded Cholesky when the RCM bandwidth is at most this (else sparse LU)
MAX_BANDWIDTH = 400


def _factorise(A: sp.spmatrix):
    """Factor K − σM: banded Cholesky when the RCM ordering makes the band narrow and the
    matrix is positive definite (σ below the lowest eigenvalue), else SuperLU. Both have
    ``.solve(b)``."""
    A = sp.csr_matrix(A)
    perm = reverse_cuthill_mckee(A, symmetric_mode=True)
    Ap = sp.coo_matrix(A[perm][:, perm])
    bandwidth = int(np.max(np.abs(Ap.row - Ap.col))) if Ap.nnz else 0
    if bandwidth <= MAX_BANDWIDTH:
        try:
            return _BandedCholesky(Ap, perm, bandwidth)
        except np.linalg.LinAlgError:
            pass  # indefinite (a positive shift above the lowest mode): LU handles it
    return splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                options={"SymmetricMode": True})


def _refine(lu, K: sp.spmatrix, M: sp.spmatrix, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step of shifted subspace iteration plus Rayleigh-Ritz on the converged Ritz vectors.

    Lanczos vectors are accurate relative to the operator (K − σM)⁻¹M, so their error is rich
    in stiff (high-frequency) components that dominate ‖Kφ − λMφ‖ / ‖Kφ‖ on fine meshes. One
    more solve with the same factor damps those by (λ − σ)/(λ_high − σ) at the cost of one
    triangular solve per mode.
    """
    Y = lu.solve(np.asarray(M @ X))
    lam, Q = scipy.linalg.eigh(Y.T @ (K @ Y), Y.T @ (M @ Y))
    return lam, Y @ Q


def solve_modes(
    system: HarmonicSystem,
    bc: str,
    count: int,
    shift_hz: float = -1.0,
    tol: float = 0.0,
    maxiter: int | None = None,
) -> EigenSolution:
    """Lowest ``count`` elastic modes (plus the rigid ones) of ``system`` under support ``bc``.

    Parameters
    ----------
    system : HarmonicSystem
        K and M of one harmonic (from :func:`assemble`).
    bc : str
        ``free-free``, ``fixed-free``, ``mid-fixed`` or ``fixed-fixed``.
    count : int
        Elastic modes wanted (> 0). Free-free adds the 2 rigid modes at n = 0 and n = 1.
    shift_hz : float
        Shift of the spectral transformation, σ = sign(shift_hz)·(2π shift_hz)² (default −1 Hz).
    tol, maxiter
        Passed to ``eigsh`` (tol = 0: machine precision).

    Returns
    -------
    EigenSolution
        ``(frequencies_hz, shapes, rigid, residuals, eigenvalues, relative_residuals)``,
        rigid modes first.

    Raises
    ------
    InputError
        Unknown support, ``count <= 0``, or more modes asked than the mesh has.
    SolverError
        ARPACK did not converge, the factorisation failed, a backward error exceeds
        :data:`RESIDUAL_TOL`, or the lowest free-free modes are not the rigid-body motions.

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem import assemble, tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 0.5, n_radial=1, n_axial=40)
    >>> sol = solve_modes(assemble(mesh, facets, default_config().material, 0), "free-free", 3)
    >>> int(sol.rigid.sum()), sol.shapes.shape[1]
    (2, 5)
    """
    check_support(bc)
    count = check_count(count)
    n_rigid = rigid_mode_count(bc, system.harmonic)
    k = count + n_rigid
    free = system.free_dofs(bc)
    if k >= free.size - 1:
        raise InputError("count", f"asks {k} modes of a system with only {free.size} free "
                                  "unknowns; refine the mesh or ask fewer")
    if free.size == system.ndof:   # free-free: no slicing
        K, M = system.K, system.M
    else:
        K, M = system.K[free][:, free], system.M[free][:, free]
    sigma = float(np.sign(shift_hz) * (2 * np.pi * shift_hz) ** 2)
    try:
        lu = _factorise(K - sigma * M)
        opinv = LinearOperator(K.shape, matvec=lu.solve, dtype=float)
    except RuntimeError as exc:  # singular factor: a body with an unsupported mechanism
        raise SolverError(f"harmonic {system.harmonic}, {bc}: K − σM is singular ({exc})") from None
    v0 = np.random.default_rng(12345).standard_normal(free.size)
    try:
        lam, Xf = eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=opinv, tol=tol,
                        maxiter=maxiter, v0=v0)
    except ArpackNoConvergence as exc:
        raise SolverError(
            f"harmonic {system.harmonic}, {bc}: eigsh did not converge "
            f"({len(exc.eigenvalues)} of {k} modes); try a smaller count or another shift_hz"
        ) from None
    except ArpackError as exc:
        raise SolverError(f"harmonic {system.harmonic}, {bc}: ARPACK failed: {exc}") from None
    lam, Xf = _refine(lu, K, M, Xf)
    # mass-normalise explicitly and fix the sign (largest entry positive)
    Xf = Xf / np.sqrt(np.einsum("ik,ik->k", Xf, M @ Xf))
    rigid = np.arange(k) < n_rigid
    if n_rigid:
        # The rigid modes are known exactly (P2 interpolates the linear rigid fields). Their
        # eigenvalues are zero only to round-off, ε·‖K‖/‖M‖ ~ 1e-3 rad²/s², which no ratio test
        # can tell from a very low elastic mode; so the lowest computed modes are *verified* to
        # lie in the exact rigid subspace and then replaced by its M-orthonormal basis.
        R = rigid_body_fields(system)[free]
        R = R @ np.linalg.inv(np.linalg.cholesky(R.T @ (M @ R))).T     # RᵀMR = I
        C = R.T @ (M @ Xf[:, :n_rigid])
        off = Xf[:, :n_rigid] - R @ C
        distance = np.sqrt(np.max(np.einsum("ik,ik->k", off, M @ off)))
        if not distance < RIGID_SUBSPACE_TOL:
            raise SolverError(
                f"harmonic {system.harmonic}, {bc}: the {n_rigid} lowest modes are not the "
                f"rigid-body motions (M-distance {distance:.1e}); the mesh is inconsistent")
        # separate by axial kinetic energy (n = 0: axial translation, then rotation about the
        # axis; n = 1: rotation about the centre of mass, then lateral translation)
        Xf[:, :n_rigid] = _rotate_by(R, _component_mass(system, free, M, "z"))
        lam[:n_rigid] = 0.0
        # keep the elastic modes exactly M-orthogonal to the exact rigid ones
        E_el = Xf[:, n_rigid:] - R @ (R.T @ (M @ Xf[:, n_rigid:]))
        Xf[:, n_rigid:] = E_el / np.sqrt(np.einsum("ik,ik->k", E_el, M @ E_el))
    if system.harmonic == 0:
        # torsion (U_θ) and the r-z motion are uncoupled at n = 0: split coincident pairs
        for group in _clusters(lam, DEGENERACY_GAP):
            if group.size > 1 and not rigid[group[0]]:
                Xf[:, group] = _rotate_by(Xf[:, group], _component_mass(system, free, M, "theta"))
    idx = np.argmax(np.abs(Xf), axis=0)
    Xf = Xf * np.sign(Xf[idx, np.arange(k)])
    KX, MX = K @ Xf, M @ Xf
    # Check: the normwise backward error η = ‖Kφ − λMφ‖ / ((‖K‖ + |λ|‖M‖) ‖φ‖) (Tisseur 2000),
    # ‖·‖ of a matrix estimated by its largest absolute column sum. The plain relative residual
    # ‖Kφ − λMφ‖ / ‖Kφ‖ is kept for information only: Kφ = λMφ is tiny for the lowest modes,
    # so that ratio is bounded below by round-off, ≈ ε·λ_max/λ (1e-6..1e-4 for a 9 Hz
    # cantilever mode on a fine mesh), whatever the accuracy of φ.
    K_norm = float(abs(K).sum(axis=0).max())
    M_norm = float(abs(M).sum(axis=0).max())
    res_norm = np.linalg.norm(KX - MX * lam, axis=0)
    residuals = res_norm / ((K_norm + np.abs(lam) * M_norm) * np.linalg.norm(Xf, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(rigid, np.nan, res_norm / np.linalg.norm(KX, axis=0))
    bad = np.flatnonzero(~(residuals < RESIDUAL_TOL))
    if bad.size:
        raise SolverError(
            f"harmonic {system.harmonic}, {bc}: mode {int(bad[0]) + 1} has backward error "
            f"{residuals[bad[0]]:.2e} > {RESIDUAL_TOL:.0e}; the eigen solve is not "
            "trustworthy"
        )
    shapes = np.zeros((system.ndof, k))
    shapes[free] = Xf
    frequencies = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    frequencies[rigid] = 0.0
    return EigenSolution(frequencies, shapes, rigid, residuals, lam, relative)


def _component_mass(system: HarmonicSystem, free: np.ndarray, M: sp.spmatrix,
                    component: str) -> sp.spmatrix:
    """The mass matrix ``M`` on the free dofs restricted to one displacement component."""
    D = sp.diags(np.isin(free, system.component_dofs[component]).astype(float))
    return D @ M @ D


def _rotate_by(X: np.ndarray, Mc: sp.spmatrix) -> np.ndarray:
    """Orthogonal rotation of an M-orthonormal block X that diagonalises Xᵀ Mc X (largest first).

    Used inside a degenerate eigenvalue cluster, where ARPACK returns an arbitrary orthonormal
    basis: the rotation keeps M-orthonormality and the eigenvalue and splits the cluster by the
    kinetic energy of one component.
    """
    E = X.T @ (Mc @ X)
    _, Q = np.linalg.eigh(0.5 * (E + E.T))
    return X @ Q[:, ::-1]


def _clusters(lam: np.ndarray, rel_gap: float) -> list[np.ndarray]:
    """Groups of consecutive (sorted) eigenvalues closer than rel_gap·max(|λ|, 1)."""
    groups, current = [], [0]
    for i in range(1, lam.size):
        if abs(lam[i] - lam[i - 1]) <= rel_gap * max(abs(lam[i]), 1.0):
            current.append(i)
        else:
            groups.append(np.array(current))
            current = [i]
    groups.append(np.array(current))
    return groups
