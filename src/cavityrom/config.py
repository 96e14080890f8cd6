"""Configuration: TOML -> typed, validated dataclasses.

The built-in default (``default.toml`` in this package) is the TESLA nine-cell niobium cavity.
A user file only needs the keys it changes; every key it gives must exist in the default (a typo
is an error, never silently ignored) and have the right type. Any key can be overridden from the
command line with ``--set section.key=value``.

Every key declares, next to its documentation, its type, its unit and its allowed range
(:func:`spec` -> :class:`Bound` in the field's metadata). One generic validator
(:func:`check_fields`) checks every declared key: non-finite numbers are refused everywhere,
integers must be integers, numbers must lie in their range, strings among their choices. Checks
that involve two keys (``Req > Ri``, ...) live in each section's :meth:`~ConfigSection.cross_check`.
The same declarations serve ``--set``, TOML files, sweep specs and calibration bounds:
:func:`key_spec` returns a key's declaration and :func:`validate_value` checks one value. They
are the only statement of each rule: the command-line options that stand for a key and the
library functions that take the same quantity (``check_gamma``, ``check_rom_bc``,
``check_spring``, ``check_harmonic`` ...) call :func:`validate_value` with the name the user
typed (``parameter="--gamma"``); :func:`check_value` / :func:`check_array` check a value against
any :class:`Bound` (the ROM and modes files declare theirs the same way).
:mod:`cavityrom.config_schema` turns the declarations into a JSON Schema, and
:func:`effective_config` tells where each value came from (``cavityrom config --schema``,
``cavityrom config --show``).

A new section (e.g. ``[rf]``) subclasses :class:`ConfigSection`, declares each field with
:func:`spec` and adds itself to :class:`Config`; its keys are then checked like all others.

Examples
--------
>>> cfg = load_config(overrides=["geometry.wall_thickness_mm=3.0"])
>>> cfg.geometry.wall_thickness_mm
3.0
>>> cfg.geometry.mid_cell.Req
103.353
>>> key_spec("geometry.wall_thickness_mm").bound.allowed()
'a number in (0, 100] mm'
>>> validate_value("mesh.size_mm", 2)
2.0
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import numbers
import tomllib
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ._version import __version__
from .errors import InputError
from .supports import ACTUATED_SUPPORTS, SUPPORTS

__all__ = [
    "Bound",
    "KeySpec",
    "spec",
    "check_fields",
    "key_spec",
    "key_specs",
    "allowed_values",
    "validate_value",
    "check_value",
    "check_array",
    "build_section",
    "describe_keys",
    "ConfigSection",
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
    "LimitsConfig",
    "Config",
    "SUPPORTS",
    "ACTUATED_SUPPORTS",
    "ROM_KEEP_CHOICES",
    "MAX_DESIGN_ROM_MODES",
    "load_config",
    "effective_config",
    "SOURCES",
    "default_config",
    "config_from_dict",
    "read_text_file",
]

#: Which longitudinal modes a ROM keeps (``rom.keep``).
ROM_KEEP_CHOICES = ("all", "driven", "observed", "driven-observed")
#: Boundary conditions of the RF stage at the cut beam-pipe ends (``rf.end_closure``).
END_CLOSURES = ("electric", "magnetic")
#: Largest design ROM the controller takes: pole placement of the 2k observer poles of a
#: single-output model is ill-conditioned beyond this (measured: 40 modes, the SVD in
#: python-control's place does not converge; 10-30 modes already give an unstable observer).
MAX_DESIGN_ROM_MODES = 30
#: Shortest beam pipe (mm) other than none: a shorter one is a degenerate contour segment.
MIN_PIPE_LENGTH_MM = 0.01
#: Largest config file read (bytes): a config is a few kB; anything far larger is not one.
MAX_CONFIG_BYTES = 1_000_000


# ----------------------------------------------------------------------------------------
# declarations: type, unit, range and documentation of every key


def _fmt(value: Any) -> str:
    """A value as the user wrote it: ``inf``, ``1e+300``, ``'pinned'``, ``[1.0, 2.0]``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, str):
        return repr(value)
    return repr(value)


def _num(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Bound:
    """What one config key allows; the value of ``metadata["bound"]`` of its dataclass field.

    Parameters
    ----------
    doc : str
        What the key means (one line, the user's terms).
    unit : str
        Unit of the number (``"mm"``, ``"Hz"``, ...), ``""`` for dimensionless.
    lo, hi : float, optional
        Range of the number (or of every number of a list); ``None`` = unbounded on that side.
        Numbers are always required to be finite.
    lo_open, hi_open : bool
        Exclude the end point (``(0, 100]`` is ``lo=0, lo_open=True, hi=100``).
    choices : tuple of str, optional
        Allowed strings.
    items : (int, int), optional
        Allowed number of entries of a list key (min, max).
    why : str
        Reason appended to a refusal (e.g. why fixed-fixed has no ROM).
    auto : float, optional
        The value that selects the automatic choice (or "off"), e.g. ``control.gamma = 0``. A
        command-line option standing for the key gives a value itself and refuses it
        (:meth:`given`).
    """

    doc: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    items: tuple[int, int] | None = None
    why: str = ""
    auto: float | None = None

    def given(self) -> "Bound":
        """The bound of an explicit value: :attr:`auto` excluded (``[0, 1e9]`` -> ``(0, 1e9]``)."""
        if self.auto is None:
            return self
        if self.auto != self.lo:  # pragma: no cover - declaration error
            raise TypeError(f"auto = {self.auto} must be the lower end of the range")
        return dataclasses.replace(self, lo_open=True, auto=None,
                                   why=self.why or f"{_num(self.auto)} = automatic or off: a config value, "
                                                   "not an explicit one")

    def range_text(self) -> str:
        """``(0, 100] mm``, ``>= 0 Hz``, or ``""`` when unbounded."""
        unit = f" {self.unit}" if self.unit else ""
        if self.lo is not None and self.hi is not None:
            return (f"{'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}"
                    f"{')' if self.hi_open else ']'}{unit}")
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_num(self.lo)}{unit}"
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {_num(self.hi)}{unit}"
        return ""

    def allowed(self, tp: Any = float) -> str:
        """What is allowed, in words: ``'a number in (0, 100] mm'``."""
        if self.choices is not None:
            return "one of " + ", ".join(self.choices)
        rng = self.range_text()
        noun = {bool: "true or false", int: "an integer", str: "a string"}.get(tp, "a number")
        if tp is bool or not rng:
            return noun
        return f"{noun} in {rng}" if rng[0] in "([" else f"{noun} {rng}"

    def in_range(self, x: float) -> bool:
        """True when ``x`` lies in the declared range."""
        if self.lo is not None and not (x > self.lo if self.lo_open else x >= self.lo):
            return False
        return self.hi is None or (x < self.hi if self.hi_open else x <= self.hi)


@dataclass(frozen=True)
class KeySpec:
    """The declaration of one leaf key: dotted name, annotation, :class:`Bound`, default."""

    key: str
    type: Any
    bound: Bound
    default: Any = dataclasses.MISSING


def spec(doc: str, unit: str = "", *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False, hi_open: bool = False, choices: tuple[str, ...] | None = None,
         items: tuple[int, int] | None = None, why: str = "", auto: float | None = None,
         default: Any = dataclasses.MISSING, default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field carrying its :class:`Bound` (the one place a key is declared).

    Parameters
    ----------
    doc, unit, lo, hi, lo_open, hi_open, choices, items, why, auto
        The fields of :class:`Bound`.
    default, default_factory
        As :func:`dataclasses.field`.

    Returns
    -------
    dataclasses.Field
    """
    bound = Bound(doc, unit, lo, hi, lo_open, hi_open, choices, items, why, auto)
    return field(default=default, default_factory=default_factory, metadata={"bound": bound})


_UNDECLARED = Bound("")  # a field without spec(): type and finiteness are still checked


def _refuse(name: str, bound: Bound, text: str) -> None:
    raise InputError(name, text + (f" ({bound.why})" if bound.why else ""))


def _check_value(name: str, value: Any, tp: Any, bound: Bound, where: str = "") -> None:
    """Check one value against its annotation and bound; ``where`` = ``"item 2 "`` in lists."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            _refuse(name, bound, f"must be a list, got {_fmt(value)}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            lo, hi = bound.items or (0, None)
            if len(value) < lo or (hi is not None and len(value) > hi):
                count = f"{lo} to {hi}" if hi is not None else f"at least {lo}"
                _refuse(name, bound, f"must list {count} entries, got {len(value)}")
            types = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                _refuse(name, bound, f"must be a list of {len(args)} values, got {_fmt(value)}")
            types = list(args)
        for i, (v, t) in enumerate(zip(value, types)):
            _check_value(name, v, t, bound, f"{where}item {i} ")
        return
    def refuse(allowed: str) -> None:
        _refuse(name, bound, f"{where}must be {allowed}, got {_fmt(value)}")

    if tp is bool:
        if not isinstance(value, bool):
            refuse("true or false")
        return
    if tp is str:
        if not isinstance(value, str):
            refuse("a string")
        if bound.choices is not None and value not in bound.choices:
            refuse(bound.allowed(str))
        return
    if tp is int:
        if type(value) is not int and (isinstance(value, bool)
                                       or not isinstance(value, numbers.Integral)):
            refuse(bound.allowed(int))
    elif tp is float:
        if type(value) is not float and (isinstance(value, bool)
                                         or not isinstance(value, numbers.Real)):
            refuse(bound.allowed(float))
        if not math.isfinite(value):
            refuse(bound.allowed(float).replace("a number", "a finite number", 1))
    else:  # pragma: no cover - programming error
        raise TypeError(f"unsupported config type {tp!r} for {name}")
    if not bound.in_range(value):
        refuse(bound.allowed(tp))


def check_fields(obj: Any, prefix: str) -> None:
    """Check every field of a config dataclass against its declaration (nested sections too).

    Parameters
    ----------
    obj : dataclass instance
        A config section.
    prefix : str
        Its dotted name (``"geometry"``), used in the messages.

    Raises
    ------
    InputError
        Naming the first key whose value is of the wrong type, not finite or out of range.
    """
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        name = f"{prefix}.{f.name}" if prefix else f.name
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(hints[f.name]):
            if isinstance(value, ConfigSection):
                value.validate(name)
            else:
                check_fields(value, name)
            continue
        _check_value(name, value, hints[f.name], f.metadata.get("bound", _UNDECLARED))


class ConfigSection:
    """Base of every config section: :meth:`validate` = declared bounds, then cross-checks."""

    def validate(self, prefix: str) -> None:
        """Check every key against its :func:`spec`, then :meth:`cross_check`."""
        check_fields(self, prefix)
        self.cross_check(prefix)

    def cross_check(self, prefix: str) -> None:
        """Checks that involve more than one key (none by default)."""


def _mm(doc: str, hi: float = 2000.0, **kw: Any) -> Any:
    return spec(doc, "mm", lo=0.0, lo_open=True, hi=hi, **kw)


# ----------------------------------------------------------------------------------------
# the sections


@dataclass(frozen=True)
class HalfCellConfig(ConfigSection):
    """Half-cell of an elliptical cavity, inner (RF) surface, all in mm.

    ``A``, ``B``: equator ellipse semi-axes along z and r; ``a``, ``b``: iris ellipse semi-axes
    along z and r; ``Ri``: iris radius; ``L``: half-cell length; ``Req``: equator radius.
    """

    A: float = _mm("equator ellipse semi-axis along the axis")
    B: float = _mm("equator ellipse semi-axis along the radius")
    a: float = _mm("iris ellipse semi-axis along the axis")
    b: float = _mm("iris ellipse semi-axis along the radius")
    Ri: float = _mm("iris radius")
    L: float = _mm("half-cell length (iris plane to equator plane)")
    Req: float = _mm("equator radius")

    def cross_check(self, prefix: str) -> None:
        if self.Req <= self.Ri:
            raise InputError(f"{prefix}.Req", f"must exceed Ri = {self.Ri:g} mm, got {self.Req:g}")


@dataclass(frozen=True)
class StiffeningRingsConfig(ConfigSection):
    """Optional annular plates joining neighbouring cells at the iris (off by default).

    One plate at every iris between two cells (``cells - 1`` plates): ``thickness_mm`` along z,
    centred on the iris plane, from inside the wall up to ``outer_radius_mm``. Whether the sizes
    fit the cells is checked by :func:`cavityrom.geometry.build_geometry`.
    """

    enabled: bool = spec("add the plates", default=False)
    outer_radius_mm: float = _mm("outer radius of each plate", default=54.0)
    thickness_mm: float = _mm("plate thickness along the axis", hi=1000.0, default=3.0)


@dataclass(frozen=True)
class GeometryConfig(ConfigSection):
    """Cavity shape: cell count, wall, beam pipes and the three half-cell shapes.

    Only range checks live here; the geometric feasibility (a tangent wall exists, the offset wall
    does not self-intersect, half-cells join) is checked by
    :func:`cavityrom.geometry.build_geometry`, which raises :class:`InputError` naming the key.
    The size of the work (cells x mesh) is bounded by :mod:`cavityrom.geometry.budget`.
    """

    cells: int = spec("number of cells; 0 = a plain tube of beam-pipe radius", lo=0, hi=1000)
    wall_thickness_mm: float = _mm("wall thickness (normal offset of the RF surface)", hi=100.0)
    beam_pipe_radius_mm: float = _mm("inner radius of the beam pipes")
    beam_pipe_length_mm: tuple[float, float] = spec("beam-pipe lengths [left, right]", "mm",
                                                    lo=0.0, hi=10000.0)
    mid_cell: HalfCellConfig = spec("mid half-cell shape")
    end_cell_left: HalfCellConfig = spec("left end half-cell shape")
    end_cell_right: HalfCellConfig = spec("right end half-cell shape")
    stiffening_rings: StiffeningRingsConfig = spec("stiffening rings",
                                                   default_factory=StiffeningRingsConfig)
    end_mass_kg: tuple[float, float] = spec(
        "lumped mass on each end face [left, right] (flanges, end groups), moving with the face",
        "kg", lo=0.0, hi=1e4, default=(0.0, 0.0))

    def cross_check(self, prefix: str) -> None:
        for side, length in zip(("left", "right"), self.beam_pipe_length_mm):
            if 0 < length < MIN_PIPE_LENGTH_MM:
                raise InputError(f"{prefix}.beam_pipe_length_mm",
                                 f"the {side} pipe must be 0 (none) or at least "
                                 f"{MIN_PIPE_LENGTH_MM:g} mm long, got {length:g}")
        if self.cells == 0 and sum(self.beam_pipe_length_mm) <= 0:
            raise InputError(
                f"{prefix}.beam_pipe_length_mm", "a plain tube (cells = 0) needs a length > 0 mm"
            )


@dataclass(frozen=True)
class MaterialConfig(ConfigSection):
    """Linear isotropic elastic material (default: niobium, room temperature, handbook)."""

    youngs_modulus_gpa: float = spec("Young's modulus", "GPa", lo=0.0, lo_open=True, hi=2000.0)
    poisson_ratio: float = spec("Poisson's ratio", lo=-1.0, lo_open=True, hi=0.5, hi_open=True)
    density_kg_m3: float = spec("density", "kg/m^3", lo=0.0, lo_open=True, hi=30000.0)

    @property
    def youngs_modulus_pa(self) -> float:
        return self.youngs_modulus_gpa * 1e9


@dataclass(frozen=True)
class MeshConfig(ConfigSection):
    """Gmsh target element size."""

    size_mm: float = _mm("target element size of the r-z mesh", hi=100.0)


@dataclass(frozen=True)
class ModesConfig(ConfigSection):
    """Which modes to compute: Fourier harmonics, elastic modes per harmonic and support.

    Whether the mesh resolves a harmonic circumferentially is checked by
    :func:`cavityrom.geometry.budget.check_harmonics`.
    """

    harmonics: tuple[int, ...] = spec("Fourier harmonics n (0 = axisymmetric, 1 = bending, ...)",
                                      lo=0, hi=10000, items=(1, 64))
    count: int = spec("elastic modes per harmonic and support", lo=1, hi=1000)
    supports: tuple[str, ...] = spec("supports to solve", choices=SUPPORTS, items=(1, 4),
                                     default=SUPPORTS)


@dataclass(frozen=True)
class RomConfig(ConfigSection):
    """Reduced-order model of the longitudinal modes (paper eqs. 18-34)."""

    bc: str = spec("support of the ROM and of the controller", choices=ACTUATED_SUPPORTS,
                   why="a clamped end cannot be actuated, so fixed-fixed has no ROM",
                   default="mid-fixed")
    modes: int = spec("longitudinal modes kept (used when fmax_hz = 0)", lo=0,
                      hi=MAX_DESIGN_ROM_MODES, auto=0, default=3)
    fmax_hz: float = spec("keep the longitudinal modes up to this frequency instead; 0 = off",
                          "Hz", lo=0.0, hi=1e5, auto=0.0, default=0.0)
    damping_ratio: float = spec("modal damping ratio", lo=0.0, hi=1.0, hi_open=True, default=0.01)
    normalisation: str = spec("mass (M = I) or sensor (c = [1 ... 1], eq. 30)",
                              choices=("mass", "sensor"), default="mass")
    static_correction: bool = spec("residual flexibility of omitted modes as feedthrough",
                                   default=True)
    keep: str = spec("which longitudinal modes are kept", choices=ROM_KEEP_CHOICES,
                     default="driven-observed")

    def cross_check(self, prefix: str) -> None:
        if self.modes <= 0 and self.fmax_hz <= 0:
            raise InputError(f"{prefix}.modes", "must be > 0 unless fmax_hz > 0")


@dataclass(frozen=True)
class ControlConfig(ConfigSection):
    """Observer-based Lyapunov controller and its closed-loop simulation (paper Sections 4-5).

    ``gamma`` is the velocity-feedback gain of u = -gamma b^T d(delta)/dt in N s/m per unit of
    b^T d(delta)/dt; 0 selects the smallest gain for which the observer-based loop on the design
    ROM attenuates every kept mode's resonance by ``target_attenuation_db``. Default observer
    poles: each mode's pair at damping ratio ``observer_damping_ratio`` and natural frequency
    ``observer_frequency_ratio`` times the mode's own; ``observer_poles`` overrides them, one
    ``[re, im]`` (rad/s) per pole, a non-real pole standing for itself and its conjugate.
    ``sensor_noise_m`` (rms) and ``disturbance_force_n`` tune the Kalman filter (``observer =
    "kalman"``). ``duration_s = 0`` picks a simulated time long enough for the slowest transient;
    at most 60 s, so that the time grid (at most 400 000 samples,
    :data:`cavityrom.control.simulation.MAX_SAMPLES`) resolves the 300 Hz line with 20 samples
    per period (a longer run would alias the lines and write a response.csv of ~100 MB).
    """

    gamma: float = spec("Lyapunov velocity-feedback gain; 0 = automatic", "N s/m", lo=0.0,
                        hi=1e9, auto=0.0, default=0.0)
    target_attenuation_db: float = spec("automatic gain: attenuation at every kept mode", "dB",
                                        lo=0.0, lo_open=True, hi=80.0, default=24.0)
    observer: str = spec("Luenberger pole placement or Kalman filter", choices=("place", "kalman"),
                         default="place")
    observer_damping_ratio: float = spec("damping ratio of the default observer poles", lo=0.0,
                                         lo_open=True, hi=1.0, hi_open=True, default=0.7)
    observer_frequency_ratio: float = spec("default observer poles at this multiple of each "
                                           "mode's frequency", lo=0.0, lo_open=True, hi=100.0,
                                           default=4.0)
    observer_poles: tuple[tuple[float, float], ...] = spec(
        "user observer poles [[re, im], ...]", "rad/s", lo=-1e9, hi=1e9,
        items=(0, 4 * MAX_DESIGN_ROM_MODES), default=())
    sensor_noise_m: float = spec("rms sensor noise (Kalman filter only)", "m", lo=0.0,
                                 lo_open=True, hi=1e-2, default=1e-9)
    disturbance_force_n: float = spec("amplitude of each measured microphonic line", "N", lo=0.0,
                                      hi=1e6, default=1.0)
    duration_s: float = spec("simulated time; 0 = long enough for the slowest transient", "s",
                             lo=0.0, hi=60.0, auto=0.0, default=0.0)
    spillover_fmax_hz: float = spec("full-model check: longitudinal modes up to this frequency",
                                    "Hz", lo=0.0, lo_open=True, hi=20000.0, default=5000.0)

    def cross_check(self, prefix: str) -> None:
        for i, (re, im) in enumerate(self.observer_poles):
            if not re < 0:
                raise InputError(
                    f"{prefix}.observer_poles",
                    f"pole {i} = {re:g}{im:+g}j rad/s is not in the open left half-plane "
                    "(real part must be < 0)",
                )


@dataclass(frozen=True)
class LimitsConfig(ConfigSection):
    """Resource budget of one command (:mod:`cavityrom.geometry.budget`); 0 = automatic.

    Not part of :meth:`Config.digest`: the budget does not change any result.
    """

    memory_gb: float = spec("memory budget; 0 = 80 % of the memory available at start", "GB",
                            lo=0.0, hi=1e5, auto=0.0, default=0.0)
    time_s: float = spec("estimated-time budget; 0 = 3600 s", "s", lo=0.0, hi=1e7, auto=0.0,
                         default=0.0)


@dataclass(frozen=True)
class RFConfig(ConfigSection):
    """Accelerating-mode (TM0 monopole) RF solve of the inner contour (``cavityrom rf``).

    ``end_closure``: wall at the cut beam-pipe ends, ``electric`` (tangential E = 0, natural for
    H_phi) or ``magnetic`` (H_phi = 0). ``loaded_q``: the assumed loaded Q of the cavity with its
    input coupler (half bandwidth f / (2 Q_L)), used to judge detuning.
    """

    mesh_size_mm: float = _mm("element size in the vacuum", hi=50.0, default=4.0)
    wall_mesh_size_mm: float = _mm("element size on the metal wall (surface fields)", hi=50.0,
                                   default=1.0)
    end_closure: str = spec("boundary condition at the cut beam-pipe ends", choices=END_CLOSURES,
                            default="electric")
    target_frequency_hz: float = spec("pi-mode frequency that `cavityrom rf --tune` aims at", "Hz",
                                      lo=1e6, hi=1e12, default=1.3e9)
    modes: int = spec("TM0 modes computed from the lowest up; 0 = one per cell (the passband)",
                      lo=0, hi=200, auto=0, default=0)
    loaded_q: float = spec("assumed loaded Q (input coupler): half bandwidth f/(2 Q_L)",
                           lo=1.0, hi=1e13, default=1e6)

    def cross_check(self, prefix: str) -> None:
        if self.wall_mesh_size_mm > self.mesh_size_mm:
            raise InputError(f"{prefix}.wall_mesh_size_mm",
                             f"must be <= {prefix}.mesh_size_mm = {self.mesh_size_mm:g} mm, "
                             f"got {self.wall_mesh_size_mm:g}")


@dataclass(frozen=True)
class SupportsConfig(ConfigSection):
    """Elastic end support (issue 13): an axial spring between an end face and ground.

    ``end_spring``: on (true) or ideal clamps (false, default). ``end_spring_n_per_m``: its
    stiffness k_end (checked even when off). Which end of which support gets it:
    :mod:`cavityrom.fem.springs` (fixed-free: the right end; fixed-fixed: the left end).
    """

    end_spring: bool = spec("an axial spring replaces the end clamp (tuner / helium vessel)",
                            default=False)
    end_spring_n_per_m: float = spec("axial stiffness k_end of the end spring", "N/m", lo=0.0,
                                     lo_open=True, hi=1e14, default=1e8)


@dataclass(frozen=True)
class LLRFConfig(ConfigSection):
    """The cavity field under microphonics and the Lorentz force, with the loops closed (issue 21).

    The π mode's envelope (:mod:`cavityrom.llrf.cavity` states the convention) at
    ``gradient_mv_m`` with the beam (``beam_current_ma`` at ``beam_phase_deg`` from crest), Q_L
    from ``rf.loaded_q``. ``operation``: ``cw`` (the TRIUMF e-linac case: 10 mA CW at 10 MV/m)
    or ``pulsed`` (fill ``fill_ms``, flat top ``flattop_ms``, then the decay, with the cavity
    tuned ``predetuning_hz`` above the RF so that the Lorentz detuning sweeps it through
    resonance during the flat top). The RF feedback is proportional-integral on the complex
    field error, sampled every ``sample_time_us`` with ``loop_delay_us`` of loop delay. The
    tolerances default to the European XFEL figures (0.01 % rms amplitude, 0.01 deg rms phase).
    """

    gradient_mv_m: float = spec("accelerating gradient Eacc", "MV/m", lo=0.0, lo_open=True,
                                hi=100.0, default=10.0)
    beam_current_ma: float = spec("DC beam current (0: no beam)", "mA", lo=0.0, hi=1e4,
                                  default=10.0)
    beam_phase_deg: float = spec("beam phase from crest", "deg", lo=-90.0, hi=90.0, lo_open=True,
                                 hi_open=True, default=0.0)
    operation: str = spec("the machine's operation, whose case (every loop closed) gives the "
                          "verdict; both are simulated", choices=("cw", "pulsed"), default="cw")
    fill_ms: float = spec("pulsed: fill time (constant drive up to the gradient)", "ms", lo=0.0,
                          lo_open=True, hi=100.0, default=0.5)
    flattop_ms: float = spec("pulsed: flat-top length (beam on)", "ms", lo=0.0, lo_open=True,
                             hi=100.0, default=0.8)
    predetuning_hz: float = spec("pulsed: static cavity detuning above the RF before the pulse",
                                 "Hz", lo=-1e5, hi=1e5, default=0.0)
    detuning_offset_hz: float = spec("cw: static detuning of the cavity from the RF", "Hz",
                                     lo=-1e5, hi=1e5, default=0.0)
    duration_ms: float = spec("simulated time (cw; pulsed: the pulse and its decay if longer)",
                              "ms", lo=0.0, lo_open=True, hi=2000.0, default=200.0)
    sample_time_us: float = spec("sample time of the digital feedback", "us", lo=0.01, hi=1000.0,
                                 default=1.0)
    loop_delay_us: float = spec("loop delay of the RF feedback (a whole number of samples)", "us",
                                lo=0.0, hi=100.0, default=1.0)
    proportional_gain: float = spec("RF feedback gain K_p (drive per unit field error); 0 = "
                                    "automatic, 60 degrees of phase margin", lo=0.0, hi=1e5,
                                    auto=0.0, default=0.0)
    integral_gain_per_s: float = spec("RF feedback integral gain K_i; 0 = automatic (the "
                                      "integral zero on the cavity pole, K_i = w_half K_p)", "1/s",
                                      lo=0.0, hi=1e12, auto=0.0, default=0.0)
    microphonic_lines_hz: tuple[float, ...] = spec(
        "frequencies of the microphonic force lines; empty = the measured TRIUMF lines", "Hz",
        lo=0.0, lo_open=True, hi=1e5, items=(0, 200), default=())
    microphonic_forces_n: tuple[float, ...] = spec(
        "amplitude of each line (one per line); empty = control.disturbance_force_n each", "N",
        lo=0.0, hi=1e6, items=(0, 200), default=())
    helium_pressure_ripple_mbar: float = spec("amplitude of a helium-pressure swing", "mbar",
                                              lo=0.0, hi=100.0, default=0.01)
    helium_pressure_ripple_hz: float = spec("its frequency", "Hz", lo=0.0, lo_open=True, hi=1e4,
                                            default=1.0)
    amplitude_tolerance_percent: float = spec("rms amplitude tolerance (European XFEL: 0.01 %)",
                                              "%", lo=0.0, lo_open=True, hi=100.0, default=0.01)
    phase_tolerance_deg: float = spec("rms phase tolerance (European XFEL: 0.01 deg)", "deg",
                                      lo=0.0, lo_open=True, hi=180.0, default=0.01)

    def cross_check(self, prefix: str) -> None:
        if self.microphonic_forces_n and len(self.microphonic_forces_n) != len(
                self.microphonic_lines_hz):
            raise InputError(f"{prefix}.microphonic_forces_n",
                             f"must give one amplitude per line of {prefix}.microphonic_lines_hz "
                             f"({len(self.microphonic_lines_hz)}), got "
                             f"{len(self.microphonic_forces_n)}")
        ratio = self.loop_delay_us / self.sample_time_us
        if abs(ratio - round(ratio)) > 1e-6:
            raise InputError(f"{prefix}.loop_delay_us",
                             f"must be a whole number of samples of {prefix}.sample_time_us = "
                             f"{self.sample_time_us:g} us, got {self.loop_delay_us:g} us")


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
    llrf: LLRFConfig = field(default_factory=LLRFConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)

    def validate(self) -> None:
        check_fields(self, "")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for tuples), as a TOML or JSON file would hold it."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def replace(self, **sections: Any) -> "Config":
        """A copy with whole sections replaced, validated."""
        new = dataclasses.replace(self, **sections)
        new.validate()
        return new

    def digest(self, *extra: str) -> str:
        """Content hash of the config (without ``[limits]``) and the code version (stage reuse)."""
        data = self.to_dict()
        data.pop("limits", None)  # a budget changes no result
        text = json.dumps(data, sort_keys=True) + __version__ + "".join(extra)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------
# key declarations by dotted name (for --set, sweep specs, calibration bounds, docs)


def _leaves(cls: type, prefix: str) -> Iterator[KeySpec]:
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        name = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(hints[f.name]):
            yield from _leaves(hints[f.name], name)
        else:
            default = f.default if f.default is not dataclasses.MISSING else (
                f.default_factory() if f.default_factory is not dataclasses.MISSING
                else dataclasses.MISSING)
            yield KeySpec(name, hints[f.name], f.metadata.get("bound", _UNDECLARED), default)


@functools.lru_cache(maxsize=1)
def _key_table() -> dict[str, KeySpec]:
    return {s.key: s for s in _leaves(Config, "")}


def key_specs() -> list[KeySpec]:
    """The declaration of every leaf key of :class:`Config`, in TOML order."""
    return list(_key_table().values())


def key_spec(key: str) -> KeySpec:
    """The declaration of one key, e.g. ``key_spec("geometry.wall_thickness_mm")``.

    Raises
    ------
    InputError
        Unknown key (the message lists the keys allowed at that level).
    """
    if key in _key_table():
        return _key_table()[key]
    cls: Any = Config  # unknown: name the level where it goes wrong and what is allowed there
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(cls):
            raise InputError(key, f"{'.'.join(parts[:i])} is a key, not a section")
        hints = typing.get_type_hints(cls)
        names = [f.name for f in dataclasses.fields(cls)]
        if part not in names:
            raise InputError(key, f"unknown key; allowed here: {', '.join(sorted(names))}")
        cls = hints[part]
    raise InputError(key, "is a section, not a key")


def check_value(parameter: str, value: Any, tp: Any, bound: Bound) -> Any:
    """Check ``value`` against a type annotation and a :class:`Bound`; the generic checker.

    Parameters
    ----------
    parameter : str
        Named in the message (a key, an option, a file's field).
    value : Any
        The value as given (a TOML, JSON or Python value).
    tp : type
        ``float``, ``int``, ``bool``, ``str``, ``tuple[float, ...]``, ``tuple[float, float]``.
    bound : Bound
        What is allowed.

    Returns
    -------
    Any
        The value as the config holds it (ints as floats for float keys, lists as tuples).

    Raises
    ------
    InputError
        Naming ``parameter``, with the value and what is allowed.
    """
    if tp in (int, float) and type(value) not in (int, float) and (
            isinstance(value, bool) or not isinstance(value, numbers.Real)):
        _refuse(parameter, bound, f"must be {bound.allowed(tp)}, got {_fmt(value)}")
    coerced = _coerce(parameter, value, tp)
    _check_value(parameter, coerced, tp, bound)
    return coerced


def check_array(parameter: str, values: Any, bound: Bound) -> Any:
    """Check an array of numbers against a :class:`Bound` (finite, in range), vectorised.

    Parameters
    ----------
    parameter : str
        Named in the message (a file's field: ``"out/rom.json: b"``).
    values : numpy.ndarray
        Float array (any shape).
    bound : Bound
        Range of every entry.

    Returns
    -------
    numpy.ndarray
        ``values``.

    Raises
    ------
    InputError
        Naming ``parameter``, the first bad entry, its value and what is allowed.
    """
    import numpy as np

    flat = np.asarray(values, dtype=float).ravel()
    ok = np.isfinite(flat)
    with np.errstate(invalid="ignore"):
        if bound.lo is not None:
            ok &= flat > bound.lo if bound.lo_open else flat >= bound.lo
        if bound.hi is not None:
            ok &= flat < bound.hi if bound.hi_open else flat <= bound.hi
    if not ok.all():
        i = int(np.argmin(ok))
        allowed = bound.allowed(float).replace("a number", "a finite number", 1)
        _refuse(parameter, bound, f"entry {i} = {_fmt(float(flat[i]))} is not {allowed}")
    return values


def validate_value(key: str, value: Any, parameter: str | None = None, *, item: bool = False,
                   given: bool = False) -> Any:
    """Check one value for ``key`` (type, finiteness, range; not the cross-key checks).

    The one rule of a key serves the config, the command-line options that stand for it and the
    library functions that take the same quantity.

    Parameters
    ----------
    key : str
        Dotted config key, e.g. ``"control.gamma"``.
    value : Any
        The value to check.
    parameter : str, optional
        The name the user typed (``"--gamma"``), named in the message; default ``key``.
    item : bool
        ``value`` is one entry of a list key (one harmonic of ``modes.harmonics``).
    given : bool
        An explicit value (an option, a function argument): the key's automatic value
        (:attr:`Bound.auto`, e.g. ``control.gamma = 0``) is refused.

    Returns
    -------
    Any
        The value as the config holds it (ints as floats for float keys, lists as tuples).

    Examples
    --------
    >>> validate_value("geometry.beam_pipe_length_mm", [100, 120.5])
    (100.0, 120.5)
    >>> validate_value("material.density_kg_m3", float("inf"))
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: material.density_kg_m3: must be a finite number in (0, 30000] kg/m^3, got inf
    >>> validate_value("control.gamma", 0, "--gamma", given=True)
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: --gamma: must be a number in (0, 1e+09] N s/m, got 0.0 (0 = automatic or off: a config value, not an explicit one)
    """
    s = key_spec(key)
    tp = typing.get_args(s.type)[0] if item else s.type
    return check_value(parameter or key, value, tp, s.bound.given() if given else s.bound)


def allowed_values(spec: "KeySpec") -> str:
    """What a key takes, in words with its unit (``a number in (0, 100] mm``, ``list of ...``)."""
    tp = typing.get_args(spec.type)[0] if typing.get_origin(spec.type) is tuple else spec.type
    tp = float if typing.get_origin(tp) is tuple else tp
    allowed = spec.bound.allowed(tp)
    if typing.get_origin(spec.type) is tuple:
        allowed = ("list of " + allowed.replace("one of ", "").replace("a number", "numbers")
                   .replace("an integer", "integers"))
    return allowed


def describe_keys() -> str:
    """Markdown table of every key: type, unit, allowed values, default, meaning."""
    rows = ["| key | allowed | default | meaning |", "|---|---|---|---|"]
    for s in key_specs():
        default = "" if s.default is dataclasses.MISSING else _fmt(s.default)
        rows.append(f"| `{s.key}` | {allowed_values(s)} | {default} | {s.bound.doc} |")
    return "\n".join(rows)


# ----------------------------------------------------------------------------------------
# building dataclasses from nested dicts, with type checks that name the key


def _coerce(name: str, value: Any, tp: Any) -> Any:
    if type(value) is tp and tp in (float, int, str, bool):  # the common case, at once
        return value
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise InputError(name, f"must be a table of keys, got {_fmt(value)}")
        return build_section(tp, value, name)
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(name, f"must be true or false, got {_fmt(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise InputError(name, f"must be an integer, got {_fmt(value)}")
        return int(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise InputError(name, f"must be a number, got {_fmt(value)}")
        try:
            return float(value)
        except OverflowError:  # an integer beyond the float range
            raise InputError(name, f"must be a finite number, got an integer of "
                                   f"{len(str(abs(value)))} digits") from None
    if tp is str:
        if not isinstance(value, str):
            raise InputError(name, f"must be a string, got {_fmt(value)}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise InputError(name, f"must be a list, got {_fmt(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(name, v, args[0]) for v in value)
        if len(value) != len(args):
            raise InputError(name, f"must be a list of {len(args)} values, got {_fmt(value)}")
        return tuple(_coerce(name, v, a) for v, a in zip(value, args))
    raise TypeError(f"unsupported config type {tp!r} for {name}")  # programming error


def build_section(cls: type, data: dict[str, Any], prefix: str) -> Any:
    """A config dataclass (a section, or :class:`Config`) from a complete nested dict.

    Every key of ``cls`` must be given and no other; values are type-checked and coerced
    (not range-checked: call the result's ``validate``).

    Parameters
    ----------
    cls : type
        :class:`Config` or a section, e.g. :class:`GeometryConfig`.
    data : dict
        As read from TOML or JSON (a ``geometry.json``'s ``config``).
    prefix : str
        The section's dotted name, used in the messages (``"geometry"``).

    Returns
    -------
    An instance of ``cls``.
    """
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
                raise InputError(where, f"must be a table of keys, got {_fmt(value)}")
            out[key] = _merge(base[key], value, where)
        else:
            out[key] = value
    return out


@functools.lru_cache(maxsize=1)
def _default_text() -> str:
    return resources.files("cavityrom").joinpath("default.toml").read_text(encoding="utf-8")


def _default_dict() -> dict[str, Any]:
    return tomllib.loads(_default_text())


def _parse_override(item: str) -> dict[str, Any]:
    if "=" not in item:
        raise InputError("--set", f"expects KEY=VALUE, got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set rom.bc=fixed-free
    except (ValueError, RecursionError):  # e.g. an integer of more than 4300 digits
        raise InputError(key or "--set", f"cannot read the value {raw.strip()[:40]!r}") from None
    nested: dict[str, Any] = {}
    node = nested
    parts = key.split(".")
    if not all(parts):
        raise InputError("--set", f"bad key {key!r}")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return nested


def read_text_file(path: str | Path, parameter: str, max_bytes: int = MAX_CONFIG_BYTES) -> str:
    """The text of a user file, strictly UTF-8; any failure is an :class:`InputError`.

    Parameters
    ----------
    path : str or Path
    parameter : str
        The option that named the file (``--config``), named in the message with the file.
    max_bytes : int
        Larger files are refused without being read.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(parameter, f"no such file: {path}")
    if not path.is_file():
        raise InputError(parameter, f"{path} is not a file")
    size = path.stat().st_size
    if size > max_bytes:
        raise InputError(parameter, f"{path} is {size / 1e6:.3g} MB, larger than any such file "
                                    f"(at most {max_bytes / 1e6:g} MB)")
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(parameter, f"{path} is not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                                    f"offset {exc.start}); save it as UTF-8") from None


def config_from_dict(data: dict[str, Any]) -> Config:
    """Build and validate a :class:`Config` from a (partial) nested dict over the defaults."""
    cfg = build_section(Config, _merge(_default_dict(), data), "")
    cfg.validate()
    return cfg


def _read_toml(path: str | Path) -> dict[str, Any]:
    """A user config file as a nested dict; unreadable or invalid files name ``--config``."""
    text = read_text_file(path, "--config")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("--config", f"{path} is not valid TOML: {exc}") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of more than 4300 digits
        raise InputError("--config", f"{path} holds a value that cannot be read: {exc}") from None


def _leaf_keys(data: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted names of the values of a nested dict that are not tables."""
    return [name for key, value in data.items() for name in (
        _leaf_keys(value, f"{prefix}{key}.") if isinstance(value, dict) else [prefix + key])]


#: where a value of the effective config came from (:func:`effective_config`)
SOURCES = ("default", "file", "--set")


def effective_config(path: str | Path | None = None, overrides: list[str] | None = None
                     ) -> tuple[Config, dict[str, str]]:
    """:func:`load_config`, and where each key's value came from.

    Parameters
    ----------
    path, overrides
        As :func:`load_config`.

    Returns
    -------
    config : Config
        The validated configuration.
    sources : dict
        Dotted key -> ``"default"``, ``"file"`` (``path``) or ``"--set"`` (the last layer that
        gave it), for every leaf key of the config.

    Examples
    --------
    >>> cfg, sources = effective_config(overrides=["mesh.size_mm=2"])
    >>> sources["mesh.size_mm"], sources["geometry.cells"]
    ('--set', 'default')
    """
    layers = [("default", _default_dict())]
    if path is not None:
        layers.append(("file", _read_toml(path)))
    layers += [("--set", _parse_override(item)) for item in overrides or []]
    data: dict[str, Any] = layers[0][1]
    sources = dict.fromkeys(_leaf_keys(data), "default")
    for source, layer in layers[1:]:
        data = _merge(data, layer)
        sources.update(dict.fromkeys(_leaf_keys(layer), source))
    cfg = build_section(Config, data, "")
    cfg.validate()
    return cfg, sources


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> Config:
    """Read a TOML file over the built-in defaults, apply ``KEY=VALUE`` overrides, validate.

    Parameters
    ----------
    path : str or Path, optional
        User TOML file (UTF-8); ``None`` gives the built-in TESLA cavity.
    overrides : list of str, optional
        ``"section.key=value"`` items, values in TOML syntax (bare words are strings).

    Returns
    -------
    Config

    Raises
    ------
    InputError
        Unreadable file (not UTF-8, not TOML), unknown key, wrong type, a non-finite value or a
        value outside its declared range; the message names the file or the key.
    """
    return effective_config(path, overrides)[0]


def default_config() -> Config:
    """The built-in TESLA nine-cell niobium configuration.

    Returns
    -------
    Config
        ``load_config()`` with no file and no overrides (``cavityrom/default.toml``).
    """
    return load_config()
