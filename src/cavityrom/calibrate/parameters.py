"""The parameters of a calibration: ``--vary KEY[=lo:hi]`` on any numeric config key.

A parameter is a float key (``geometry.wall_thickness_mm``), one item of a list key
(``geometry.end_mass_kg[0]``) or a whole list key, all of whose items then take one common value
(``geometry.end_mass_kg``: the same mass on both ends). The optimiser works on the scaled value
x = (p − lo) / (hi − lo) in [0, 1]. Without bounds, they are ±20 % of the starting value,
clipped to the key's declared range (:func:`cavityrom.config.key_spec`); a key that starts at 0
needs explicit bounds.

Examples
--------
>>> from cavityrom.config import default_config
>>> p = parse_vary("material.youngs_modulus_gpa", default_config())
>>> p.key, round(p.lo, 9), round(p.hi, 9), p.start
('material.youngs_modulus_gpa', 83.92, 125.88, 104.9)
>>> parse_vary("geometry.end_mass_kg[1]=0:5", default_config()).label
'geometry.end_mass_kg[1]'
"""

from __future__ import annotations

import itertools
import logging
import math
import re
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..config import Config, config_from_dict, key_spec, validate_value
from ..errors import InputError

__all__ = ["Parameter", "parse_vary", "apply_values", "config_with", "check_box", "current_value",
           "DEFAULT_RELATIVE_RANGE", "MODEL_STAGES"]

logger = logging.getLogger(__name__)

#: the stages whose config reads decide the frequencies (a key outside them changes none)
MODEL_STAGES = ("geometry", "modes")

#: default half-range of a parameter, relative to its starting value
DEFAULT_RELATIVE_RANGE = 0.2

_VARY = re.compile(r"^(?P<key>[A-Za-z_][\w.]*?)(\[(?P<item>\d+)\])?(=(?P<lo>[^:]+):(?P<hi>.+))?$")


@dataclass(frozen=True)
class Parameter:
    """One varied key: dotted ``key``, list ``item`` (None = scalar or every item), bounds, start."""

    key: str
    item: int | None
    lo: float
    hi: float
    start: float
    unit: str = ""
    is_list: bool = False

    @property
    def label(self) -> str:
        return self.key + (f"[{self.item}]" if self.item is not None else "")

    @property
    def span(self) -> float:
        return self.hi - self.lo

    def scaled(self, value: float) -> float:
        return (value - self.lo) / self.span

    def value(self, x: float) -> float:
        return self.lo + x * self.span


def _get(data: dict, key: str) -> Any:
    node = data
    for part in key.split("."):
        node = node[part]
    return node


def current_value(data: dict, key: str, item: int | None = None) -> float:
    """The value of ``key`` in the config dict ``data``: item ``item`` of a list key, the mean of
    its items for a whole list key (the common value a :class:`Parameter` sets them to)."""
    node = _get(data, key)
    if isinstance(node, (list, tuple)):
        return float(node[item]) if item is not None else float(sum(node) / len(node))
    return float(node)


def _set(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def _check_read(key: str) -> None:
    """A key that neither the geometry nor the modes stage reads changes no frequency."""
    from ..fem.stage import STAGE as MODES
    from ..geometry.stage import STAGE as GEOMETRY

    stages = {s.name: s for s in (GEOMETRY, MODES)}
    reads = [r for name in MODEL_STAGES for r in stages[name].reads]
    if not any(key == r or key.startswith(r + ".") for r in reads):
        raise InputError("--vary", f"{key} is not read by the {' or '.join(MODEL_STAGES)} stage: "
                                   "it changes no frequency and cannot be calibrated")


def parse_vary(text: str, config: Config) -> Parameter:
    """A :class:`Parameter` from ``KEY``, ``KEY[i]``, ``KEY=lo:hi`` or ``KEY[i]=lo:hi``.

    Raises
    ------
    InputError
        Naming ``--vary`` and the key: unknown key, a key that is not a real number (integer,
        string, true/false), a key that no stage behind the frequencies reads, a list index out
        of range, unreadable, non-finite or reversed bounds (lo >= hi), bounds outside the key's
        declared range, a start of 0 without bounds.
    """
    m = _VARY.match(text.strip())
    if not m:
        raise InputError("--vary", f"expects KEY, KEY[i], KEY=lo:hi or KEY[i]=lo:hi, got {text!r}")
    key = m["key"]
    try:
        s = key_spec(key)
    except InputError as exc:
        raise InputError("--vary", f"{key}: {exc.message}") from None
    if key.startswith("mesh."):
        raise InputError("--vary", f"{key} sets the discretisation, not a model parameter: the "
                                   "fit would tune the mesh error; choose it by a convergence study")
    tp = s.type
    is_list = typing.get_origin(tp) is tuple
    item_tp = typing.get_args(tp)[0] if is_list else tp
    if item_tp is not float:
        kind = {int: "an integer", bool: "true/false", str: "a string"}.get(item_tp, str(item_tp))
        raise InputError("--vary", f"{key} is {kind}, not a real number; only real-valued keys "
                                   "can be calibrated")
    if key == "supports.end_spring_n_per_m" and not config.supports.end_spring:
        raise InputError("--vary", f"{key} acts only with the elastic end support on: add "
                                   "--set supports.end_spring=true")
    data = config.to_dict()
    current = _get(data, key)
    item = None if m["item"] is None else int(m["item"])
    if is_list:
        if item is not None and not 0 <= item < len(current):
            raise InputError("--vary", f"{key} has {len(current)} items; index {item} is out of range")
    elif item is not None:
        raise InputError("--vary", f"{key} is not a list; drop [{item}]")
    start = current_value(data, key, item)
    label = key + (f"[{item}]" if item is not None else "")
    if m["lo"] is not None:
        try:
            lo, hi = float(m["lo"]), float(m["hi"])
        except ValueError:
            raise InputError("--vary", f"{label}: bounds must be numbers lo:hi, got "
                                       f"{m['lo']}:{m['hi']}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InputError("--vary", f"{label}: bounds must be finite, got {m['lo']}:{m['hi']}")
        if not lo < hi:
            raise InputError("--vary", f"{label}: lower bound {lo:g} must be < upper bound {hi:g}")
    else:
        if start == 0:
            raise InputError("--vary", f"{label} starts at 0: give its bounds, {label}=lo:hi")
        d = abs(start) * DEFAULT_RELATIVE_RANGE
        lo, hi = start - d, start + d
        b = s.bound
        if b.lo is not None and lo < b.lo:
            lo = b.lo if not b.lo_open else b.lo + 1e-9 * max(abs(b.lo), d)
        if b.hi is not None and hi > b.hi:
            hi = b.hi if not b.hi_open else b.hi - 1e-9 * max(abs(b.hi), d)
    _check_read(key)
    for bound in (lo, hi):
        try:
            validate_value(key, [bound] * len(current) if is_list else bound)
        except InputError as exc:
            raise InputError("--vary", f"{label}: bound {bound:g} is outside the key's range "
                                       f"({exc.message})") from None
    if not lo <= start <= hi:
        logger.info("calibrate: %s starts at %g, outside [%g, %g]; starting at the nearer bound",
                    label, start, lo, hi)
    start = min(max(start, lo), hi)
    return Parameter(key, item, lo, hi, start, s.bound.unit, is_list)


def apply_values(config: Config, parameters: Sequence[Parameter], values: Sequence[float]) -> dict:
    """``config`` as a dict with every parameter set to its value (not validated)."""
    data = config.to_dict()
    for p, v in zip(parameters, values):
        if p.is_list:
            items = list(_get(data, p.key))
            if p.item is None:
                items = [float(v)] * len(items)
            else:
                items[p.item] = float(v)
            _set(data, p.key, items)
        else:
            _set(data, p.key, float(v))
    return data


def config_with(config: Config, parameters: Sequence[Parameter], values: Sequence[float]) -> Config:
    """A validated :class:`Config` with the parameters set (cross-key checks included)."""
    return config_from_dict(apply_values(config, parameters, values))


#: at most this many parameters get every corner of their box checked (2^p configs)
MAX_CORNER_PARAMETERS = 10


def check_box(config: Config, parameters: Sequence[Parameter]) -> None:
    """Every corner of the parameter box must be a valid config with a feasible geometry.

    The config loader's checks (types, ranges, cross-key checks) and the geometry stage's input
    check (:func:`cavityrom.geometry.build_geometry`, e.g. a wall too thick for the iris
    curvature) run at every corner (for more than :data:`MAX_CORNER_PARAMETERS` parameters at
    the two corners all-low and all-high), before any work.

    Raises
    ------
    InputError
        Naming ``--vary`` and the corner.
    """
    from ..geometry import build_geometry

    corners = (itertools.product((0, 1), repeat=len(parameters))
               if len(parameters) <= MAX_CORNER_PARAMETERS else [(0,) * len(parameters),
                                                                 (1,) * len(parameters)])
    seen = set()
    for corner in corners:
        values = [p.hi if c else p.lo for p, c in zip(parameters, corner)]
        where = ", ".join(f"{p.label}={v:g}" for p, v in zip(parameters, values))
        try:
            cfg = config_with(config, parameters, values)
            if repr(cfg.geometry) not in seen:
                seen.add(repr(cfg.geometry))
                build_geometry(cfg.geometry)
        except InputError as exc:
            raise InputError("--vary", f"the corner ({where}) of the bounds is not a valid model: "
                                       f"{exc.parameter}: {exc.message}") from None
