"""Boundary operators of the n = 0 FE model: the tuner load vector f and the end-face sensor row s.

Actuation (docs/design.md; the paper's virtual work, eqs. 23-24): a uniform axial traction of total
1 N on an end face. For a traction t_z on the annular end face of the 3-D body the virtual work is

    delta W = integral_face t_z delta u_z dA = integral t_z delta U_z 2 pi r ds,   t_z = 1 N / A_face,

A_face = integral 2 pi r ds, so f = (1 / A_face) integral phi_z 2 pi r ds over the face facets
(:mod:`cavityrom.fem.surface`: Gauss points on the face's facets). ``free-free`` and
``mid-fixed``: +z on the left face and -z on the right face (u = 1 N squeezes); ``fixed-free``:
+z on the free left face.

Sensor (eq. 29): y = mean axial displacement of the left end face, area-weighted,
y = (1 / A_face) integral u_z 2 pi r ds, i.e. s = f_left^T: the left-face load of unit total force
and the sensor row are the same vector (the sensor is collocated with the left actuator).

The static solve behind the static correction and the full harmonic response (the ROM check)
live here as well, since both are direct solves with the same operators.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import splu

from ..errors import InputError, SolverError
from ..executor import current, thread_map
from ..fem.surface import face_area_m2, face_mean_row
from .model import check_rom_bc

__all__ = [
    "face_area_m2",
    "face_load_vector",
    "actuator_load_vector",
    "sensor_row",
    "rigid_modes_n0",
    "static_response",
    "harmonic_response",
    "mid_plane_z",
]


def face_load_vector(system, name: str) -> np.ndarray:
    """Load vector of a uniform +z traction of total 1 N on the named face (virtual work, eq. 23):
    :func:`cavityrom.fem.surface.face_mean_row`, the same row as the face's mean U_z.
    """
    return face_mean_row(system, name)


def actuator_load_vector(system, bc: str) -> np.ndarray:
    """f of the tuner of docs/design.md for support ``bc`` (1 N per end face; squeeze or push).

    Raises
    ------
    InputError
        For ``fixed-fixed`` (a clamped end cannot be actuated) or an unknown support.
    """
    check_rom_bc(bc, "bc")
    if system.harmonic != 0:
        raise InputError("system.harmonic", "the axial tuner force drives harmonic n = 0 only, "
                                            f"got n = {system.harmonic}")
    f = face_load_vector(system, "end_left")
    if bc != "fixed-free":
        f = f - face_load_vector(system, "end_right")
    return f


def sensor_row(system) -> np.ndarray:
    """s with s @ x = area-weighted mean U_z over the left end face (eq. 29), m per m."""
    return face_load_vector(system, "end_left")


def rigid_modes_n0(system) -> np.ndarray:
    """The two n = 0 rigid-body fields (axial translation, rotation U_θ = r), mass-orthonormal.

    From :func:`cavityrom.fem.rigid_body_fields` (exact in P2), normalised here.
    """
    from ..fem import rigid_body_fields

    R = rigid_body_fields(system)
    return R / np.sqrt(np.einsum("ik,ik->k", R, system.M @ R))


def static_response(system, bc: str, load: np.ndarray) -> np.ndarray:
    """x = K^-1 f on the free dofs (zeros on clamped dofs), one sparse direct solve.

    For ``free-free`` K is singular (2 rigid modes at n = 0). The tuner load is self-equilibrated
    (no net force, no torque) so K x = f is solvable; the solution is fixed by requiring x to be
    M-orthogonal to the rigid modes R, via the bordered system [[K, M R], [(M R)^T, 0]]. That x is
    the elastic flexibility sum_elastic phi phi^T f / omega^2, exactly what a modal truncation
    omits or keeps, so the static correction is well defined. A load with a rigid component
    (net force) has no static response: :class:`InputError`.
    """
    free = system.free_dofs(bc)
    K = system.K[free][:, free]
    f = np.asarray(load, dtype=float)[free]
    n = free.size
    if bc == "free-free":
        R = rigid_modes_n0(system)[free]
        MR = np.asarray(system.M[free][:, free] @ R)
        net = R.T @ f
        if np.any(np.abs(net) > 1e-9 * max(np.abs(f).sum(), 1e-300)):
            raise InputError("load", "a free-free body has no static response to a load with a net "
                                     "axial force or torque (rigid-body motion)")
        A = sp.bmat([[K, sp.csr_matrix(MR)], [sp.csr_matrix(MR.T), None]], format="csc")
        rhs = np.concatenate([f, np.zeros(MR.shape[1])])
    else:
        A, rhs = sp.csc_matrix(K), f
    try:
        sol = splu(A).solve(rhs)[:n]
    except RuntimeError as exc:
        raise SolverError(f"static solve ({bc}) failed: {exc}") from None
    x = np.zeros(system.ndof)
    x[free] = sol
    return x


def mid_plane_z(system) -> float:
    """z of the ``mid`` boundary line (the mid-fixed clamp), from its facet nodes (m)."""
    facets = system.facets.get("mid")
    mesh = system.basis.mesh
    if facets is None or len(facets) == 0:
        return float(0.5 * (mesh.p[1].min() + mesh.p[1].max()))
    nodes = np.unique(mesh.facets[:, np.asarray(facets)])
    return float(np.mean(mesh.p[1, nodes]))


def harmonic_response(
    system,
    bc: str,
    load: np.ndarray,
    output: np.ndarray,
    frequencies_hz: np.ndarray,
    mass_damping_per_s: float = 0.0,
    stiffness_damping_s: float = 0.0,
    method: str = "krylov",
) -> np.ndarray:
    """Full FE frequency response y/u = s x, (K - w^2 M + i w D) x = f, D = alpha M + beta K.

    The check of the ROM (eq. 33) on the whole n = 0 mesh. ``method="krylov"`` (default): one
    banded factorisation and one shifted Lanczos space for all frequencies, each solution
    verified on the FE equations by its backward error (:func:`_shifted_lanczos_response`);
    a frequency that fails is solved directly. ``method="direct"``: one sparse LU per frequency.
    Rayleigh damping D = alpha M + beta K is diagonal in the modes, with modal damping ratio
    zeta_i = alpha / (2 w_i) + beta w_i / 2, so a modal ROM can carry exactly the same damping.
    At n = 0 the torsional unknowns U_θ are uncoupled from (U_r, U_z) and carry no tuner load, so
    they are left out of the solve (checked).

    Returns
    -------
    np.ndarray
        Complex y/u (m/N), one per frequency.
    """
    free = system.free_dofs(bc)
    theta = np.isin(free, system.component_dofs["theta"])
    load = np.asarray(load, dtype=float)
    output = np.asarray(output, dtype=float)
    if np.any(load[free][theta]) or np.any(output[free][theta]):
        rz = np.arange(free.size)  # a load on U_θ: keep everything
    else:
        rz = np.flatnonzero(~theta)
    dofs = free[rz]
    K = sp.csr_matrix(system.K[dofs][:, dofs])
    M = sp.csr_matrix(system.M[dofs][:, dofs])
    f, s = load[dofs], output[dofs]
    freqs = np.asarray(frequencies_hz, dtype=float)
    w = 2 * np.pi * freqs
    # (1 + i w beta) K - (w^2 - i w alpha) M = (1 + i w beta) (K - z M)
    scale = 1 + 1j * w * stiffness_damping_s
    z = (w**2 - 1j * w * mass_damping_per_s) / scale
    values = np.full(freqs.size, np.nan + 0j)
    todo = np.arange(freqs.size)
    if method == "krylov" and freqs.size:
        y, ok = _shifted_lanczos_response(K, M, f, s, z)
        values[ok] = y[ok] / scale[ok]
        todo = np.flatnonzero(~ok)
    elif method != "direct":
        raise InputError("method", f"must be 'krylov' or 'direct', got {method!r}")
    if todo.size:
        values[todo] = _direct_response(K, M, f, s, z[todo], freqs[todo], bc) / scale[todo]
    return values


#: accepted normwise backward error ‖f − (K − zM)x‖ / ((‖K‖ + |z|‖M‖)‖x‖ + ‖f‖) of a Krylov
#: solution: x is then the exact response of K, M perturbed by at most this relative amount,
#: which moves resonances and anti-resonances by ~1e-10 relative, far inside the ±3 % bands of
#: the 2 % check (measured: 1e-13..4e-12 on the TESLA cavity; |y_krylov/y_direct − 1| <= 3e-7).
#: A direct LU reaches about 1e-16; frequencies above the bound are solved directly.
KRYLOV_BACKWARD_ERROR = 1e-10


def _shifted_lanczos_response(K, M, f, s, z, max_dim: int = 400, tol: float = 1e-12):
    """y(z) = sᵀ(K − zM)⁻¹f for every z from one factorisation and one Krylov space.

    With σ < 0 below the spectrum, K − zM = (K − σM)(I − (z − σ)OP), OP = (K − σM)⁻¹M, so
    x(z) = (I − (z − σ)OP)⁻¹ b, b = (K − σM)⁻¹f: one Krylov space of OP started from b serves
    every z (shift invariance). Lanczos in the M inner product (OP is M-self-adjoint, full
    re-orthogonalisation) gives OP Q = Q T + β q eᵀ and x_m(z) = Q (I − (z − σ)T)⁻¹ e₁‖b‖_M,
    whose residual in the OP system is |z − σ| β |u_m(z)|. The basis grows until that is below
    ``tol``·‖u‖ at every z. Then every x(z) is *checked on the FE equations themselves*: the
    normwise backward error of f − (K − zM)x must be below :data:`KRYLOV_BACKWARD_ERROR`,
    else that frequency is reported not done (and is solved directly by the caller).

    Returns
    -------
    y : complex array
    ok : bool array, the frequencies whose x(z) passed the check.
    """
    from ..linalg import factorise, single_threaded_blas

    n = f.size
    sigma = -(2 * np.pi * 1.0) ** 2
    lu = factorise(K - sigma * M)
    m_max = min(max_dim, n - 1)
    Q = np.empty((n, m_max + 1), order="F")
    MQ = np.empty((n, m_max + 1), order="F")
    alpha, beta = np.zeros(m_max), np.zeros(m_max)
    shifts = z - sigma
    with single_threaded_blas():
        b = lu.solve(f)
        Mb = M @ b
        beta0 = np.sqrt(b @ Mb)
        Q[:, 0], MQ[:, 0] = b / beta0, Mb / beta0
        m = 0
        for j in range(m_max):
            v = lu.solve(MQ[:, j])
            for _ in range(2):
                h = MQ[:, :j + 1].T @ v
                v -= Q[:, :j + 1] @ h
                alpha[j] += h[j]
            Mv = M @ v
            beta[j] = np.sqrt(max(v @ Mv, 0.0))
            m = j + 1
            if m % 10 == 0 or m == m_max or beta[j] == 0.0:
                U = _tridiagonal_solves(alpha[:m], beta[:m - 1], shifts, beta0)
                res = np.abs(shifts) * beta[j] * np.abs(U[-1]) / np.linalg.norm(U, axis=0)
                if np.all(res <= tol) or beta[j] == 0.0:
                    break
            Q[:, j + 1], MQ[:, j + 1] = v / beta[j], Mv / beta[j]
    Qm = Q[:, :m]

    def times_u(A):   # A @ U for real A and complex U as two real products
        return A @ U.real + 1j * (A @ U.imag)

    X = times_u(Qm)                                        # (n, frequencies), complex
    # residual f − (K − zM)X, with K X = (K Q) U: m real sparse products, not one per z
    R = f[:, None] - (times_u(K @ Qm) - times_u(MQ[:, :m]) * z[None, :])
    K_norm = float(abs(K).sum(axis=1).max())
    M_norm = float(abs(M).sum(axis=1).max())
    eta = np.linalg.norm(R, axis=0) / ((K_norm + np.abs(z) * M_norm) * np.linalg.norm(X, axis=0)
                                       + np.linalg.norm(f))
    return s @ X, eta <= KRYLOV_BACKWARD_ERROR


def _tridiagonal_solves(alpha, beta, shifts, beta0):
    """u(z) = (I − (z − σ)T)⁻¹ e₁ β₀ for every shift, T = tridiag(β, α, β); (m, shifts)."""
    from scipy.linalg import solve_banded

    m = alpha.size
    U = np.empty((m, shifts.size), dtype=complex)
    rhs = np.zeros(m, dtype=complex)
    rhs[0] = beta0
    for i, c in enumerate(shifts):
        ab = np.zeros((3, m), dtype=complex)
        ab[1] = 1 - c * alpha
        ab[0, 1:] = -c * beta
        ab[2, :-1] = -c * beta
        U[:, i] = solve_banded((1, 1), ab, rhs, check_finite=False)
    return U


def _direct_response(K, M, f, s, z, freqs, bc) -> np.ndarray:
    """s (K − zM)⁻¹ f by one sparse LU per frequency (in threads: SuperLU releases the GIL)."""
    # the thin wall makes K, M narrow-banded after reverse Cuthill-McKee; SuperLU without further
    # column permutation then fills in only inside the band (measured fastest here)
    perm = reverse_cuthill_mckee(sp.csr_matrix(abs(K) + abs(M)), symmetric_mode=True)
    K, M = sp.csc_matrix(K[perm][:, perm]), sp.csc_matrix(M[perm][:, perm])
    f, s = f[perm].astype(complex), s[perm]

    def response(i: int) -> complex:
        try:
            x = splu(sp.csc_matrix(K - z[i] * M), permc_spec="NATURAL").solve(f)
        except RuntimeError as exc:
            raise SolverError(f"harmonic response ({bc}) singular at {freqs[i]:g} Hz: {exc}") from None
        return complex(s @ x)

    return np.array(thread_map(response, range(z.size), min(4, current().threads)), dtype=complex)
