"""Mode families from kinetic-energy shares, multiplicity and effective axial mass.

Family rules (docs/design.md: decided by frequency and by the share of kinetic energy per component):

- ``rigid``: ω² ≈ 0 (free-free only: 2 at n = 0, 2 at n = 1).
- n = 0 holds two uncoupled families. A mode whose kinetic energy is mostly circumferential
  (share_θ >= 1/2) is ``torsional``. The other n = 0 modes move in the r-z plane: the ones with
  more axial than radial kinetic energy are ``longitudinal`` (the family the ROM and the paper's
  rod model describe); an n = 0 mode dominated by radial motion is an axisymmetric *breathing*
  mode of the wall, i.e. the n = 0 member of the ``shell`` family (a ring's breathing mode, far
  above the first longitudinal modes of a cavity), never a longitudinal one.
- n = 1: ``bending`` (the cross-section translates and rotates as in a beam).
- n >= 2: ``shell`` (the cross-section deforms: ovalling n = 2, triangular n = 3 ...).

The kinetic-energy share of component c of a mass-normalised mode φ is φ_cᵀ M_cc φ_c (M is
block-diagonal in the components, so the shares sum to 1). The effective axial mass of an n = 0
mode is Γ² with Γ = φᵀ M e_z (e_z: uniform unit axial displacement); over all modes of a support
the Γ² sum to the body mass (for free-free the elastic Γ vanish: the rigid translation takes it
all). It is the mass a base excitation along the axis "sees" in that mode and tells strongly
driven longitudinal modes from ones that do not move the centre of mass.
"""

from __future__ import annotations

import numpy as np

from .system import COMPONENTS, HarmonicSystem

__all__ = ["FAMILIES", "energy_shares", "effective_axial_mass", "classify", "multiplicity"]

#: mode families of docs/design.md
FAMILIES = ("rigid", "longitudinal", "torsional", "bending", "shell")


def energy_shares(system: HarmonicSystem, shapes: np.ndarray) -> np.ndarray:
    """Kinetic-energy share of (U_r, U_z, U_θ) per mode, shape (k, 3), rows summing to 1."""
    shapes = np.atleast_2d(np.asarray(shapes).T).T
    MX = system.M @ shapes
    parts = np.stack([np.einsum("ik,ik->k", shapes[d], MX[d])
                      for d in (system.component_dofs[c] for c in COMPONENTS)], axis=1)
    return parts / parts.sum(axis=1, keepdims=True)


def effective_axial_mass(system: HarmonicSystem, shapes: np.ndarray) -> np.ndarray:
    """Effective axial mass Γ² (kg) per mass-normalised mode, Γ = φᵀ M e_z (n = 0 only).

    Raises
    ------
    ValueError
        For n >= 1, where a uniform axial displacement is not a harmonic-n field.
    """
    if system.harmonic != 0:
        raise ValueError("the effective axial mass is defined for harmonic n = 0 only")
    gamma = np.asarray(shapes).T @ (system.M @ system.axial_unit_displacement())
    return gamma**2


def classify(harmonic: int, rigid: bool, share: dict[str, float] | np.ndarray) -> str:
    """Family of one mode from its harmonic, rigidity and kinetic-energy shares (r, z, θ).

    Examples
    --------
    >>> classify(0, False, {"r": 0.1, "z": 0.9, "theta": 0.0})
    'longitudinal'
    >>> classify(0, False, {"r": 0.9, "z": 0.1, "theta": 0.0})
    'shell'
    >>> classify(1, False, {"r": 0.5, "z": 0.0, "theta": 0.5})
    'bending'
    """
    if isinstance(share, dict):
        r, z, t = share["r"], share["z"], share["theta"]
    else:
        r, z, t = share
    if rigid:
        return "rigid"
    if harmonic == 0:
        if t >= 0.5:
            return "torsional"
        return "longitudinal" if z >= r else "shell"
    return "bending" if harmonic == 1 else "shell"


def multiplicity(harmonic: int) -> int:
    """Number of 3-D modes one harmonic mode stands for (cos/sin partners for n >= 1)."""
    return 1 if harmonic == 0 else 2
