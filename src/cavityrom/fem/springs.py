"""Elastic end supports: an axial spring between an end face and ground (``[supports]``).

A tuner or a helium vessel holds a cavity end with a finite axial stiffness k (N/m) rather than
an ideal clamp. The spring acts on the mean axial displacement of the face,
ū = aᵀx with a the area-weighted mean of U_z over the face
(:func:`cavityrom.fem.surface.face_mean_row`, which is also the virtual work of a uniform
traction of total 1 N). Its force −k ū is spread over the face as a uniform traction, so its
stiffness operator is the rank-one ``k a aᵀ`` (n = 0 only: a net axial force drives no other
harmonic). The face's U_r and U_θ stay clamped (a flange stiff in its plane and in torsion); only
U_z is released to the spring.

Which end gets the spring (:data:`SPRING_FACE`): the clamped end faces of ``fixed-free`` (its
right end) and the left end of ``fixed-fixed`` (the tuner end; the right end stays clamped).
``free-free`` and ``mid-fixed`` clamp no end face and are unchanged. Harmonics n >= 1 keep the
ideal clamp.

Hook into the fem stage: :func:`with_end_spring` returns the harmonic system with ``K + k a aᵀ``
(the term also kept in its ``springs``, so that the frequencies' energy k (aᵀφ)² is a
non-negative sum, :mod:`cavityrom.fem.energy`) and the spring face's U_z removed from the
clamped dofs of that support; the modal stage solves
that system instead of the plain one for the supports above (one line in
:func:`cavityrom.fem.modal.compute_modes`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from ..config import validate_value
from ..errors import InputError
from .energy import RankOneStiffness

__all__ = ["SPRING_FACE", "end_spring", "end_spring_matrix", "face_axial_dofs", "with_end_spring", "check_spring",
           "configured_spring", "model_spring"]

#: support -> end face that carries the axial spring (the others are unchanged)
SPRING_FACE: dict[str, str] = {"fixed-free": "end_right", "fixed-fixed": "end_left"}


def check_spring(k: float, parameter: str = "supports.end_spring_n_per_m") -> float:
    """Return the stiffness ``k`` (N/m) as float, or :class:`InputError` naming ``parameter``:
    the rule of ``supports.end_spring_n_per_m`` (a finite number in its declared range).

    Parameters
    ----------
    k : float
        Axial stiffness of the end spring (N/m).
    parameter : str
        The name in the refusal.

    Returns
    -------
    float
    """
    return validate_value("supports.end_spring_n_per_m", k, parameter)


def configured_spring(config) -> float | None:
    """``supports.end_spring_n_per_m`` of a config when ``supports.end_spring`` is on, else None
    (the section validated first: a bad stiffness is refused even when the spring is off)."""
    sup = config.supports
    sup.validate("supports")
    return sup.end_spring_n_per_m if sup.end_spring else None


def model_spring(config) -> float | None:
    """:func:`configured_spring` of a config or of a stage's config part; None for a part without
    the ``supports`` section (a model recorded before the end spring existed)."""
    reads = getattr(config, "reads", None)
    if reads is not None and "supports" not in reads:
        return None
    return configured_spring(config)


def face_axial_dofs(system, name: str) -> np.ndarray:
    """The U_z dofs on the face ``name`` (sorted)."""
    dofs = system.basis.get_dofs(facets=np.asarray(system.facets[name])).all()
    return np.intersect1d(dofs, system.component_dofs["z"])


def end_spring(system, name: str, k: float) -> RankOneStiffness:
    """The stiffness ``k a aᵀ`` of an end spring on face ``name``, a the face's mean-U_z row."""
    from .surface import face_mean_row

    k = check_spring(k)
    a = face_mean_row(system, name)
    idx = np.flatnonzero(a)
    return RankOneStiffness(k, idx, a[idx])


def end_spring_matrix(system, name: str, k: float) -> sp.csr_matrix:
    """``k a aᵀ`` on the U_z dofs of face ``name`` (N/m), a the face's mean-U_z row."""
    return end_spring(system, name, k).matrix(system.ndof)


def with_end_spring(system, bc: str, k: float):
    """The system of ``bc`` with the end spring of :data:`SPRING_FACE` (the same object if none).

    Returns a copy of the :class:`~cavityrom.fem.HarmonicSystem` with ``K + k a aᵀ`` whose
    ``clamped_dofs(bc)`` leaves the spring face's U_z free (n = 0; n >= 1 unchanged).
    """
    face = SPRING_FACE.get(bc)
    if face is None or system.harmonic != 0:
        return system
    if face not in system.facets:
        raise InputError("facets", f"support {bc!r} puts its end spring on {face!r}, which the mesh lacks")
    clamped = np.setdiff1d(system.clamped_dofs(bc), face_axial_dofs(system, face))
    spring = end_spring(system, face, k)
    new = dataclasses.replace(system, K=sp.csr_matrix(system.K + spring.matrix(system.ndof)),
                              springs=system.springs + (spring,), _dof_cache={})
    new._dof_cache[("clamped", bc)] = clamped
    return new
