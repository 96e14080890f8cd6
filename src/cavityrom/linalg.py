"""Sparse symmetric factorisation for the shift-invert solves of every stage: a fill-reducing
band ordering, LAPACK's banded Cholesky (dpbtrf/dpbtrs, called without the GIL) when the band is
narrow and the matrix positive definite, SciPy's SuperLU otherwise; and a context manager that
pins BLAS to one thread.

A leaf module: the mechanical (:mod:`cavityrom.fem`), RF (:mod:`cavityrom.rf`) and ROM
(:mod:`cavityrom.rom`) solves share it without importing each other.
"""

from __future__ import annotations

import ctypes

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import splu

__all__ = ["factorise", "BandedPattern", "BandedCholesky", "band_ordering", "single_threaded_blas",
           "MAX_BANDWIDTH", "RESIDUAL_TOL"]

#: largest accepted backward error ‖Kφ − λMφ‖ / ((‖K‖ + |λ|‖M‖)‖φ‖) of a returned eigenpair
#: (mechanical and RF solves alike)
RESIDUAL_TOL = 1e-9

_BLAS = None


def _bandwidth(A: sp.csr_matrix, order: np.ndarray) -> int:
    position = np.empty_like(order)
    position[order] = np.arange(order.size)
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    return int(np.max(np.abs(position[rows] - position[A.indices]))) if A.nnz else 0


def band_ordering(A: sp.csr_matrix) -> np.ndarray:
    """A fill-reducing ordering for a banded factor: the narrower of SciPy's reverse
    Cuthill–McKee and a breadth-first ordering from a pseudo-peripheral node.

    SciPy's RCM starts at a node of least degree, which on a thin wall may lie anywhere
    (measured bandwidths 79..98 on the free TESLA wall, 37..56 once an end is clamped); two
    breadth-first sweeps find a node at one end of the wall, and the levels from there follow
    the wall (each connected component separately, in the order of their first node).

    ``A``'s sparsity pattern must be symmetric (as that of every K − σM): the sweeps then walk
    the graph as a directed one, which visits the nodes in the same order as the undirected walk
    without building the transposed graph each time.
    """
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    A = sp.csr_matrix(A)
    graph = sp.csr_matrix((np.ones(A.nnz), A.indices, A.indptr), shape=A.shape)  # the pattern
    best = reverse_cuthill_mckee(graph, symmetric_mode=True)
    width = _bandwidth(A, best)
    ncomp, labels = connected_components(graph, directed=False)
    by_label = np.argsort(labels, kind="stable")
    firsts = by_label[np.searchsorted(labels[by_label], np.arange(ncomp))]
    parts = []
    for start in map(int, firsts):
        for _ in range(2):   # go to the far end twice: a pseudo-peripheral start
            start = int(breadth_first_order(graph, start, directed=True,
                                            return_predecessors=False)[-1])
        parts.append(breadth_first_order(graph, start, directed=True, return_predecessors=False))
    bfs = np.concatenate(parts)
    if _bandwidth(A, bfs) < width:
        best = bfs
    return best


class BandedPattern:
    """Reverse Cuthill–McKee ordering of a sparsity pattern and the map of its entries into
    LAPACK lower band storage, computed once and reused by every matrix on that pattern.

    The r-z section of a cavity wall is a long thin strip, so RCM gives a tiny bandwidth (about
    60 at 54 k unknowns) and LAPACK's banded Cholesky (dpbtrf/dpbtrs) factors and solves faster
    than a general sparse LU with half its memory.
    """

    def __init__(self, A: sp.csr_matrix, reorder: bool = True):
        A = sp.csr_matrix(A)
        self.shape = A.shape
        rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
        if reorder:
            self.perm = band_ordering(A).astype(np.int64)
            inverse = np.empty_like(self.perm)
            inverse[self.perm] = np.arange(self.perm.size)
            pr, pc = inverse[rows], inverse[A.indices]      # permuted row and column of each entry
        else:   # A is in band order already
            self.perm, pr, pc = None, rows, A.indices.astype(np.int64)
        self.bandwidth = int(np.max(np.abs(pr - pc))) if A.nnz else 0
        self._low = np.flatnonzero(pr >= pc)               # stored entries in the lower band
        # LAPACK lower band storage, column-major ab(bandwidth + 1, n): (i, j) at (i − j, j)
        self._flat = pc[self._low] * (self.bandwidth + 1) + (pr - pc)[self._low]
        self._indptr, self._indices = A.indptr, A.indices

    def same_pattern(self, A: sp.csr_matrix) -> bool:
        return (A.shape == self.shape and A.indptr is self._indptr and A.indices is self._indices) \
            or (A.shape == self.shape and np.array_equal(A.indptr, self._indptr)
                and np.array_equal(A.indices, self._indices))

    def cholesky(self, data: np.ndarray) -> "BandedCholesky":
        """Banded Cholesky of the matrix with CSR ``data`` on this pattern (LinAlgError if not
        positive definite)."""
        ab = np.zeros((self.bandwidth + 1) * self.shape[0])
        ab[self._flat] = data[self._low]   # each (i, j) appears once in a canonical CSR
        return BandedCholesky(ab.reshape(self.shape[0], self.bandwidth + 1).T, self.perm)


def _lapack(name: str, *argtypes):
    """A LAPACK routine of SciPy's own library through :mod:`scipy.linalg.cython_lapack`'s C API,
    called by :mod:`ctypes`, which releases the GIL for the call (SciPy's f2py wrappers of
    dpbtrf/dpbtrs hold it, so threads could not overlap the solves)."""
    from scipy.linalg import cython_lapack

    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype = ctypes.c_char_p
    api.PyCapsule_GetName.argtypes = [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    capsule = cython_lapack.__pyx_capi__[name]
    pointer = api.PyCapsule_GetPointer(capsule, api.PyCapsule_GetName(capsule))
    return ctypes.CFUNCTYPE(None, *argtypes)(pointer)


_INT = ctypes.POINTER(ctypes.c_int)
_CHAR = ctypes.c_char_p
_PTR = ctypes.c_void_p
#: dpbtrf(uplo, n, kd, ab, ldab, info) and dpbtrs(uplo, n, kd, nrhs, ab, ldab, b, ldb, info)
_DPBTRF = _lapack("dpbtrf", _CHAR, _INT, _INT, _PTR, _INT, _INT)
_DPBTRS = _lapack("dpbtrs", _CHAR, _INT, _INT, _INT, _PTR, _INT, _PTR, _INT, _INT)
#: dtbtrs(uplo, trans, diag, n, kd, nrhs, ab, ldab, b, ldb, info)
_DTBTRS = _lapack("dtbtrs", _CHAR, _CHAR, _CHAR, _INT, _INT, _INT, _PTR, _INT, _PTR, _INT, _INT)


def _ref(value: int):
    return ctypes.byref(ctypes.c_int(value))


class BandedCholesky:
    """L Lᵀ = P A Pᵀ in LAPACK lower band storage (dpbtrf); :meth:`solve` (dpbtrs) takes
    vectors or blocks and runs without the GIL.

    Parameters
    ----------
    ab : (bandwidth + 1, n) Fortran-ordered array
        Lower band of P A Pᵀ, overwritten by the factor.
    perm : array or None
        The ordering P (None: A is in band order already).
    """

    def __init__(self, ab: np.ndarray, perm: np.ndarray | None):
        self.factor = np.asfortranarray(ab)
        self.perm = perm
        self.kd, self.n = self.factor.shape[0] - 1, self.factor.shape[1]
        info = ctypes.c_int(0)
        _DPBTRF(b"L", _ref(self.n), _ref(self.kd), self.factor.ctypes.data, _ref(self.kd + 1),
                ctypes.byref(info))
        if info.value != 0:
            raise np.linalg.LinAlgError(f"dpbtrf: info = {info.value} (not positive definite)")

    def solve(self, b: np.ndarray) -> np.ndarray:
        """A⁻¹ b for b of shape (n,) or (n, k) (one dpbtrs call for the block)."""
        b = np.asarray(b, dtype=float)
        x = np.array(b if self.perm is None else b[self.perm], order="F", copy=True)
        info = ctypes.c_int(0)
        _DPBTRS(b"L", _ref(self.n), _ref(self.kd), _ref(1 if x.ndim == 1 else x.shape[1]),
                self.factor.ctypes.data, _ref(self.kd + 1), x.ctypes.data, _ref(self.n),
                ctypes.byref(info))
        if self.perm is None:
            return x
        out = np.empty_like(x)
        out[self.perm] = x
        return out

    def whitened_rows(self, omega: np.ndarray) -> np.ndarray:
        """Ω L⁻¹ P for rows Ω (k, n): with W this, ‖W b‖² = (Ω z)ᵀ(Ω z) for z = L⁻¹Pb, whose
        norm is bᵀA⁻¹b, so a Gaussian Ω sketches the dual norm (dtbtrs on Lᵀ)."""
        z = np.array(np.asarray(omega, dtype=float).T, order="F", copy=True)
        info = ctypes.c_int(0)
        _DTBTRS(b"L", b"T", b"N", _ref(self.n), _ref(self.kd), _ref(z.shape[1]),
                self.factor.ctypes.data, _ref(self.kd + 1), z.ctypes.data, _ref(self.n),
                ctypes.byref(info))
        if info.value != 0:
            raise np.linalg.LinAlgError(f"dtbtrs: info = {info.value}")
        if self.perm is None:
            return np.ascontiguousarray(z.T)
        out = np.empty((z.shape[1], self.n))
        out[:, self.perm] = z.T
        return out


#: use the banded Cholesky when the RCM bandwidth is at most this (else sparse LU)
MAX_BANDWIDTH = 400


def factorise(A: sp.spmatrix, pattern: BandedPattern | None = None):
    """Factor a symmetric matrix (K − σM): banded Cholesky when the RCM ordering makes the band
    narrow and the matrix is positive definite (σ below the lowest eigenvalue), else SuperLU.

    Parameters
    ----------
    A : sparse matrix
        Symmetric, with a symmetric sparsity pattern.
    pattern : BandedPattern, optional
        The RCM ordering and band map of A's pattern, when already computed (reused by every
        solve of one support).

    Returns
    -------
    object with ``.solve(b)``
        :class:`BandedCholesky` or SuperLU; ``b`` may be a vector or an (n, k) block.
    """
    A = sp.csr_matrix(A)
    if not A.has_canonical_format:
        A.sum_duplicates()
    if pattern is None or not pattern.same_pattern(A):
        pattern = BandedPattern(A)
    if pattern.bandwidth <= MAX_BANDWIDTH:
        try:
            return pattern.cholesky(A.data)
        except np.linalg.LinAlgError:
            pass  # indefinite (a positive shift above the lowest mode): LU handles it
    return splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                options={"SymmetricMode": True})





def single_threaded_blas():
    """Context manager limiting BLAS to one thread (threadpoolctl).

    The Lanczos loop makes many small BLAS calls; threaded OpenBLAS spins on them, and on a
    loaded or many-core machine that costs more than the work (issue 14 measured 4-7x). The
    solves of different supports and harmonics run in parallel instead
    (:func:`cavityrom.fem.compute_modes`).
    """
    global _BLAS
    if _BLAS is None:
        from threadpoolctl import ThreadpoolController

        _BLAS = ThreadpoolController()
    return _BLAS.limit(limits=1, user_api="blas")
