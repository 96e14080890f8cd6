"""State space of a modal ROM and its frequency response (paper eqs. 35-38, 54-55, with damping).

State Δ = [δ; δ'], input u (tuner force, N), output y (end displacement, m)::

    A = [[0, I], [-M⁻¹K, -M⁻¹D]],   B = [0; M⁻¹b],   C = [c, 0],   D = d_static

The matrices come from :meth:`cavityrom.rom.model.ModalROM.state_matrices`; this module adds the
disturbance channel, the change to energy coordinates used by the PBH test, and a frequency
response of any ``(A, B, C, D)`` quadruple.

Examples
--------
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[100.0],
...                modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.5], c=[0.25])
>>> A, B, C, D = plant_matrices(rom)
>>> round(float(abs(frequency_response(A, B, C, D, [0.0])[0])) * 1e7, 6)   # c b / k, 1e-7 m/N
3.166287
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..rom.model import ModalROM

__all__ = [
    "plant_matrices",
    "mass_normalised_b_c",
    "energy_transform",
    "energy_coordinates",
    "frequency_response",
    "check_rom_for_control",
]


def plant_matrices(rom: ModalROM) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of the ROM; the disturbance force enters through the same ``B``.

    The measured microphonics act on the cavity through its end flanges, i.e. as axial forces at
    the ends with the spatial distribution of the tuner force (modal force vector ``b``), so the
    plant seen by the disturbance ``d`` is the same as that seen by ``u``: Mδ'' + Dδ' + Kδ = b(u + d).
    """
    return rom.state_matrices()


def mass_normalised_b_c(rom: ModalROM) -> tuple[np.ndarray, np.ndarray]:
    """Actuator and sensor participation per mode, independent of the normalisation.

    ``b_i / sqrt(m_i)`` and ``c_i / sqrt(m_i)``: what ``b`` and ``c`` would be for mass-normalised
    mode shapes (m_i = 1 kg), so that a ``"sensor"``-normalised ROM (c = 1, eq. 30) and a
    ``"mass"``-normalised one give the same verdicts.
    """
    s = np.sqrt(rom.modal_mass_kg)
    return rom.b / s, rom.c / s


def energy_transform(rom: ModalROM) -> np.ndarray:
    """Diagonal T with x_e = T Δ = [ω M^½ δ; M^½ δ']: ½|x_e|² is the mechanical energy.

    In these coordinates every mode block of A is [[0, ω], [-ω, -2ζω]], nearly normal, so
    eigenvector-based measures (PBH) are not distorted by the units of δ and δ'.
    """
    s = np.sqrt(rom.modal_mass_kg)
    return np.diag(np.concatenate([rom.omega * s, s]))


def energy_coordinates(rom: ModalROM) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A_e, B_e, C_e, T⁻¹)``: the plant in energy coordinates x_e = T Δ (:func:`energy_transform`).

    A_e = T A T⁻¹, B_e = T B, C_e = C T⁻¹; a gain L_e computed there maps back as L = T⁻¹ L_e.
    """
    A, B, C, _ = plant_matrices(rom)
    t = np.diag(energy_transform(rom))
    Ti = np.diag(1.0 / t)
    return t[:, None] * A @ Ti, t[:, None] * B, C @ Ti, Ti


def frequency_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                       frequencies_hz: Sequence[float] | np.ndarray) -> np.ndarray:
    """Complex SISO response C (jωI − A)⁻¹ B + D at each frequency (Hz).

    A direct solve per frequency; robust for the lightly damped, badly scaled modal matrices
    where a transfer-function (polynomial) form would lose all precision. Exactly on an undamped
    pole the response is infinite (returned as ``inf``).
    """
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    n = A.shape[0]
    eye = np.eye(n)
    out = np.empty(f.size, dtype=complex)
    b = np.asarray(B, dtype=float).reshape(n, -1)[:, 0]
    c = np.asarray(C, dtype=float).reshape(-1, n)[0]
    d = float(np.asarray(D).reshape(-1)[0])
    try:   # every frequency in one batched call (the same LAPACK solve per frequency)
        x = np.linalg.solve(2j * np.pi * f[:, None, None] * eye - A, b[None, :, None])[:, :, 0]
    except np.linalg.LinAlgError:          # a frequency exactly on an undamped pole
        x = None
    for i, fi in enumerate(f):
        if x is not None:
            out[i] = c @ x[i] + d
            continue
        try:
            out[i] = c @ np.linalg.solve(2j * np.pi * fi * eye - A, b) + d
        except np.linalg.LinAlgError:      # exactly on an undamped pole: infinite response
            out[i] = complex(np.inf, 0.0)
    return out


def check_rom_for_control(rom: ModalROM, where: str = "rom") -> None:
    """Reject a ROM that cannot be controlled at all (every b_i zero) or observed (every c_i zero).

    Raises
    ------
    InputError
        Naming ``rom.b`` or ``rom.c``.
    """
    if not isinstance(rom, ModalROM):
        raise InputError(where, f"must be a cavityrom ModalROM, got {type(rom).__name__}")
    if not np.any(rom.b != 0):
        raise InputError(f"{where}.b", "is zero for every mode: the actuator drives no mode, "
                         "there is nothing a controller can do (check the support and the actuation)")
    if not np.any(rom.c != 0):
        raise InputError(f"{where}.c", "is zero for every mode: the end sensor sees no mode")
