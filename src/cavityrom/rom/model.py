"""The modal reduced-order model artifact: diagonal M, K, D with input vector b and sensor row c.

The model is the paper's eq. (25) with modal damping,

    M δ'' + D δ' + K δ = b u,    y = c δ + d_static u,

M = diag(m_i), K = diag(k_i) = diag(ω_i² m_i), D = diag(2 ζ_i ω_i m_i). ``u`` is the tuner force
(N) as docs/design.md defines it per support, ``y`` the mean axial displacement of the left end face
(m). ``d_static`` is the optional residual flexibility of the omitted modes (m/N).

A second output row (schema ``cavityrom.rom/2``, issue 13): the detuning of the RF π mode,
``Δf = c_det δ + d_det u`` (Hz), with ``c_det_i = gᵀφ_i`` (Slater's vector g of the detuning
stage on the mode shape in this ROM's normalisation) and ``d_det`` the omitted modes' static
detuning per N of tuner force. ``cavityrom.rom/1`` files (no detuning row) are still read.

Two more inputs (schema ``cavityrom.rom/3``, issue 21): the Lorentz load, ``b_lorentz_i = φ_iᵀ f_L``
(modal force per (MV/m)² of Eacc², the radiation pressure of the π mode on the inner wall), and
the helium pressure, ``b_pressure_i = φ_iᵀ f_p`` (modal force per mbar on the outer wall), each
with the static residual of the omitted modes on both output rows. With them

    M δ'' + D δ' + K δ = b u + b_L Eacc² + b_p p,
    [y; Δf] = [c; c_det] δ + [[d, d_L, d_p], [d_det, d_det,L, d_det,p]] [u; Eacc²; p],

and the per-mode Lorentz coefficient is ``K_L,i = c_det,i b_L,i / k_i`` (Hz/(MV/m)²): their sum
plus ``d_det,L`` is the static K_L of the support. ``/2`` and ``/1`` files are still read.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json, write_json
from ..config import ACTUATED_SUPPORTS, Bound, check_array, check_value, key_spec, validate_value
from ..errors import InputError

__all__ = ["ModalROM", "ROM_SCHEMA", "ROM_BCS", "check_rom_bc", "MAX_ROM_MODES", "ROM_LIMITS",
           "ROM_FIELDS", "RomField", "check_rom_fields"]

ROM_SCHEMA = "cavityrom.rom/3"
#: schemas :meth:`ModalROM.from_dict` reads (``/1``: no detuning row; ``/2``: no Lorentz and
#: helium-pressure inputs)
ROM_SCHEMAS_READ = ("cavityrom.rom/1", "cavityrom.rom/2", "cavityrom.rom/3")
#: Most modes a ROM file may hold (the spillover model of the TESLA cavity up to 5 kHz has 18;
#: the controller's closed loop and its simulations grow as the cube of the mode count).
MAX_ROM_MODES = 200
#: Supports a ROM can belong to (a clamped end cannot carry the tuner: no fixed-fixed ROM).
ROM_BCS = ACTUATED_SUPPORTS


#: :attr:`RomField.default` of a field every ROM must give
REQUIRED = "required"


@dataclass(frozen=True)
class RomField:
    """The declaration of one numeric field of a ROM (a row of :data:`ROM_FIELDS`).

    ``per_mode``: a list of numbers, one per mode (else one number); ``default``: the value of an
    absent field (``None``: the field is optional and may be ``null``; :data:`REQUIRED`).
    """

    bound: Bound
    per_mode: bool = True
    default: Any = REQUIRED


#: The numeric fields of a ROM (``rom.json`` and :class:`ModalROM`), declared once and checked by
#: :func:`check_rom_fields`. The magnitudes lie far beyond any cavity, small enough that
#: (2 pi f)^2 m and every product of the state-space model stay finite (the TESLA detuning row is
#: about 1e9 Hz per unit mass-normalised coordinate, 3e8 Hz/m of end motion).
ROM_FIELDS = {
    "frequencies_hz": RomField(Bound("natural frequencies", "Hz", lo=0.0, lo_open=True, hi=1e6,
                                     why="rigid modes are not part of a ROM")),
    "modal_mass_kg": RomField(Bound("modal masses", "kg", lo=0.0, lo_open=True, hi=1e12)),
    "damping_ratio": RomField(key_spec("rom.damping_ratio").bound),
    "b": RomField(Bound("actuator vector", lo=-1e12, hi=1e12)),
    "c": RomField(Bound("sensor row", lo=-1e12, hi=1e12)),
    "c_detuning_hz_per_unit": RomField(Bound("detuning row", lo=-1e16, hi=1e16), default=None),
    "modal_stiffness_n_per_m": RomField(Bound("modal stiffnesses", lo=0.0, lo_open=True),
                                        default=None),
    "feedthrough_m_per_n": RomField(Bound("residual flexibility", "m/N", lo=-1e3, hi=1e3),
                                    per_mode=False, default=0.0),
    "detuning_feedthrough_hz_per_n": RomField(Bound("static detuning", "Hz/N", lo=-1e12, hi=1e12),
                                              per_mode=False, default=0.0),
    "b_lorentz": RomField(Bound("Lorentz input vector", lo=-1e12, hi=1e12), default=None),
    "b_pressure": RomField(Bound("helium-pressure input vector", lo=-1e12, hi=1e12), default=None),
    "feedthrough_lorentz_m_per_mv_m2": RomField(Bound("residual Lorentz displacement", "m/(MV/m)^2",
                                                      lo=-1e3, hi=1e3), per_mode=False, default=0.0),
    "detuning_feedthrough_lorentz_hz_per_mv_m2": RomField(
        Bound("residual Lorentz detuning", "Hz/(MV/m)^2", lo=-1e12, hi=1e12), per_mode=False,
        default=0.0),
    "feedthrough_pressure_m_per_mbar": RomField(Bound("residual pressure displacement", "m/mbar",
                                                      lo=-1e3, hi=1e3), per_mode=False, default=0.0),
    "detuning_feedthrough_pressure_hz_per_mbar": RomField(
        Bound("residual pressure detuning", "Hz/mbar", lo=-1e12, hi=1e12), per_mode=False,
        default=0.0),
}
#: The fields of a ROM that are config keys' values, checked by those keys' rules (``rom.bc``, ...)
ROM_KEYS = ("bc", "normalisation")
#: Largest magnitude of each numeric field (from :data:`ROM_FIELDS`).
ROM_LIMITS = {name: f.bound.hi for name, f in ROM_FIELDS.items() if f.bound.hi is not None
              and name != "damping_ratio"}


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


def _per_mode(parameter: str, value: Any) -> np.ndarray:
    """A JSON list of numbers (``bool`` is not a number here) or a 1-D array, as floats."""
    if not (isinstance(value, np.ndarray) or isinstance(value, list) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise InputError(parameter, "must be a list of numbers (one per mode)")
    try:
        arr = np.asarray(value, dtype=float)
    except OverflowError:  # an integer beyond the float range
        raise InputError(parameter, "must be finite numbers (an integer beyond the float range)") from None
    if arr.ndim != 1:
        raise InputError(parameter, f"must be a list of numbers (one per mode), got shape {arr.shape}")
    return arr


def check_rom_fields(data: Mapping[str, Any], where: str = "rom",
                     max_modes: int | None = None) -> dict[str, Any]:
    """Check the fields of a ROM against :data:`ROM_FIELDS` and the ``rom.*`` config rules.

    Parameters
    ----------
    data : mapping
        A ``rom.json`` object, or the fields of a :class:`ModalROM`.
    where : str
        ``"rom"`` (a model in memory) or the file, named in the messages.
    max_modes : int, optional
        Most modes allowed (checked before any other per-mode field).

    Returns
    -------
    dict
        ``bc``, ``normalisation`` and every field of :data:`ROM_FIELDS` (arrays, floats, None).

    Raises
    ------
    InputError
        Naming the field (``path: field``), the value and what is allowed.
    """
    for name in (*ROM_KEYS, *ROM_FIELDS):
        if name not in data and getattr(ROM_FIELDS.get(name), "default", REQUIRED) == REQUIRED:
            raise InputError(_key(where, name), "missing")
    out = {name: validate_value(f"rom.{name}", data[name], _key(where, name)) for name in ROM_KEYS}
    k = None
    for name, f in ROM_FIELDS.items():
        parameter = _key(where, name)
        value = data.get(name, f.default)
        if value is None and f.default is None:
            out[name] = None
        elif not f.per_mode:
            out[name] = check_value(parameter, value, float, f.bound)
        else:
            arr = _per_mode(parameter, value)
            if k is None:  # frequencies_hz, the first: the number of modes
                k = arr.size
                if k == 0:
                    raise InputError(parameter, "the ROM has no modes")
                if max_modes is not None and k > max_modes:
                    raise InputError(parameter, f"holds {k} modes; at most {max_modes} are "
                                                "allowed here")
            elif arr.size != k:
                raise InputError(parameter, f"must have {k} entries (one per mode), got {arr.size}")
            out[name] = check_array(parameter, arr, f.bound)
    return out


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
    b_lorentz: np.ndarray | None = None
    b_pressure: np.ndarray | None = None
    feedthrough_lorentz_m_per_mv_m2: float = 0.0
    detuning_feedthrough_lorentz_hz_per_mv_m2: float = 0.0
    feedthrough_pressure_m_per_mbar: float = 0.0
    detuning_feedthrough_pressure_hz_per_mbar: float = 0.0

    def __post_init__(self) -> None:
        for name in ("frequencies_hz", "modal_mass_kg", "damping_ratio", "b", "c"):
            setattr(self, name, np.atleast_1d(np.asarray(getattr(self, name), dtype=float)))
        own = {f.name for f in dataclasses.fields(self)}
        for name, f in ROM_FIELDS.items():
            if name not in own:  # modal_stiffness_n_per_m: derived
                continue
            value = getattr(self, name)
            if not f.per_mode:
                setattr(self, name, float(value))
            elif value is not None:
                setattr(self, name, np.atleast_1d(np.asarray(value, dtype=float)))
        self.validate()

    # ---------------------------------------------------------------- checks
    def validate(self) -> None:
        """Every field against :func:`check_rom_fields`; raises :class:`InputError`."""
        check_rom_fields({**vars(self), "modal_stiffness_n_per_m": None})
        if not isinstance(self.source, dict):
            raise InputError("rom.source", "must be a JSON object")
        if not isinstance(self.mode_info, list) or not all(isinstance(m, dict) for m in self.mode_info):
            raise InputError("rom.mode_info", "must be a list of JSON objects (one per mode)")
        if self.mode_info and len(self.mode_info) != self.n_modes:
            raise InputError("rom.mode_info", f"must have {self.n_modes} entries (one per mode), "
                                              f"got {len(self.mode_info)}")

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

    @property
    def has_loads(self) -> bool:
        """True when the ROM carries the Lorentz and helium-pressure inputs (``cavityrom.rom/3``)."""
        return self.b_lorentz is not None and self.b_pressure is not None

    @property
    def lorentz_coefficients_hz_per_mv_m2(self) -> np.ndarray:
        """K_L,i = c_det,i b_L,i / k_i per mode (Hz/(MV/m)²); their sum plus
        :attr:`detuning_feedthrough_lorentz_hz_per_mv_m2` is the static K_L of the support."""
        if not (self.has_loads and self.has_detuning):
            raise InputError("rom.b_lorentz", "this ROM has no Lorentz input or no detuning row "
                                              "(a cavityrom.rom/1 or /2 file)")
        return self.c_detuning_hz_per_unit * self.b_lorentz / self.modal_stiffness_n_per_m

    def io_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list, list]:
        """``(A, B, C, D, inputs, outputs)`` of every input and output the ROM has.

        Inputs ``u`` (N) and, with :attr:`has_loads`, ``eacc2`` ((MV/m)²) and ``p_he`` (mbar);
        outputs ``y`` (m) and, with :attr:`has_detuning`, ``df`` (Hz). State Δ = [δ; δ'].
        """
        A, B, C, D = self.state_matrices()
        inputs = ["u"]
        d_rows = [[self.feedthrough_m_per_n], [self.detuning_feedthrough_hz_per_n]]
        if self.has_loads:
            k = self.n_modes
            B = np.column_stack([B[:, 0]] + [np.concatenate([np.zeros(k), v / self.modal_mass_kg])
                                             for v in (self.b_lorentz, self.b_pressure)])
            d_rows = [[self.feedthrough_m_per_n, self.feedthrough_lorentz_m_per_mv_m2,
                       self.feedthrough_pressure_m_per_mbar],
                      [self.detuning_feedthrough_hz_per_n, self.detuning_feedthrough_lorentz_hz_per_mv_m2,
                       self.detuning_feedthrough_pressure_hz_per_mbar]]
            inputs += ["eacc2", "p_he"]
        outputs = ["y"]
        D = np.array(d_rows[:1])
        if self.has_detuning:
            C = np.vstack([C, np.concatenate([self.c_detuning_hz_per_unit, np.zeros(self.n_modes)])])
            D = np.array(d_rows)
            outputs.append("df")
        return A, B, C, D, inputs, outputs

    def to_statespace(self):
        """python-control ``StateSpace`` of :meth:`io_matrices`: inputs tuner force u (N) and,
        when :attr:`has_loads`, Eacc² ((MV/m)²) and helium pressure (mbar); outputs end
        displacement y (m) and, when :attr:`has_detuning`, the π-mode detuning ``df`` (Hz)."""
        import control

        A, B, C, D, inputs, outputs = self.io_matrices()
        return control.ss(A, B, C, D, inputs=inputs, outputs=outputs,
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
            "b_lorentz": self.b_lorentz,
            "b_pressure": self.b_pressure,
            "feedthrough_lorentz_m_per_mv_m2": self.feedthrough_lorentz_m_per_mv_m2,
            "detuning_feedthrough_lorentz_hz_per_mv_m2": self.detuning_feedthrough_lorentz_hz_per_mv_m2,
            "feedthrough_pressure_m_per_mbar": self.feedthrough_pressure_m_per_mbar,
            "detuning_feedthrough_pressure_hz_per_mbar": self.detuning_feedthrough_pressure_hz_per_mbar,
            "lorentz_coefficients_hz_per_mv_m2": (self.lorentz_coefficients_hz_per_mv_m2
                                                  if self.has_loads and self.has_detuning else None),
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
                "b_lorentz": "modal force per (MV/m)^2 of Eacc^2 (as b, per N of tuner force)",
                "b_pressure": "modal force per mbar of helium pressure (as b, per N of tuner force)",
                "lorentz_coefficients_hz_per_mv_m2": "K_L,i = c_detuning_i b_lorentz_i / k_i",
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
        fields = check_rom_fields(data, where, max_modes)
        k_file = fields.pop("modal_stiffness_n_per_m")
        if (fields["b_lorentz"] is None) != (fields["b_pressure"] is None):
            raise InputError(_key(where, "b_lorentz"), "b_lorentz and b_pressure come together "
                                                       "(both numbers or both null)")
        try:
            rom = cls(**fields, source=data.get("source", {}), mode_info=data.get("mode_info", []))
        except InputError as exc:
            raise InputError(_key(where, exc.parameter.removeprefix("rom.")), exc.message) from None
        if k_file is not None and not np.allclose(k_file, rom.modal_stiffness_n_per_m, rtol=1e-9):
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
        A, B, C, Dss, inputs, outputs = self.io_matrices()
        return {
            "schema": ROM_SCHEMA, "bc": self.bc, "normalisation": self.normalisation,
            "frequencies_hz": self.frequencies_hz[:, None], "damping_ratio": self.damping_ratio[:, None],
            "M": M, "K": K, "D": D, "b": self.b[:, None], "c": self.c[None, :],
            "feedthrough_m_per_n": self.feedthrough_m_per_n,
            "A": A, "B": B, "C": C, "Dss": Dss, "inputs": inputs, "outputs": outputs,
            **({} if not self.has_loads else {
                "b_lorentz": self.b_lorentz[:, None], "b_pressure": self.b_pressure[:, None]}),
            **({} if not self.has_detuning else {
                "c_detuning": self.c_detuning_hz_per_unit[None, :],
                "detuning_feedthrough_hz_per_n": self.detuning_feedthrough_hz_per_n}),
            "source_json": json.dumps(to_jsonable(self.source)),
        }

    def save_mat(self, path: str | Path) -> Path:
        """Write ``rom.mat`` for MATLAB users (scipy.io.savemat, atomically).

        In MATLAB: ``S = load('rom.mat'); sys = ss(S.A, S.B, S.C, S.Dss);`` with every input
        (``S.inputs``: u, and eacc2, p_he for a ``/3`` ROM) and output (``S.outputs``: y, df).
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
