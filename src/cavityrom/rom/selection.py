"""Selection of the longitudinal family from the n = 0 modes, and the pairs of a mid-fixed cavity.

An n = 0 mode is longitudinal when its kinetic energy is more axial than radial and not
circumferential (the FE stage's rule, :func:`cavityrom.fem.classify`): torsional modes
(U_θ share >= 1/2) cannot be driven by an axial end force at all, and radial (breathing) modes
are the wall's n = 0 shell modes. Both are excluded with that reason recorded. Each mode's
effective axial mass Γ² (Γ = φᵀ M e_z) is recorded as well: the base-excitation mass of a
fixed-free mode, and zero for the squeeze-driven modes of free-free and mid-fixed.

Clamping the mid-plane cuts the cavity into two decoupled half-cavities, so every mid-fixed mode
lives in one half (left or right); two halves of nearly the same shape give near-degenerate pairs.
The squeeze drives *both* members (each through its own end face), but only the left member moves
the sensor. An exactly symmetric body gives exactly degenerate pairs, for which the eigen solver
returns arbitrary combinations; :func:`rotate_degenerate` then rotates each cluster so that one
member carries the whole actuator coupling (the "squeeze" member, ends moving in opposite
directions) and its partner has b = 0 exactly (ends moving together).
"""

from __future__ import annotations

import numpy as np

from ..fem import classify, effective_axial_mass, energy_shares

__all__ = ["DEGENERACY_RTOL", "PAIR_RTOL", "classify_n0", "rotate_degenerate", "half_of", "find_pairs"]

#: modes closer than this (relative frequency) form one degenerate cluster
DEGENERACY_RTOL = 1e-6
#: mid-fixed modes of opposite halves closer than this (relative) are reported as a pair
PAIR_RTOL = 0.05


def classify_n0(system, shapes: np.ndarray, rigid: np.ndarray) -> list[dict]:
    """Family, energy shares and effective axial mass of each n = 0 mode, with the reason."""
    shares = energy_shares(system, shapes)
    gamma2 = effective_axial_mass(system, shapes)
    out = []
    for i, (sh, g2, rg) in enumerate(zip(shares, gamma2, rigid)):
        family = classify(0, bool(rg), sh)
        share = {"r": float(sh[0]), "z": float(sh[1]), "theta": float(sh[2])}
        if family == "longitudinal":
            reason = f"longitudinal: axial kinetic-energy share {sh[1]:.3f} >= radial {sh[0]:.3f}"
        elif family == "torsional":
            reason = (f"torsional: U_theta kinetic-energy share {sh[2]:.3f} >= 0.5 "
                      "(an axial end force does no work on it)")
        elif family == "rigid":
            reason = "rigid-body mode (a ROM holds elastic modes only)"
        else:
            reason = (f"radial ({family}, breathing of the wall): radial kinetic-energy share "
                      f"{sh[0]:.3f} > axial {sh[1]:.3f}")
        out.append({"family": family, "energy_share": share,
                    "effective_axial_mass_kg": float(g2), "reason": reason})
    return out


def rotate_degenerate(frequencies_hz: np.ndarray, shapes: np.ndarray, load: np.ndarray,
                      rtol: float = DEGENERACY_RTOL) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Rotate each degenerate cluster so that only its first member is driven by ``load``.

    Within a cluster of equal frequencies any M-orthonormal basis is a valid set of modes; the
    orthogonal rotation Q with first column b / |b| (b = Φᵀ f) keeps M-orthonormality and the
    frequency and leaves b = [|b|, 0, ...]. Frequencies of a cluster are set to their mean.

    Returns
    -------
    frequencies_hz, shapes, clusters
        Updated copies and the index groups of size > 1.
    """
    freqs = np.array(frequencies_hz, dtype=float)
    X = np.array(shapes, dtype=float)
    groups, cur = [], [0]
    for i in range(1, freqs.size):
        if abs(freqs[i] - freqs[i - 1]) <= rtol * max(freqs[i], 1e-300):
            cur.append(i)
        else:
            groups.append(cur)
            cur = [i]
    groups.append(cur)
    clusters = []
    for g in groups:
        if len(g) < 2:
            continue
        g = np.array(g)
        b = X[:, g].T @ load
        nb = np.linalg.norm(b)
        if nb == 0:
            continue
        # Householder-free: QR of [b, I] gives an orthonormal basis whose first column is ±b/|b|
        Q, _ = np.linalg.qr(np.column_stack([b / nb, np.eye(g.size)]))
        Q = Q[:, : g.size]
        Q[:, 0] *= np.sign(Q[:, 0] @ b)
        X[:, g] = X[:, g] @ Q
        freqs[g] = freqs[g].mean()
        clusters.append(g)
    return freqs, X, clusters


def half_of(system, shapes: np.ndarray, z_mid: float, tol: float = 0.99) -> list[str]:
    """``left`` / ``right`` when more than ``tol`` of a mode's kinetic energy is on that side of z_mid."""
    z = system.basis.doflocs[1]
    left = (z < z_mid).astype(float)
    MX = system.M @ shapes
    e_left = np.einsum("ik,ik->k", shapes * left[:, None], MX)
    e_tot = np.einsum("ik,ik->k", shapes, MX)
    share = e_left / e_tot
    return ["left" if s > tol else "right" if s < 1 - tol else "both" for s in share]


def find_pairs(frequencies_hz: np.ndarray, halves: list[str], clusters: list[np.ndarray],
               rtol: float = PAIR_RTOL) -> list[tuple[int, int]]:
    """Index pairs (i, j) of near-degenerate mid-fixed modes: the two half-cavities' versions.

    Exact clusters (symmetric body) pair their members; otherwise consecutive modes of opposite
    halves within ``rtol`` relative frequency are paired, greedily in frequency order.
    """
    pairs, used = [], set()
    for g in clusters:
        if g.size == 2:
            pairs.append((int(g[0]), int(g[1])))
            used.update(int(i) for i in g)
    f = np.asarray(frequencies_hz)
    for i in range(f.size - 1):
        j = i + 1
        if i in used or j in used:
            continue
        if {halves[i], halves[j]} == {"left", "right"} and abs(f[j] - f[i]) <= rtol * f[i]:
            pairs.append((i, j))
            used.update((i, j))
    return sorted(pairs)
