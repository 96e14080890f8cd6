"""Configuration: TOML -> typed, validated dataclasses.

The built-in default (``default.toml`` in this package) is the TESLA nine-cell niobium cavity.
A user file only needs the keys it changes; every key it gives must exist in the default (a typo
is an error, never silently ignored) and have the right type. Any key can be overridden from the
command line with ``--set section.key=value``.

Examples
--------
>>> cfg = load_config(overrides=["geometry.wall_thickness_mm=3.0"])
>>> cfg.geometry.wall_thickness_mm
3.0
>>> cfg.geometry.mid_cell.Req
103.353
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import InputError
from .supports import ACTUATED_SUPPORTS, SUPPORTS

__all__ = [
    "HalfCellConfig",
    "StiffeningRingsConfig",
    "GeometryConfig",
    "MaterialConfig",
    "MeshConfig",
    "ModesConfig",
    "RomConfig",
    "ControlConfig",
    "RFConfig",
    "SupportsConfig",
    "END_CLOSURES",
    "Config",
    "SUPPORTS",
    "ACTUATED_SUPPORTS",
    "ROM_KEEP_CHOICES",
    "load_config",
    "default_config",
    "config_from_dict",
]

#: Which longitudinal modes a ROM keeps (``rom.keep``).
ROM_KEEP_CHOICES = ("all", "driven", "observed", "driven-observed")
#: Boundary conditions of the RF stage at the cut beam-pipe ends (``rf.end_closure``).
END_CLOSURES = ("electric", "magnetic")


def _positive(name: str, value: float, unit: str = "") -> None:
    if not value > 0:
        raise InputError(name, f"must be > 0{(' ' + unit) if unit else ''}, got {value!r}")


@dataclass(frozen=True)
class HalfCellConfig:
    """Half-cell of an elliptical cavity, inner (RF) surface, all in mm.

    ``A``, ``B``: equator ellipse semi-axes along z and r; ``a``, ``b``: iris ellipse semi-axes
    along z and r; ``Ri``: iris radius; ``L``: half-cell length; ``Req``: equator radius.
    """

    A: float
    B: float
    a: float
    b: float
    Ri: float
    L: float
    Req: float

    def validate(self, prefix: str) -> None:
        for f in dataclasses.fields(self):
            _positive(f"{prefix}.{f.name}", getattr(self, f.name), "mm")
        if self.Req <= self.Ri:
            raise InputError(f"{prefix}.Req", f"must exceed Ri = {self.Ri} mm, got {self.Req}")


@dataclass(frozen=True)
class StiffeningRingsConfig:
    """Optional annular plates joining neighbouring cells at the iris (off by default).

    One plate at every iris between two cells (``cells - 1`` plates): ``thickness_mm`` along z,
    centred on the iris plane, from inside the wall up to ``outer_radius_mm``. Whether the sizes
    fit the cells is checked by :func:`cavityrom.geometry.build_geometry`.
    """

    enabled: bool = False
    outer_radius_mm: float = 54.0
    thickness_mm: float = 3.0

    def validate(self, prefix: str) -> None:
        _positive(f"{prefix}.outer_radius_mm", self.outer_radius_mm, "mm")
        _positive(f"{prefix}.thickness_mm", self.thickness_mm, "mm")


@dataclass(frozen=True)
class GeometryConfig:
    """Cavity shape: cell count, wall, beam pipes and the three half-cell shapes.

    Only range checks live here; the geometric feasibility (a tangent wall exists, the offset wall
    does not self-intersect, half-cells join) is checked by
    :func:`cavityrom.geometry.build_geometry`, which raises :class:`InputError` naming the key.
    """

    cells: int
    wall_thickness_mm: float
    beam_pipe_radius_mm: float
    beam_pipe_length_mm: tuple[float, float]
    mid_cell: HalfCellConfig
    end_cell_left: HalfCellConfig
    end_cell_right: HalfCellConfig
    stiffening_rings: StiffeningRingsConfig = field(default_factory=StiffeningRingsConfig)

    def validate(self, prefix: str) -> None:
        if self.cells < 0:
            raise InputError(f"{prefix}.cells", f"must be an integer >= 0, got {self.cells}")
        _positive(f"{prefix}.wall_thickness_mm", self.wall_thickness_mm, "mm")
        _positive(f"{prefix}.beam_pipe_radius_mm", self.beam_pipe_radius_mm, "mm")
        if len(self.beam_pipe_length_mm) != 2:
            raise InputError(
                f"{prefix}.beam_pipe_length_mm",
                f"must be [left, right] (2 numbers), got {list(self.beam_pipe_length_mm)}",
            )
        for side, value in zip(("left", "right"), self.beam_pipe_length_mm):
            if not value >= 0:
                raise InputError(
                    f"{prefix}.beam_pipe_length_mm", f"{side} length must be >= 0 mm, got {value}"
                )
        if self.cells == 0 and sum(self.beam_pipe_length_mm) <= 0:
            raise InputError(
                f"{prefix}.beam_pipe_length_mm", "a plain tube (cells = 0) needs a length > 0 mm"
            )
        for name in ("mid_cell", "end_cell_left", "end_cell_right", "stiffening_rings"):
            getattr(self, name).validate(f"{prefix}.{name}")


@dataclass(frozen=True)
class MaterialConfig:
    """Linear isotropic elastic material (default: niobium, room temperature, handbook)."""

    youngs_modulus_gpa: float
    poisson_ratio: float
    density_kg_m3: float

    def validate(self, prefix: str) -> None:
        _positive(f"{prefix}.youngs_modulus_gpa", self.youngs_modulus_gpa, "GPa")
        _positive(f"{prefix}.density_kg_m3", self.density_kg_m3, "kg/m^3")
        if not -1.0 < self.poisson_ratio < 0.5:
            raise InputError(
                f"{prefix}.poisson_ratio", f"must lie in (-1, 0.5), got {self.poisson_ratio}"
            )

    @property
    def youngs_modulus_pa(self) -> float:
        return self.youngs_modulus_gpa * 1e9


@dataclass(frozen=True)
class MeshConfig:
    """Gmsh target element size."""

    size_mm: float

    def validate(self, prefix: str) -> None:
        _positive(f"{prefix}.size_mm", self.size_mm, "mm")


@dataclass(frozen=True)
class ModesConfig:
    """Which modes to compute: Fourier harmonics, elastic modes per harmonic and support."""

    harmonics: tuple[int, ...]
    count: int
    supports: tuple[str, ...] = SUPPORTS

    def validate(self, prefix: str) -> None:
        if not self.harmonics:
            raise InputError(f"{prefix}.harmonics", "must list at least one harmonic n >= 0")
        for n in self.harmonics:
            if n < 0:
                raise InputError(f"{prefix}.harmonics", f"harmonics must be >= 0, got {n}")
        if self.count <= 0:
            raise InputError(f"{prefix}.count", f"must be an integer > 0, got {self.count}")
        if not self.supports:
            raise InputError(f"{prefix}.supports", f"must list at least one of {', '.join(SUPPORTS)}")
        for s in self.supports:
            if s not in SUPPORTS:
                raise InputError(
                    f"{prefix}.supports", f"unknown support {s!r}; allowed: {', '.join(SUPPORTS)}"
                )


@dataclass(frozen=True)
class RomConfig:
    """Reduced-order model of the longitudinal modes (paper eqs. 18-34)."""

    bc: str = "mid-fixed"
    modes: int = 3
    fmax_hz: float = 0.0
    damping_ratio: float = 0.01
    normalisation: str = "mass"
    static_correction: bool = True
    keep: str = "driven-observed"

    def validate(self, prefix: str) -> None:
        if self.keep not in ROM_KEEP_CHOICES:
            raise InputError(
                f"{prefix}.keep",
                f"must be 'all', 'driven', 'observed' or 'driven-observed', got {self.keep!r}",
            )
        if self.bc not in ACTUATED_SUPPORTS:
            raise InputError(
                f"{prefix}.bc",
                f"must be one of {', '.join(ACTUATED_SUPPORTS)} (a clamped end cannot be "
                f"actuated, so fixed-fixed has no ROM), got {self.bc!r}",
            )
        if self.modes <= 0 and self.fmax_hz <= 0:
            raise InputError(f"{prefix}.modes", "must be > 0 unless fmax_hz > 0")
        if self.fmax_hz < 0:
            raise InputError(f"{prefix}.fmax_hz", f"must be >= 0 Hz, got {self.fmax_hz}")
        if not 0 <= self.damping_ratio < 1:
            raise InputError(f"{prefix}.damping_ratio", f"must lie in [0, 1), got {self.damping_ratio}")
        if self.normalisation not in ("mass", "sensor"):
            raise InputError(
                f"{prefix}.normalisation", f"must be 'mass' or 'sensor', got {self.normalisation!r}"
            )


@dataclass(frozen=True)
class ControlConfig:
    """Observer-based Lyapunov controller and its closed-loop simulation (paper Sections 4-5).

    ``gamma`` is the velocity-feedback gain of u = -gamma b^T d(delta)/dt in N s/m per unit of
    b^T d(delta)/dt; 0 selects the smallest gain for which the observer-based loop on the design
    ROM attenuates every kept mode's resonance by ``target_attenuation_db``. Default observer
    poles: each mode's pair at damping ratio ``observer_damping_ratio`` and natural frequency
    ``observer_frequency_ratio`` times the mode's own; ``observer_poles`` overrides them, one
    ``[re, im]`` (rad/s) per pole, a non-real pole standing for itself and its conjugate.
    ``sensor_noise_m`` (rms) and ``disturbance_force_n`` tune the Kalman filter (``observer =
    "kalman"``). ``duration_s = 0`` picks a simulated time long enough for the slowest transient.
    """

    gamma: float = 0.0
    target_attenuation_db: float = 24.0
    observer: str = "place"
    observer_damping_ratio: float = 0.7
    observer_frequency_ratio: float = 4.0
    observer_poles: tuple[tuple[float, float], ...] = ()
    sensor_noise_m: float = 1e-9
    disturbance_force_n: float = 1.0
    duration_s: float = 0.0
    spillover_fmax_hz: float = 5000.0

    def validate(self, prefix: str) -> None:
        if self.gamma < 0:
            raise InputError(f"{prefix}.gamma", f"must be > 0 N s/m (or 0 = automatic), got {self.gamma}")
        if self.gamma == 0 and not 0 < self.target_attenuation_db <= 80:
            raise InputError(
                f"{prefix}.target_attenuation_db", f"must lie in (0, 80] dB, got {self.target_attenuation_db}"
            )
        if self.observer not in ("place", "kalman"):
            raise InputError(f"{prefix}.observer", f"must be 'place' or 'kalman', got {self.observer!r}")
        if not 0 < self.observer_damping_ratio < 1:
            raise InputError(
                f"{prefix}.observer_damping_ratio",
                f"must lie in (0, 1), got {self.observer_damping_ratio}",
            )
        if not 0 < self.observer_frequency_ratio <= 100:
            raise InputError(
                f"{prefix}.observer_frequency_ratio",
                f"must lie in (0, 100], got {self.observer_frequency_ratio}",
            )
        for i, (re, im) in enumerate(self.observer_poles):
            if not re < 0:
                raise InputError(
                    f"{prefix}.observer_poles",
                    f"pole {i} = {re}{im:+}j rad/s is not in the open left half-plane (real part must be < 0)",
                )
        _positive(f"{prefix}.sensor_noise_m", self.sensor_noise_m, "m")
        if self.disturbance_force_n < 0:
            raise InputError(f"{prefix}.disturbance_force_n", f"must be >= 0 N, got {self.disturbance_force_n}")
        if not self.duration_s >= 0:
            raise InputError(f"{prefix}.duration_s", f"must be >= 0 s (0 = automatic), got {self.duration_s}")
        _positive(f"{prefix}.spillover_fmax_hz", self.spillover_fmax_hz, "Hz")


@dataclass(frozen=True)
class RFConfig:
    """Accelerating-mode (TM0 monopole) RF solve of the inner contour (``cavityrom rf``).

    ``mesh_size_mm`` is the element size in the vacuum, ``wall_mesh_size_mm`` the size on the
    metal wall (surface fields). ``end_closure``: wall at the cut beam-pipe ends, ``electric``
    (tangential E = 0, natural for H_phi) or ``magnetic`` (H_phi = 0). ``modes``: TM0 modes
    computed from the lowest up, 0 = as many as cells (the TM010 passband); more shows the next
    band. ``target_frequency_hz``: pi-mode frequency that ``--tune`` adjusts the equators to.
    ``loaded_q``: the assumed loaded Q of the cavity with its input coupler (bandwidth
    f / Q_L), used by the detuning stage to compare detuning with the half bandwidth.
    """

    mesh_size_mm: float = 4.0
    wall_mesh_size_mm: float = 1.0
    end_closure: str = "electric"
    target_frequency_hz: float = 1.3e9
    modes: int = 0
    loaded_q: float = 1e6

    def validate(self, prefix: str) -> None:
        _positive(f"{prefix}.mesh_size_mm", self.mesh_size_mm, "mm")
        _positive(f"{prefix}.wall_mesh_size_mm", self.wall_mesh_size_mm, "mm")
        if self.wall_mesh_size_mm > self.mesh_size_mm:
            raise InputError(f"{prefix}.wall_mesh_size_mm",
                             f"must be <= {prefix}.mesh_size_mm = {self.mesh_size_mm:g} mm, "
                             f"got {self.wall_mesh_size_mm:g}")
        if self.end_closure not in END_CLOSURES:
            raise InputError(f"{prefix}.end_closure",
                             f"must be 'electric' or 'magnetic', got {self.end_closure!r}")
        _positive(f"{prefix}.target_frequency_hz", self.target_frequency_hz, "Hz")
        if self.modes < 0:
            raise InputError(f"{prefix}.modes", f"must be an integer >= 0 (0 = one per cell), got {self.modes}")
        _positive(f"{prefix}.loaded_q", self.loaded_q)


@dataclass(frozen=True)
class SupportsConfig:
    """Elastic end support (issue 13): an axial spring between an end face and ground.

    ``end_spring``: on (true) or ideal clamps (false, default). ``end_spring_n_per_m``: its
    stiffness k_end (N/m, > 0, checked even when off). Which end of which support gets it:
    :mod:`cavityrom.fem.springs` (fixed-free: the right end; fixed-fixed: the left end).
    """

    end_spring: bool = False
    end_spring_n_per_m: float = 1e8

    def validate(self, prefix: str) -> None:
        k = self.end_spring_n_per_m
        if not (isinstance(k, (int, float)) and not isinstance(k, bool) and k > 0 and k < float("inf")):
            raise InputError(f"{prefix}.end_spring_n_per_m",
                             f"must be a finite axial stiffness > 0 N/m, got {k!r}")


@dataclass(frozen=True)
class Config:
    """The whole configuration, one dataclass per TOML section."""

    geometry: GeometryConfig
    material: MaterialConfig
    mesh: MeshConfig
    modes: ModesConfig
    rom: RomConfig
    control: ControlConfig
    rf: RFConfig = field(default_factory=RFConfig)
    supports: SupportsConfig = field(default_factory=SupportsConfig)

    def validate(self) -> None:
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate(f.name)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for tuples), as a TOML or JSON file would hold it."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def replace(self, **sections: Any) -> "Config":
        """A copy with whole sections replaced, validated."""
        new = dataclasses.replace(self, **sections)
        new.validate()
        return new

    def digest(self, *extra: str) -> str:
        """Content hash of the config and the code version (decides stage reuse)."""
        from . import __version__

        text = json.dumps(self.to_dict(), sort_keys=True) + __version__ + "".join(extra)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------
# building dataclasses from nested dicts, with type checks that name the key


def _coerce(name: str, value: Any, tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise InputError(name, f"must be a table of keys, got {value!r}")
        return _build(tp, value, name)
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(name, f"must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(name, f"must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(name, f"must be a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise InputError(name, f"must be a string, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise InputError(name, f"must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(f"{name}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(value) != len(args):
            raise InputError(name, f"must be a list of {len(args)} values, got {list(value)}")
        return tuple(_coerce(f"{name}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args)))
    raise TypeError(f"unsupported config type {tp!r} for {name}")  # programming error


def _build(cls: type, data: dict[str, Any], prefix: str) -> Any:
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            where = f"{prefix}.{key}" if prefix else key
            raise InputError(where, f"unknown key; allowed here: {', '.join(sorted(names))}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        where = f"{prefix}.{f.name}" if prefix else f.name
        if f.name not in data:
            raise InputError(where, "missing")
        kwargs[f.name] = _coerce(where, data[f.name], hints[f.name])
    return cls(**kwargs)


def _merge(base: dict[str, Any], update: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out = dict(base)
    for key, value in update.items():
        where = f"{prefix}.{key}" if prefix else key
        if key not in base:
            raise InputError(where, f"unknown key; allowed here: {', '.join(sorted(base))}")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise InputError(where, f"must be a table of keys, got {value!r}")
            out[key] = _merge(base[key], value, where)
        else:
            out[key] = value
    return out


def _default_dict() -> dict[str, Any]:
    text = resources.files("cavityrom").joinpath("default.toml").read_text()
    return tomllib.loads(text)


def _parse_override(item: str) -> dict[str, Any]:
    if "=" not in item:
        raise InputError("--set", f"expects KEY=VALUE, got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set rom.bc=fixed-free
    nested: dict[str, Any] = {}
    node = nested
    parts = key.split(".")
    if not all(parts):
        raise InputError("--set", f"bad key {key!r}")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return nested


def config_from_dict(data: dict[str, Any]) -> Config:
    """Build and validate a :class:`Config` from a (partial) nested dict over the defaults."""
    cfg = _build(Config, _merge(_default_dict(), data), "")
    cfg.validate()
    return cfg


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> Config:
    """Read a TOML file over the built-in defaults, apply ``KEY=VALUE`` overrides, validate.

    Parameters
    ----------
    path : str or Path, optional
        User TOML file; ``None`` gives the built-in TESLA cavity.
    overrides : list of str, optional
        ``"section.key=value"`` items, values in TOML syntax (bare words are strings).

    Raises
    ------
    InputError
        Unknown key, wrong type or a value outside its allowed range; the message names the key.
    """
    data = _default_dict()
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise InputError("--config", f"no such file: {path}")
        try:
            user = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise InputError("--config", f"{path} is not valid TOML: {exc}") from None
        data = _merge(data, user)
    for item in overrides or []:
        data = _merge(data, _parse_override(item))
    cfg = _build(Config, data, "")
    cfg.validate()
    return cfg


def default_config() -> Config:
    """The built-in TESLA nine-cell niobium configuration."""
    return load_config()
