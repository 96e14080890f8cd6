"""The modal reduced-order model artifact: diagonal M, K, D with input vector b and sensor row c.

The model is the paper's eq. (25) with modal damping,

    M δ'' + D δ' + K δ = b u,    y = c δ + d_static u,

M = diag(m_i), K = diag(k_i) = diag(ω_i² m_i), D = diag(2 ζ_i ω_i m_i). ``u`` is the tuner force
(N) as DESIGN.md defines it per support, ``y`` the mean axial displacement of the left end face
(m). ``d_static`` is the optional residual flexibility of the omitted modes (m/N).

A second output row (schema ``cavityrom.rom/2``, issue 13): the detuning of the RF π mode,
``Δf = c_det δ + d_det u`` (Hz), with ``c_det_i = gᵀφ_i`` (Slater's vector g of the detuning
stage on the mode shape in this ROM's normalisation) and ``d_det`` the omitted modes' static
detuning per N of tuner force. ``cavityrom.rom/1`` files (no detuning row) are still read.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json, write_json
from ..config import ACTUATED_SUPPORTS, validate_value
from ..errors import InputError

__all__ = ["ModalROM", "ROM_SCHEMA", "ROM_BCS", "check_rom_bc", "MAX_ROM_MODES", "ROM_LIMITS"]

ROM_SCHEMA = "cavityrom.rom/2"
#: schemas :meth:`ModalROM.from_dict` reads (``/1``: no detuning row)
ROM_SCHEMAS_READ = ("cavityrom.rom/1", "cavityrom.rom/2")
#: Most modes a ROM file may hold (the spillover model of the TESLA cavity up to 5 kHz has 18;
#: the controller's closed loop and its simulations grow as the cube of the mode count).
MAX_ROM_MODES = 200
#: Largest magnitude of each per-mode field (and of the feedthroughs): far beyond any cavity, small
#: enough that (2 pi f)^2 m and every product of the state-space model stay finite (the TESLA
#: detuning row is about 1e9 Hz per unit mass-normalised coordinate, 3e8 Hz/m of end motion).
ROM_LIMITS = {"frequencies_hz": 1e6, "modal_mass_kg": 1e12, "b": 1e12, "c": 1e12,
              "feedthrough_m_per_n": 1e3, "c_detuning_hz_per_unit": 1e16,
              "detuning_feedthrough_hz_per_n": 1e12}
#: Supports a ROM can belong to (a clamped end cannot carry the tuner: no fixed-fixed ROM).
ROM_BCS = ACTUATED_SUPPORTS


def check_rom_bc(bc: Any, parameter: str = "rom.bc") -> str:
    """Return ``bc`` if a ROM can belong to it: the rule of ``rom.bc`` (:func:`validate_value`).

    Parameters
    ----------
    bc : Any
        A support name.
    parameter : str
        The name the user typed (``--bc``, ``rom.bc``), named in the refusal.

    Returns
    -------
    str

    Raises
    ------
    InputError
        Not one of :data:`ROM_BCS`; ``fixed-fixed`` with the reason (a clamped end cannot carry
        the tuner).
    """
    return validate_value("rom.bc", bc, parameter)


def _key(where: str, key: str) -> str:
    """``rom.bc`` for a dict, ``path/rom.json: bc`` for a file."""
    return f"{where}.{key}" if where == "rom" else f"{where}: {key}"


def _is_number_list(value: Any) -> bool:
    """A JSON list of numbers (``bool`` is not a number here)."""
    return isinstance(value, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)


@dataclass
class ModalROM:
    """Diagonal modal model of the longitudinal modes (paper eqs. 18-38, plus damping).

    Parameters
    ----------
    bc : str
        Support the modes belong to (``free-free``, ``fixed-free`` or ``mid-fixed``).
    normalisation : str
        ``"mass"`` (m_i = 1) or ``"sensor"`` (c_i = 1, as eq. 30).
    frequencies_hz, modal_mass_kg, damping_ratio, b, c : array_like, shape (k,)
        Natural frequencies, modal masses, modal damping ratios, actuator vector (eq. 24) and
        sensor row (eq. 29, 30).
    feedthrough_m_per_n : float
        Static correction: residual flexibility of the omitted modes (0 = none).
    source : dict
        Where the model came from (``"fem"`` or ``"analytic-rod"``, config, code version ...).
    mode_info : list of dict
        Per-mode notes (FE mode index, family evidence, pair membership ...).

    Examples
    --------
    >>> rom = ModalROM(bc="fixed-free", normalisation="sensor", frequencies_hz=[10.0, 30.0],
    ...                modal_mass_kg=[2.0, 2.0], damping_ratio=[0.01, 0.01], b=[1.0, 1.0],
    ...                c=[1.0, 1.0])
    >>> rom.modal_stiffness_n_per_m.round(0)
    array([ 7896., 71061.])
    """

    bc: str
    normalisation: str
    frequencies_hz: np.ndarray
    modal_mass_kg: np.ndarray
    damping_ratio: np.ndarray
    b: np.ndarray
    c: np.ndarray
    feedthrough_m_per_n: float = 0.0
    source: dict[str, Any] = field(default_factory=dict)
    mode_info: list[dict[str, Any]] = field(default_factory=list)
    c_detuning_hz_per_unit: np.ndarray | None = None
    detuning_feedthrough_hz_per_n: float = 0.0

    def __post_init__(self) -> None:
        for name in ("frequencies_hz", "modal_mass_kg", "damping_ratio", "b", "c"):
            setattr(self, name, np.atleast_1d(np.asarray(getattr(self, name), dtype=float)))
        self.feedthrough_m_per_n = float(self.feedthrough_m_per_n)
        if self.c_detuning_hz_per_unit is not None:
            self.c_detuning_hz_per_unit = np.atleast_1d(np.asarray(self.c_detuning_hz_per_unit, dtype=float))
        self.detuning_feedthrough_hz_per_n = float(self.detuning_feedthrough_hz_per_n)
        self.validate()

    # ---------------------------------------------------------------- checks
    def validate(self) -> None:
        """Shapes, finiteness, positive masses and stiffnesses; raises :class:`InputError`."""
        k = self.frequencies_hz.size
        if k == 0:
            raise InputError("rom.frequencies_hz", "the ROM has no modes")
        for name in ("frequencies_hz", "modal_mass_kg", "damping_ratio", "b", "c"):
            arr = getattr(self, name)
            if arr.ndim != 1 or arr.size != k:
                raise InputError(f"rom.{name}", f"must have {k} entries (one per mode), got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"rom.{name}", "must be finite numbers")
            limit = ROM_LIMITS.get(name)
            if limit is not None and np.any(np.abs(arr) > limit):
                i = int(np.argmax(np.abs(arr)))
                raise InputError(f"rom.{name}", f"entry {i} = {float(arr[i]):g} exceeds the bound "
                                                f"{limit:g} in magnitude")
        if np.any(self.frequencies_hz <= 0):
            raise InputError("rom.frequencies_hz", "must be > 0 Hz (rigid modes are not part of a ROM)")
        if np.any(self.modal_mass_kg <= 0):
            raise InputError("rom.modal_mass_kg", "must be > 0")
        if np.any(self.damping_ratio < 0) or np.any(self.damping_ratio >= 1):
            raise InputError("rom.damping_ratio", "must lie in [0, 1)")
        for name, unit in (("feedthrough_m_per_n", "m/N"), ("detuning_feedthrough_hz_per_n", "Hz/N")):
            value = getattr(self, name)
            if not (np.isfinite(value) and abs(value) <= ROM_LIMITS[name]):
                raise InputError(f"rom.{name}", f"must be a finite number of magnitude <= "
                                 f"{ROM_LIMITS[name]:g} {unit}, got {value:g}")
        cd = self.c_detuning_hz_per_unit
        if cd is not None and (cd.ndim != 1 or cd.size != k or not np.all(np.isfinite(cd))):
            raise InputError("rom.c_detuning_hz_per_unit", f"must be {k} finite numbers (one per mode)")
        if cd is not None and np.any(np.abs(cd) > ROM_LIMITS["c_detuning_hz_per_unit"]):
            i = int(np.argmax(np.abs(cd)))
            raise InputError("rom.c_detuning_hz_per_unit", f"entry {i} = {float(cd[i]):g} exceeds "
                             f"the bound {ROM_LIMITS['c_detuning_hz_per_unit']:g} in magnitude")
        if self.normalisation not in ("mass", "sensor"):
            raise InputError("rom.normalisation", f"must be 'mass' or 'sensor', got {self.normalisation!r}")
        check_rom_bc(self.bc, "rom.bc")
        if not isinstance(self.source, dict):
            raise InputError("rom.source", "must be a JSON object")
        if not isinstance(self.mode_info, list) or not all(isinstance(m, dict) for m in self.mode_info):
            raise InputError("rom.mode_info", "must be a list of JSON objects (one per mode)")
        if self.mode_info and len(self.mode_info) != k:
            raise InputError("rom.mode_info", f"must have {k} entries (one per mode), got {len(self.mode_info)}")

    # ---------------------------------------------------------------- derived
    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.size)

    @property
    def omega(self) -> np.ndarray:
        """Natural angular frequencies ω_i (rad/s)."""
        return 2 * np.pi * self.frequencies_hz

    @property
    def modal_stiffness_n_per_m(self) -> np.ndarray:
        """k_i = ω_i² m_i."""
        return self.omega**2 * self.modal_mass_kg

    @property
    def modal_damping_n_s_per_m(self) -> np.ndarray:
        """d_i = 2 ζ_i ω_i m_i."""
        return 2 * self.damping_ratio * self.omega * self.modal_mass_kg

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Diagonal ``(M, D, K)`` as dense arrays."""
        return (np.diag(self.modal_mass_kg), np.diag(self.modal_damping_n_s_per_m),
                np.diag(self.modal_stiffness_n_per_m))

    def state_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of eqs. (35)-(38), (54)-(55) with damping; state Δ = [δ; δ']."""
        k = self.n_modes
        m = self.modal_mass_kg
        A = np.zeros((2 * k, 2 * k))
        A[:k, k:] = np.eye(k)
        A[k:, :k] = np.diag(-self.modal_stiffness_n_per_m / m)
        A[k:, k:] = np.diag(-self.modal_damping_n_s_per_m / m)
        B = np.concatenate([np.zeros(k), self.b / m])[:, None]
        C = np.concatenate([self.c, np.zeros(k)])[None, :]
        D = np.array([[self.feedthrough_m_per_n]])
        return A, B, C, D

    @property
    def has_detuning(self) -> bool:
        """True when the ROM carries the detuning output row (``c_detuning_hz_per_unit``)."""
        return self.c_detuning_hz_per_unit is not None

    def to_statespace(self):
        """python-control ``StateSpace``: input tuner force u (N); outputs end displacement y (m)
        and, when :attr:`has_detuning`, the π-mode detuning ``df`` (Hz)."""
        import control

        A, B, C, D = self.state_matrices()
        outputs = ["y"]
        if self.has_detuning:
            C = np.vstack([C, np.concatenate([self.c_detuning_hz_per_unit, np.zeros(self.n_modes)])])
            D = np.vstack([D, [[self.detuning_feedthrough_hz_per_n]]])
            outputs.append("df")
        return control.ss(A, B, C, D, inputs=["u"], outputs=outputs,
                          states=[f"delta{i+1}" for i in range(self.n_modes)]
                          + [f"ddelta{i+1}" for i in range(self.n_modes)])

    def frequency_response(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """Complex Y/U (m/N) at the given frequencies, eq. (33) with damping and feedthrough."""
        w = 2 * np.pi * np.asarray(frequencies_hz, dtype=float)[:, None]
        den = self.modal_stiffness_n_per_m - w**2 * self.modal_mass_kg + 1j * w * self.modal_damping_n_s_per_m
        with np.errstate(divide="ignore", invalid="ignore"):  # exactly at an undamped resonance: inf
            return (self.c * self.b / den).sum(axis=1) + self.feedthrough_m_per_n

    def detuning_response(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """Complex Δf/U (Hz/N) at the given frequencies (the detuning row, eq. 33 form)."""
        if not self.has_detuning:
            raise InputError("rom.c_detuning_hz_per_unit", "this ROM has no detuning row "
                                                           "(a cavityrom.rom/1 file, or built without the detuning stage)")
        w = 2 * np.pi * np.asarray(frequencies_hz, dtype=float)[:, None]
        den = self.modal_stiffness_n_per_m - w**2 * self.modal_mass_kg + 1j * w * self.modal_damping_n_s_per_m
        with np.errstate(divide="ignore", invalid="ignore"):
            return (self.c_detuning_hz_per_unit * self.b / den).sum(axis=1) + self.detuning_feedthrough_hz_per_n

    # ---------------------------------------------------------------- files
    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": ROM_SCHEMA,
            "bc": self.bc,
            "normalisation": self.normalisation,
            "frequencies_hz": self.frequencies_hz,
            "modal_mass_kg": self.modal_mass_kg,
            "modal_stiffness_n_per_m": self.modal_stiffness_n_per_m,
            "damping_ratio": self.damping_ratio,
            "b": self.b,
            "c": self.c,
            "feedthrough_m_per_n": self.feedthrough_m_per_n,
            "c_detuning_hz_per_unit": self.c_detuning_hz_per_unit,
            "detuning_feedthrough_hz_per_n": self.detuning_feedthrough_hz_per_n,
            "units": {
                "frequencies_hz": "Hz",
                "modal_mass_kg": "kg" if self.normalisation == "sensor" else "1 (mass-normalised)",
                "modal_stiffness_n_per_m": "N/m" if self.normalisation == "sensor" else "rad^2/s^2",
                "b": "1 (N of modal force per N of tuner force)" if self.normalisation == "sensor"
                     else "kg^-1/2 (modal force per N of tuner force; modal coordinate in m*kg^1/2)",
                "c": "1 (m of end displacement per m of modal coordinate)" if self.normalisation == "sensor"
                     else "kg^-1/2 (m of end displacement per m*kg^1/2 of modal coordinate)",
                "u": "N (tuner force)",
                "y": "m (mean axial displacement of the left end face)",
                "feedthrough_m_per_n": "m/N",
                "c_detuning_hz_per_unit": "Hz of pi-mode detuning per m of modal coordinate"
                     if self.normalisation == "sensor" else "Hz per m*kg^1/2 of modal coordinate",
                "detuning_feedthrough_hz_per_n": "Hz/N",
            },
            "source": self.source,
            "mode_info": self.mode_info,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "rom",
                  max_modes: int = MAX_ROM_MODES) -> "ModalROM":
        """Build from a ``rom.json`` dict, checking the schema, the size and every field.

        ``max_modes`` bounds the number of modes (checked before any array is built).
        """
        if not isinstance(data, dict):
            raise InputError(where, "must be a JSON object")
        if not isinstance(data.get("schema"), str) or not data["schema"].startswith("cavityrom.rom/"):
            raise InputError(_key(where, "schema"), f"must be {ROM_SCHEMA!r} (not a cavityrom ROM file?), "
                                                f"got {data.get('schema')!r}")
        if data.get("schema") not in ROM_SCHEMAS_READ:
            raise InputError(_key(where, "schema"), f"must be one of {', '.join(ROM_SCHEMAS_READ)}, "
                                                    f"got {data.get('schema')!r}")
        required = ("bc", "normalisation", "frequencies_hz", "modal_mass_kg", "damping_ratio", "b", "c")
        for key in required:
            if key not in data:
                raise InputError(_key(where, key), "missing")
        kwargs = {key: data[key] for key in required}
        for key in ("bc", "normalisation"):
            if not isinstance(kwargs[key], str):
                raise InputError(_key(where, key), f"must be a string, got {kwargs[key]!r}")
        for key in ("frequencies_hz", "modal_mass_kg", "damping_ratio", "b", "c"):
            if not _is_number_list(kwargs[key]):
                raise InputError(_key(where, key), "must be a list of numbers (one per mode)")
        n_modes = len(kwargs["frequencies_hz"])
        if n_modes > max_modes:
            raise InputError(_key(where, "frequencies_hz"), f"holds {n_modes} modes; at most "
                                                        f"{max_modes} are allowed here")
        fd = data.get("feedthrough_m_per_n", 0.0)
        if isinstance(fd, bool) or not isinstance(fd, (int, float)):
            raise InputError(_key(where, "feedthrough_m_per_n"), f"must be a number (m/N), got {fd!r}")
        cdet = data.get("c_detuning_hz_per_unit")
        if cdet is not None and not _is_number_list(cdet):
            raise InputError(_key(where, "c_detuning_hz_per_unit"),
                             "must be null or a list of numbers (one per mode)")
        ddet = data.get("detuning_feedthrough_hz_per_n", 0.0)
        if isinstance(ddet, bool) or not isinstance(ddet, (int, float)):
            raise InputError(_key(where, "detuning_feedthrough_hz_per_n"),
                             f"must be a number (Hz/N), got {ddet!r}")
        try:
            rom = cls(**kwargs, feedthrough_m_per_n=fd,
                      source=data.get("source", {}), mode_info=data.get("mode_info", []),
                      c_detuning_hz_per_unit=cdet, detuning_feedthrough_hz_per_n=ddet)
        except InputError as exc:
            raise InputError(_key(where, exc.parameter.removeprefix("rom.")), exc.message) from None
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: int beyond float
            raise InputError(where, f"bad field values: {exc}") from None
        if "modal_stiffness_n_per_m" in data:
            k_list = data["modal_stiffness_n_per_m"]
            if not _is_number_list(k_list):
                raise InputError(_key(where, "modal_stiffness_n_per_m"), "must be a list of numbers (one per mode)")
            try:
                k_file = np.asarray(k_list, dtype=float)
            except OverflowError:
                raise InputError(_key(where, "modal_stiffness_n_per_m"), "must be finite numbers > 0") from None
            if np.any(~np.isfinite(k_file)) or np.any(k_file <= 0):
                raise InputError(_key(where, "modal_stiffness_n_per_m"), "must be finite numbers > 0")
            if k_file.shape != rom.modal_stiffness_n_per_m.shape or not np.allclose(
                k_file, rom.modal_stiffness_n_per_m, rtol=1e-9
            ):
                raise InputError(_key(where, "modal_stiffness_n_per_m"),
                                 "disagrees with (2 pi frequencies_hz)^2 * modal_mass_kg")
        return rom

    def save(self, path: str | Path) -> Path:
        """Write ``rom.json`` (atomically)."""
        return write_json(path, self.to_dict())

    def to_mat_dict(self) -> dict[str, Any]:
        """Variables of ``rom.mat``: M, K, D (modal matrices), b, c, d and A, B, C, Dss (state space).

        Vectors are columns except ``c`` (a row, as eq. 30); strings are kept for ``bc``,
        ``normalisation`` and ``schema``; ``source`` as a JSON string.
        """
        import json

        from .._io import to_jsonable

        M, D, K = self.matrices()
        A, B, C, Dss = self.state_matrices()
        return {
            "schema": ROM_SCHEMA, "bc": self.bc, "normalisation": self.normalisation,
            "frequencies_hz": self.frequencies_hz[:, None], "damping_ratio": self.damping_ratio[:, None],
            "M": M, "K": K, "D": D, "b": self.b[:, None], "c": self.c[None, :],
            "feedthrough_m_per_n": self.feedthrough_m_per_n,
            "A": A, "B": B, "C": C, "Dss": Dss,
            **({} if not self.has_detuning else {
                "c_detuning": self.c_detuning_hz_per_unit[None, :],
                "detuning_feedthrough_hz_per_n": self.detuning_feedthrough_hz_per_n}),
            "source_json": json.dumps(to_jsonable(self.source)),
        }

    def save_mat(self, path: str | Path) -> Path:
        """Write ``rom.mat`` for MATLAB users (scipy.io.savemat, atomically).

        In MATLAB: ``S = load('rom.mat'); sys = ss(S.A, S.B, S.C, S.Dss);``.
        """
        import scipy.io

        from .._io import atomic_path

        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                scipy.io.savemat(fh, self.to_mat_dict(), do_compression=True, oned_as="column")
        return Path(path)

    @classmethod
    def load(cls, path: str | Path, max_modes: int = MAX_ROM_MODES) -> "ModalROM":
        """Read and validate a ``rom.json``.

        A file that is missing, not UTF-8, not JSON, not a ``cavityrom.rom/1`` object, holds more
        than ``max_modes`` modes, or values that are not finite or beyond :data:`ROM_LIMITS`
        gives :class:`InputError` naming the file and the field.
        """
        return cls.from_dict(read_json(path), where=str(path), max_modes=max_modes)

    def replace(self, **changes: Any) -> "ModalROM":
        return dataclasses.replace(self, **changes)
