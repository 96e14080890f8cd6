"""Weak forms of Fourier-harmonic axisymmetric linear elasticity.

For harmonic n >= 0 the 3-D displacement is

    u_r = U_r(r, z) cos nθ,   u_z = U_z(r, z) cos nθ,   u_θ = U_θ(r, z) sin nθ,

and the engineering strains (cosine terms: ε_rr, ε_zz, ε_θθ, γ_rz; sine terms: γ_zθ, γ_rθ) are

    ε_rr = ∂U_r/∂r,            ε_zz = ∂U_z/∂z,           ε_θθ = (U_r + n U_θ)/r,
    γ_rz = ∂U_r/∂z + ∂U_z/∂r,  γ_zθ = ∂U_θ/∂z − n U_z/r,  γ_rθ = ∂U_θ/∂r − U_θ/r − n U_r/r.

The strain energy and kinetic energy integrate over θ to c_n ∫∫ (...) r dr dz with
c_0 = 2π and c_n = π for n >= 1 (∫cos² nθ dθ = ∫sin² nθ dθ = π). For n = 0 the torsional field
U_θ is taken as u_θ = U_θ (not U_θ sin 0 = 0), so that the n = 0 problem holds both the
longitudinal/radial family (U_r, U_z) and the torsional family (U_θ), uncoupled; all its terms
carry 2π. The forms below include c_n, so the assembled K and M give the energies and masses of
the 3-D body.

Mesh coordinates: ``x[0] = r``, ``x[1] = z`` (metres). The field is
``ElementVector(ElementTriP2(), 3)`` with components ``(U_r, U_z, U_θ)``.
"""

from __future__ import annotations

import numpy as np
from skfem import BilinearForm

__all__ = ["harmonic_weight", "lame_parameters", "stiffness_form", "mass_form",
           "scalar_mass_form", "strains", "elasticity_matrix", "scalar_grams",
           "local_stiffness_parts", "local_mass", "STRAIN_A", "STRAIN_B"]


def harmonic_weight(n: int) -> float:
    """The θ-integral c_n of cos² nθ (2π for n = 0, π for n >= 1)."""
    return 2.0 * np.pi if n == 0 else np.pi


def lame_parameters(youngs_modulus_pa: float, poisson_ratio: float) -> tuple[float, float]:
    """Lamé constants (λ, μ) of an isotropic material."""
    E, nu = youngs_modulus_pa, poisson_ratio
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def strains(u, r, n: int):
    """Engineering strains (ε_rr, ε_zz, ε_θθ, γ_rz, γ_zθ, γ_rθ) of a harmonic-n field.

    ``u`` is a scikit-fem vector field of components (U_r, U_z, U_θ); ``r`` the radius at the
    quadrature points.
    """
    Ur, Uz, Ut = np.asarray(u)
    g = u.grad  # g[i, j] = ∂U_i/∂x_j, x = (r, z)
    return (
        g[0, 0],
        g[1, 1],
        (Ur + n * Ut) / r,
        g[0, 1] + g[1, 0],
        g[2, 1] - n * Uz / r,
        g[2, 0] - Ut / r - n * Ur / r,
    )


def stiffness_form(n: int, youngs_modulus_pa: float, poisson_ratio: float) -> BilinearForm:
    """Strain-energy bilinear form c_n ∫∫ σ(u):ε(v) r dr dz of harmonic ``n``.

    σ = λ tr(ε) I + 2μ ε (engineering shear strains γ carry μ). scikit-fem calls the kernel
    once per pair of local basis functions; the strains and the weighted stresses of each
    basis function are computed once per assembly and cached (the fields scikit-fem passes
    are the same objects for every pair), so a pair costs one six-term contraction.
    """
    lam, mu = lame_parameters(youngs_modulus_pa, poisson_ratio)
    c = harmonic_weight(n)
    cache: dict[int, tuple] = {}

    def stress_strain(u, r):
        hit = cache.get(id(u))
        if hit is not None and hit[0] is u:
            return hit[1], hit[2]
        e = np.array([np.asarray(x) for x in strains(u, r, n)])   # (6, elements, points)
        tr = e[0] + e[1] + e[2]
        weight = c * np.asarray(r)
        s = np.empty_like(e)
        s[:3] = weight * (lam * tr + 2 * mu * e[:3])
        s[3:] = weight * mu * e[3:]
        cache[id(u)] = (u, s, e)
        return s, e

    @BilinearForm
    def stiffness(u, v, w):
        s_u, _ = stress_strain(u, w.x[0])
        _, e_v = stress_strain(v, w.x[0])
        return np.einsum("kij,kij->ij", s_u, e_v)

    return stiffness


def mass_form(n: int, density_kg_m3: float) -> BilinearForm:
    """Kinetic-energy bilinear form c_n ρ ∫∫ u·v r dr dz of harmonic ``n``."""
    c = harmonic_weight(n)

    @BilinearForm
    def mass(u, v, w):
        uv = np.einsum("i...,i...->...", np.asarray(u), np.asarray(v))
        return c * density_kg_m3 * uv * w.x[0]

    return mass


def scalar_mass_form(n: int, density_kg_m3: float) -> BilinearForm:
    """c_n ρ ∫∫ u v r dr dz for one scalar component.

    The vector mass is block-diagonal with this block for each of U_r, U_z, U_θ, so it can be
    assembled on the scalar P2 basis (1/9 of the work) and expanded with a Kronecker product.
    """
    c = harmonic_weight(n)

    @BilinearForm
    def mass(u, v, w):
        return c * density_kg_m3 * u * v * w.x[0]

    return mass


# ---------------------------------------------------------------------------------------------
# Vectorised element matrices. The forms above are the reference (scikit-fem calls them once per
# pair of local basis functions); these give the same matrices for every element at once and
# split the stiffness by powers of n. A local basis function of ElementVector(ElementTriP2(), 3)
# moves one component c by one scalar P2 function φ_a, so each strain is a fixed combination of
# the four scalar quantities (φ, ∂_r φ, ∂_z φ, φ/r), and every element matrix is a fixed
# combination of their 16 weighted Gram matrices ∫ f_a g_b r dA.

#: strain k of component c as Σ_f C[k, c, f] f, f in (φ, ∂_r φ, ∂_z φ, φ/r): the n-free part ε_a
STRAIN_A = np.zeros((6, 3, 4))
#: ... and the part ε_b that multiplies n
STRAIN_B = np.zeros((6, 3, 4))
STRAIN_A[0, 0, 1] = STRAIN_A[2, 0, 3] = STRAIN_A[3, 0, 2] = 1.0   # U_r: ε_rr, ε_θθ, γ_rz
STRAIN_B[5, 0, 3] = -1.0                                           # U_r: γ_rθ ∋ −n U_r/r
STRAIN_A[1, 1, 2] = STRAIN_A[3, 1, 1] = 1.0                        # U_z: ε_zz, γ_rz
STRAIN_B[4, 1, 3] = -1.0                                           # U_z: γ_zθ ∋ −n U_z/r
STRAIN_A[4, 2, 2] = STRAIN_A[5, 2, 1] = 1.0                        # U_θ: γ_zθ, γ_rθ ∋ ∂_r U_θ
STRAIN_A[5, 2, 3] = -1.0                                           # U_θ: γ_rθ ∋ −U_θ/r
STRAIN_B[2, 2, 3] = 1.0                                            # U_θ: ε_θθ ∋ n U_θ/r


def elasticity_matrix(youngs_modulus_pa: float, poisson_ratio: float) -> np.ndarray:
    """6x6 D with σ = D ε for (ε_rr, ε_zz, ε_θθ, γ_rz, γ_zθ, γ_rθ), isotropic (λ, μ)."""
    lam, mu = lame_parameters(youngs_modulus_pa, poisson_ratio)
    D = np.zeros((6, 6))
    D[:3, :3] = lam
    D[[0, 1, 2], [0, 1, 2]] += 2 * mu
    D[[3, 4, 5], [3, 4, 5]] = mu
    return D


def scalar_grams(phi: np.ndarray, dr: np.ndarray, dz: np.ndarray, r: np.ndarray,
                 dx: np.ndarray) -> np.ndarray:
    """G[f, g, e, a, b] = π ∫_e f_a g_b r dA for f, g in (φ, ∂_r φ, ∂_z φ, φ/r).

    ``phi``, ``dr``, ``dz``: (nloc, E, Q) scalar basis values and derivatives at the quadrature
    points; ``r``, ``dx``: (E, Q) radius and quadrature weight times Jacobian.
    Returns (4, 4, E, nloc, nloc).
    """
    F = np.stack([phi, dr, dz, phi / r]).transpose(0, 2, 1, 3)     # (4, E, nloc, Q)
    Fw = F * (np.pi * r * dx)[None, :, None, :]
    G = np.empty((4, 4) + F.shape[1:3] + F.shape[2:3])
    for f in range(4):
        for g in range(f, 4):
            G[f, g] = np.matmul(Fw[f], F[g].transpose(0, 2, 1))
            if g != f:
                G[g, f] = G[f, g].transpose(0, 2, 1)
    return G


def _combine(coef: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Element matrices Σ_{f,g} coef[c, d, f, g] G[f, g, e, a, b], shape (c, d, e, a, b)."""
    return (coef.reshape(-1, 16) @ G.reshape(16, -1)).reshape(coef.shape[:-2] + G.shape[2:])


def local_stiffness_parts(G: np.ndarray, youngs_modulus_pa: float, poisson_ratio: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Element stiffness of harmonic n as K_e(n) = (c_n/π)(K0 + n K1 + n² K2).

    K0 = π ∫ ε_aᵀ D ε_a r, K1 = π ∫ (ε_aᵀ D ε_b + ε_bᵀ D ε_a) r, K2 = π ∫ ε_bᵀ D ε_b r: the
    strain energy of :func:`stiffness_form` with c = π (n = 0 doubles it), from the Gram matrices
    of :func:`scalar_grams`. Each (3, 3, E, nloc, nloc): (component c, component d, element,
    scalar function a, scalar function b).
    """
    D = elasticity_matrix(youngs_modulus_pa, poisson_ratio)
    A, B = STRAIN_A, STRAIN_B
    c00 = np.einsum("kcf,kl,ldg->cdfg", A, D, A)
    c01 = np.einsum("kcf,kl,ldg->cdfg", A, D, B)
    c11 = np.einsum("kcf,kl,ldg->cdfg", B, D, B)
    return (_combine(c00, G), _combine(c01 + c01.transpose(1, 0, 3, 2), G), _combine(c11, G))


def local_mass(G: np.ndarray, density_kg_m3: float) -> np.ndarray:
    """Element mass π ρ ∫ u·v r (:func:`mass_form` with c = π), shape (3, E, nloc, nloc).

    The mass couples equal components only, and each diagonal block is ρ G[φ, φ].
    """
    return np.broadcast_to(density_kg_m3 * G[0, 0], (3,) + G.shape[2:])
