"""The four supports of docs/design.md: which named boundary each one clamps, and its rigid modes.

- ``free-free``: no support.
- ``fixed-free``: the right end face (``end_right``, largest z) clamped; left end free (eq. 15).
- ``mid-fixed``: the wall cross-section in the mid-plane (``mid``, an interior line) clamped.
- ``fixed-fixed``: both end faces clamped.

Clamping fixes all three components (U_r, U_z, U_θ).
"""

from __future__ import annotations

import numpy as np

from ..config import validate_value
from ..supports import CLAMPED_BOUNDARIES, SUPPORTS

__all__ = ["SUPPORTS", "CLAMPED_BOUNDARIES", "check_support", "check_harmonic", "check_count",
           "rigid_mode_count", "rigid_body_fields", "balanced_load"]


def check_support(bc: str, parameter: str = "bc") -> str:
    """Return ``bc`` if it is one of :data:`SUPPORTS`: the rule of an entry of ``modes.supports``.

    Parameters
    ----------
    bc : str
        A support name.
    parameter : str
        The name in the refusal.

    Returns
    -------
    str
    """
    return validate_value("modes.supports", bc, parameter, item=True)


def check_harmonic(n, parameter: str = "harmonic") -> int:
    """Return ``n`` as int: the rule of an entry of ``modes.harmonics`` (an integer in range).

    Parameters
    ----------
    n : int
        A Fourier harmonic.
    parameter : str
        The name in the refusal.

    Returns
    -------
    int
    """
    return validate_value("modes.harmonics", n, parameter, item=True)


def check_count(count, parameter: str = "count") -> int:
    """Return ``count`` (elastic modes wanted) as int: the rule of ``modes.count``.

    Parameters
    ----------
    count : int
        Elastic modes per harmonic and support.
    parameter : str
        The name in the refusal.

    Returns
    -------
    int
    """
    return validate_value("modes.count", count, parameter)


def rigid_mode_count(bc: str, harmonic: int) -> int:
    """Rigid-body modes of an axisymmetric body per harmonic.

    Free-free: 2 at n = 0 (axial translation, rotation about the axis), 2 at n = 1 (one lateral
    translation and one rotation about a transverse axis; the sin/cos partner holds the other
    two), none for n >= 2. Any clamp removes them all.
    """
    if bc != "free-free":
        return 0
    return 2 if harmonic in (0, 1) else 0


def rigid_body_fields(system) -> np.ndarray:
    """Exact rigid-body motions of a harmonic as dof vectors, shape (ndof, 0 or 2).

    n = 0: axial translation (U_z = 1) and rotation about the axis (U_θ = r).
    n = 1: lateral translation along x (U_r = 1, U_θ = −1) and rotation about the y axis
    (u = e_y × x: U_r = z, U_θ = −z, U_z = −r). All are linear in (r, z), so the P2 field
    interpolates them exactly and they have zero strain (ε_θθ = (U_r + nU_θ)/r etc. vanish).
    """
    n = system.harmonic
    if n not in (0, 1):
        return np.zeros((system.ndof, 0))
    comp = system.component_dofs
    r, z = system.basis.doflocs
    R = np.zeros((system.ndof, 2))
    if n == 0:
        R[comp["z"], 0] = 1.0
        R[comp["theta"], 1] = r[comp["theta"]]
    else:
        R[comp["r"], 0] = 1.0
        R[comp["theta"], 0] = -1.0
        R[comp["r"], 1] = z[comp["r"]]
        R[comp["theta"], 1] = -z[comp["theta"]]
        R[comp["z"], 1] = -r[comp["z"]]
    return R


def balanced_load(system, load: np.ndarray) -> np.ndarray:
    """Inertia relief of a free body: ``f − MR(RᵀMR)⁻¹Rᵀf`` with R the rigid-body fields
    (:func:`rigid_body_fields`). The result has no net axial force or torque, and every elastic
    mode's modal force is unchanged (φᵀMR = 0, so φᵀf̃ = φᵀf)."""
    f = np.asarray(load, dtype=float)
    R = rigid_body_fields(system)
    if R.shape[1] == 0:
        return f
    MR = np.asarray(system.M @ R)
    return f - MR @ np.linalg.solve(R.T @ MR, R.T @ f)
