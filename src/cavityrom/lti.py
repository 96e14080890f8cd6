"""Time response of a continuous linear system on a uniform grid, compiled.

The algorithm is python-control's ``forced_response`` for a continuous system (the exact
solution for an input linear between samples, from one matrix exponential,

    [x(dt); u(dt); u1 − u0] = expm([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]) [x0; u0; u1 − u0],

so x_{k+1} = A_d x_k + B_d0 u_k + B_d1 u_{k+1}); only its recursion over the samples, a Python
loop there, runs here as a compiled loop (numba), about a hundred times faster for the control
stage's 400 000-sample runs. The numbers agree with ``control.forced_response`` to round-off
(``tests/test_control_design.py``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numba import njit

from .errors import InputError

__all__ = ["forced_response"]


@njit(cache=True)
def _recursion(Ad, Bd0, Bd1, U, x0):  # pragma: no cover - compiled
    n, m = Ad.shape[0], Bd0.shape[1]
    steps = U.shape[1]
    X = np.empty((n, steps))
    X[:, 0] = x0
    for k in range(1, steps):
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Ad[i, j] * X[j, k - 1]
            for j in range(m):
                s += Bd0[i, j] * U[j, k - 1] + Bd1[i, j] * U[j, k]
            X[i, k] = s
    return X


def forced_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, t: np.ndarray,
                    U: np.ndarray, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States and outputs of ``x' = Ax + Bu, y = Cx + Du`` on the uniform grid ``t``.

    Parameters
    ----------
    A, B, C, D : arrays, shapes (n, n), (n, m), (p, n), (p, m)
    t : (N,) array
        Uniform times (s).
    U : (m, N) or (N,) array
        The input at the times, linear in between.
    x0 : (n,) array, optional
        The state at ``t[0]`` (zero by default).

    Returns
    -------
    (X, Y) : arrays, shapes (n, N) and (p, N)
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    t = np.asarray(t, dtype=float)
    U = np.asarray(U, dtype=float).reshape(B.shape[1], -1)
    if U.shape[1] != t.size:
        raise InputError("U", f"must have one column per time ({t.size}), got {U.shape[1]}")
    n, m = B.shape
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    if t.size > 2 and not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
        raise InputError("t", "must be uniform")
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * dt
    M[:n, n:n + m] = B * dt
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Ad = np.ascontiguousarray(E[:n, :n])
    Bd1 = np.ascontiguousarray(E[:n, n + m:])
    Bd0 = np.ascontiguousarray(E[:n, n:n + m] - Bd1)
    X = _recursion(Ad, Bd0, Bd1, np.ascontiguousarray(U), x0)
    return X, C @ X + D @ U
