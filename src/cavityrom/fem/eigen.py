"""Generalised eigen solve K φ = ω² M φ of one harmonic and one support.

Shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) about a small negative shift σ = −(2π·1 Hz)²:
K − σM is positive definite even with the free-free rigid-body modes present (σ = 0 would make
it singular), and the modes nearest the shift — the lowest ones — converge first. One
factorisation of K − σM on the free dofs (banded Cholesky after reverse Cuthill–McKee, or
SuperLU) serves the whole solve (passed as ``OPinv``) and one refinement step after it.

Free-free rigid-body modes are verified against, then replaced by, the exact rigid fields
(:func:`cavityrom.fem.supports.rigid_body_fields`), reported with frequency exactly 0; the
elastic modes are made exactly M-orthogonal to them. ``count`` counts elastic modes.

The reported ω² of each elastic mode is its Rayleigh quotient with the strain energy summed as
non-negative terms (eq. 1 of :mod:`cavityrom.fem.energy`) over φᵀMφ: the K-based Ritz value
cancels to about ε‖K‖‖φ‖² (1e-7 relative for the default cavity's 5.6 Hz bending mode, across
solver paths), the energy sum does not (1e-14). The modes are ordered by that reported ω²
(a stable sort: exact ties keep the order of the Ritz values, inside an n = 0 degenerate
cluster that of the torsional split).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigsh

from ..errors import InputError, SolverError
from ..linalg import RESIDUAL_TOL, BandedPattern, band_ordering, factorise, single_threaded_blas
from .supports import check_count, check_support, rigid_body_fields, rigid_mode_count
from .system import HarmonicSystem

__all__ = ["EigenSolution", "solve_modes", "SupportOperators", "support_operators", "plan_support",
           "RESIDUAL_TOL", "RIGID_SUBSPACE_TOL"]

#: eigenvalues closer than this (relative) are treated as one degenerate cluster
DEGENERACY_GAP = 1e-7
#: the strain-energy quotient of a mode and its Ritz value from K may differ by this (relative)
#: plus ENERGY_MATCH_FLOOR·ε‖K‖‖φ‖²/φᵀMφ, the Ritz value's round-off; more means a K that its
#: strain operator does not describe (:func:`_energy_quotient`)
ENERGY_MATCH_RTOL = 1e-6
ENERGY_MATCH_FLOOR = 100.0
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
    eigenvalues: np.ndarray     # (k,) ω² (rad²/s²): strain energy / φᵀMφ, 0 for rigid modes
    relative_residuals: np.ndarray  # (k,) ‖Kφ − λMφ‖ / ‖Kφ‖ (NaN for rigid modes), information


class _Slice:
    """Rows and columns ``free`` (in that order) of every CSR matrix on one pattern: the data
    positions kept and the sliced pattern, computed once by slicing a matrix of entry numbers
    (SciPy's C++ indexing), so each later slice is one gather of the data."""

    def __init__(self, A: sp.csr_matrix, free: np.ndarray):
        numbers = sp.csr_matrix((np.arange(A.nnz, dtype=float), A.indices, A.indptr),
                                shape=A.shape)
        B = numbers[free][:, free]
        B.sort_indices()
        self.take = B.data.astype(np.int64)
        self.indices, self.indptr = B.indices, B.indptr
        self.full_indptr = A.indptr.copy()
        self.shape = B.shape

    def fits(self, A: sp.csr_matrix) -> bool:
        return np.array_equal(A.indptr, self.full_indptr)

    def __call__(self, A: sp.csr_matrix) -> sp.csr_matrix:
        B = sp.csr_matrix((A.data[self.take], self.indices, self.indptr), shape=self.shape)
        B.has_canonical_format = True
        return B


class _SupportPlan:
    """Pattern work of one support, shared by every harmonic of one mesh: the free dofs in
    reverse Cuthill–McKee order (so K − σM is banded as it stands), the K and M slices in that
    order, where M's entries sit in K's pattern, and the band map of K − σM.

    The ordering (:func:`band_ordering`) is computed on the free dofs' own graph.
    """

    def __init__(self, K: sp.csr_matrix, M: sp.csr_matrix, free: np.ndarray):
        self.free = free[band_ordering(K[free][:, free])]
        self.k_slice, self.m_slice = _Slice(K, self.free), _Slice(M, self.free)
        kk = self.k_slice.indptr, self.k_slice.indices
        mk = self.m_slice.indptr, self.m_slice.indices
        n = free.size
        key_k = np.repeat(np.arange(n, dtype=np.int64), np.diff(kk[0])) * n + kk[1]
        key_m = np.repeat(np.arange(n, dtype=np.int64), np.diff(mk[0])) * n + mk[1]
        pos = np.searchsorted(key_k, key_m)
        pos[pos >= key_k.size] = 0
        self.m_in_k = pos if np.array_equal(key_k[pos], key_m) else None
        self.band = BandedPattern(sp.csr_matrix((np.ones(key_k.size), kk[1], kk[0]), shape=(n, n)),
                                  reorder=False)

    def fits(self, K, M) -> bool:
        return self.k_slice.fits(K) and self.m_slice.fits(M)


class SupportOperators:
    """K and M of one harmonic restricted to the free dofs of one support, with their norms;
    built once per (system, support) by :func:`support_operators` and reused by every solve."""

    def __init__(self, system: HarmonicSystem, bc: str):
        K, M = _canonical(system.K), _canonical(system.M)
        plan_support(system, bc)
        self.plan = plan = system._dof_cache[("support plan", bc, K.nnz, M.nnz)]
        self.free = plan.free        # in band order
        self.K, self.M = plan.k_slice(K), plan.m_slice(M)
        # ‖·‖ of a matrix estimated by its largest absolute column sum (symmetric: row sum)
        self.K_norm = float(np.abs(self.K).sum(axis=1).max())
        self.M_norm = float(np.abs(self.M).sum(axis=1).max())

    def shifted(self, sigma: float) -> sp.csr_matrix:
        """K − σM on the free dofs (on K's pattern when M's lies inside it)."""
        if self.plan.m_in_k is None:
            return sp.csr_matrix(self.K - sigma * self.M)
        data = self.K.data.copy()
        data[self.plan.m_in_k] -= sigma * self.M.data
        A = sp.csr_matrix((data, self.K.indices, self.K.indptr), shape=self.K.shape)
        A.has_canonical_format = True
        return A

    def factor(self, sigma: float):
        """:func:`factorise` of K − σM, reusing the support's band map."""
        return factorise(self.shifted(sigma), self.plan.band)


def _canonical(A: sp.spmatrix) -> sp.csr_matrix:
    """CSR with sorted indices and no duplicates (a copy only when A is not so already)."""
    A = sp.csr_matrix(A)
    if not A.has_canonical_format:
        A = A.copy()
        A.sum_duplicates()
    return A


def plan_support(system: HarmonicSystem, bc: str) -> None:
    """Build (once) the slicing and band map of support ``bc``, shared by every harmonic of the
    same :class:`~cavityrom.fem.system.FourierOperators`; call before solving in threads."""
    K, M = _canonical(system.K), _canonical(system.M)
    key = ("support plan", check_support(bc), K.nnz, M.nnz)
    plan = system._dof_cache.get(key)
    if plan is None or not plan.fits(K, M):
        system._dof_cache[key] = _SupportPlan(K, M, system.free_dofs(bc))




def support_operators(system: HarmonicSystem, bc: str) -> SupportOperators:
    """:class:`SupportOperators` of ``system`` under support ``bc``: slicing and band map are
    planned once per mesh and support (shared by the harmonics of one
    :class:`~cavityrom.fem.system.FourierOperators`), the values taken per call."""
    return SupportOperators(system, check_support(bc))


#: Lanczos stops when every wanted Ritz pair of (K − σM)⁻¹M has a residual estimate below this
#: (relative to its Ritz value); the refinement step and the backward-error check follow
LANCZOS_TOL = 1e-11


def _lanczos(solve, M: sp.spmatrix, v0: np.ndarray, k: int, max_dim: int,
             tol: float = LANCZOS_TOL) -> np.ndarray | None:
    """Shift-invert Lanczos for the k largest θ of OP = (K − σM)⁻¹M in the M inner product.

    OP is self-adjoint in ⟨x, y⟩ = xᵀMy, so Lanczos builds an M-orthonormal basis Q with
    QᵀM OP Q = T tridiagonal. Full re-orthogonalisation keeps Q orthonormal to round-off: the
    three-term part (α_j q_j + β_{j−1} q_{j−1}) is removed first, then one classical Gram–Schmidt
    pass against all of Q, repeated only when it cancels more than 1/√2 of the norm
    (Daniel–Gragg–Kaufman–Stewart; measured: never on the TESLA Table 2 set), so no restart is needed: the basis grows, one solve with the factor and one
    product with M per step, until the k largest Ritz values θ of T have residual estimates
    β_m |s_m| ≤ tol·θ (the last row of T's eigenvectors). Storing MQ makes every M-inner
    product a plain dot product.

    Returns
    -------
    X or None
        M-orthonormal Ritz vectors of the k largest θ, or None when ``max_dim`` steps do not
        converge (the caller falls back to ARPACK).

    Notes
    -----
    OP X is also available from the recurrence (OP Q = Q H + β q eᵀ) without another solve,
    but its round-off is not smoothed by the solve: measured backward errors 1e-12 against
    1e-17 with the explicit refinement step (:func:`_refine`), which is kept.
    """
    n = v0.size
    m = min(max_dim, n - 1)
    Q = np.empty((n, m + 1), order="F")
    MQ = np.empty((n, m + 1), order="F")
    H = np.zeros((m + 1, m))
    w = solve(M @ v0)                      # start in the range of OP (kills null-space noise)
    Mw = M @ w
    b = np.sqrt(w @ Mw)
    Q[:, 0], MQ[:, 0] = w / b, Mw / b
    check = max(k, 8)                      # first convergence test
    for j in range(m):
        w = solve(MQ[:, j])
        h = np.zeros(j + 1)
        lo = max(j - 1, 0)                 # the three-term part first: α_j q_j + β_{j-1} q_{j-1}
        h_local = MQ[:, lo:j + 1].T @ w
        w -= Q[:, lo:j + 1] @ h_local
        h[lo:] = h_local
        h2 = MQ[:, :j + 1].T @ w           # full pass on what the recurrence leaves
        w -= Q[:, :j + 1] @ h2
        h += h2
        Mw = M @ w
        b2 = max(w @ Mw, 0.0)
        if b2 < 0.5 * (h2 @ h2 + b2):      # it cancelled more than 1/√2: once more (DGKS)
            h3 = MQ[:, :j + 1].T @ w
            w -= Q[:, :j + 1] @ h3
            h += h3
            Mw = M @ w
            b2 = max(w @ Mw, 0.0)
        H[:j + 1, j] = h
        H[j + 1, j] = beta = np.sqrt(b2)
        if j + 1 >= check or beta == 0.0:
            d = np.diagonal(H)[:j + 1]
            theta, S = scipy.linalg.eigh_tridiagonal(d, np.diagonal(H, -1)[:j], check_finite=False)
            top = np.argsort(theta)[::-1][:k]
            if top.size == k and np.all(beta * np.abs(S[j, top]) <= tol * np.abs(theta[top])):
                return Q[:, :j + 1] @ S[:, top]
            check = j + 2
        if beta == 0.0:                    # invariant subspace without k converged pairs
            return None
        Q[:, j + 1], MQ[:, j + 1] = w / beta, Mw / beta
    return None


def _rayleigh_ritz(K: sp.spmatrix, M: sp.spmatrix, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of (YᵀKY, YᵀMY): ascending λ and the M-orthonormal vectors Y Q."""
    KY, MY = K @ Y, M @ Y
    lam, Q = scipy.linalg.eigh(Y.T @ KY, Y.T @ MY)
    return lam, Y @ Q


def _refine(lu, K: sp.spmatrix, M: sp.spmatrix, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step of shifted subspace iteration plus Rayleigh-Ritz on the converged Ritz vectors.

    Lanczos vectors are accurate relative to the operator (K − σM)⁻¹M, so their error is rich
    in stiff (high-frequency) components that dominate ‖Kφ − λMφ‖ / ‖Kφ‖ on fine meshes. One
    more solve with the same factor damps those by (λ − σ)/(λ_high − σ) at the cost of one
    triangular solve per mode.
    """
    return _rayleigh_ritz(K, M, lu.solve(np.asarray(M @ X)))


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
    ops = support_operators(system, bc)
    K, M, free = ops.K, ops.M, ops.free   # free dofs in band order
    if k >= free.size - 1:
        raise InputError("modes.count", f"asks {k} modes of a system with only {free.size} free "
                                  "unknowns; refine the mesh or ask fewer")
    sigma = float(np.sign(shift_hz) * (2 * np.pi * shift_hz) ** 2)
    try:
        lu = ops.factor(sigma)
    except RuntimeError as exc:  # singular factor: a body with an unsupported mechanism
        raise SolverError(f"harmonic {system.harmonic}, {bc}: K − σM is singular ({exc})") from None
    v0 = np.random.default_rng(12345).standard_normal(free.size)
    found = None
    if tol == 0.0 and maxiter is None:
        with single_threaded_blas():
            found = _lanczos(lu.solve, M, v0, k, max_dim=max(4 * k, k + 60))
    if found is not None:
        lam, Xf = _refine(lu, K, M, found)
    else:  # ARPACK's implicitly restarted Lanczos with the same factor
        opinv = LinearOperator(K.shape, matvec=lu.solve, dtype=float)
        try:
            with single_threaded_blas():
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
    # sign: largest entry positive, the first one in dof order on ties (free is in band order)
    order = np.argsort(free)
    first = order[np.argmax(np.abs(Xf[order]), axis=0)]
    Xf = Xf * np.sign(Xf[first, np.arange(k)])
    KX, MX = K @ Xf, M @ Xf
    shapes = np.zeros((system.ndof, k))
    shapes[free] = Xf
    lam = _energy_quotient(system, shapes, Xf, MX, lam, rigid, ops)
    # the modes in the order of the reported frequencies (stable: rigid ones first, exact ties
    # as solved); the Ritz values' round-off can order the two of a near-degenerate pair the
    # other way, and their order must not depend on the solver path
    perm = np.argsort(lam, kind="stable")
    if np.any(perm != np.arange(k)):
        lam, Xf, shapes, KX, MX = lam[perm], Xf[:, perm], shapes[:, perm], KX[:, perm], MX[:, perm]
    # Check: the normwise backward error η = ‖Kφ − λMφ‖ / ((‖K‖ + |λ|‖M‖) ‖φ‖) (Tisseur 2000),
    # ‖·‖ of a matrix estimated by its largest absolute column sum. The plain relative residual
    # ‖Kφ − λMφ‖ / ‖Kφ‖ is kept for information only: Kφ = λMφ is tiny for the lowest modes,
    # so that ratio is bounded below by round-off, ≈ ε·λ_max/λ (1e-6..1e-4 for a 9 Hz
    # cantilever mode on a fine mesh), whatever the accuracy of φ.
    K_norm, M_norm = ops.K_norm, ops.M_norm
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
    frequencies = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    frequencies[rigid] = 0.0
    return EigenSolution(frequencies, shapes, rigid, residuals, lam, relative)


def _energy_quotient(system: HarmonicSystem, shapes: np.ndarray, X: np.ndarray, MX: np.ndarray,
                     ritz: np.ndarray, rigid: np.ndarray, ops: SupportOperators) -> np.ndarray:
    """ω² = φᵀKφ / φᵀMφ of each mode, the numerator summed as non-negative terms.

    The numerator is :meth:`HarmonicSystem.stiffness_energy` (eq. 1 of
    :mod:`cavityrom.fem.energy`): fixed to a few ε of itself, where the Ritz value ``ritz``
    (from K) is fixed only to about ε‖K‖‖φ‖² (1e-7 relative for the lowest modes of the default
    cavity). The denominator is φᵀMφ (end masses included), which does not cancel: M is well
    conditioned. ``shapes`` are the full-length modes, ``X`` and ``MX`` their free part and M
    times it. Rigid modes keep ω² = 0 (their energy is not evaluated). A system without a strain
    operator keeps ``ritz``.

    Raises
    ------
    SolverError
        When the two differ by more than :data:`ENERGY_MATCH_RTOL` plus
        :data:`ENERGY_MATCH_FLOOR` times ε‖K‖‖φ‖² / φᵀMφ: the system's K is not the one its
        strain operator and springs describe.
    """
    if system.strain_operator is None:
        return ritz
    elastic = np.flatnonzero(~rigid)
    mass = np.einsum("ik,ik->k", X, MX)
    lam = np.zeros_like(ritz)
    lam[elastic] = system.stiffness_energy(shapes[:, elastic]) / mass[elastic]
    floor = ENERGY_MATCH_FLOOR * np.finfo(float).eps * ops.K_norm * np.einsum("ik,ik->k", X, X)
    bad = np.flatnonzero(~rigid & ~(np.abs(lam - ritz) <= ENERGY_MATCH_RTOL * np.abs(ritz)
                                    + floor / mass))
    if bad.size:
        i = int(bad[0])
        raise SolverError(
            f"harmonic {system.harmonic}: mode {i + 1}'s strain energy gives ω² = {lam[i]:.6e}, "
            f"K gives {ritz[i]:.6e}; the system's K is not the sum of its strain operator and "
            "springs")
    return lam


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
