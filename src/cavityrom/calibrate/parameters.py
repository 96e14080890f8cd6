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
>>> p.key, p.lo, p.hi, p.start
('material.youngs_modulus_gpa', 83.92, 125.88, 104.9)
>>> parse_vary("geometry.end_mass_kg[1]=0:5", default_config()).label
'geometry.end_mass_kg[1]'
"""

from __future__ import annotations

import re
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..config import Config, config_from_dict, key_spec, validate_value
from ..errors import InputError

__all__ = ["Parameter", "parse_vary", "apply_values", "config_with", "DEFAULT_RELATIVE_RANGE"]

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


def _set(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def parse_vary(text: str, config: Config) -> Parameter:
    """A :class:`Parameter` from ``KEY``, ``KEY[i]``, ``KEY=lo:hi`` or ``KEY[i]=lo:hi``.

    Raises
    ------
    InputError
        Naming ``--vary`` and the key: unknown key, a key that is not a real number (integer,
        string, true/false), a list index out of range, unreadable or reversed bounds
        (lo >= hi), bounds outside the key's declared range, a start of 0 without bounds.
    """
    m = _VARY.match(text.strip())
    if not m:
        raise InputError("--vary", f"expects KEY, KEY[i], KEY=lo:hi or KEY[i]=lo:hi, got {text!r}")
    key = m["key"]
    s = key_spec(key)  # unknown key -> InputError naming it
    tp = s.type
    is_list = typing.get_origin(tp) is tuple
    item_tp = typing.get_args(tp)[0] if is_list else tp
    if item_tp is not float:
        kind = {int: "an integer", bool: "true/false", str: "a string"}.get(item_tp, str(item_tp))
        raise InputError("--vary", f"{key} is {kind}, not a real number; only real-valued keys "
                                   "can be calibrated")
    current = _get(config.to_dict(), key)
    item = None if m["item"] is None else int(m["item"])
    if is_list:
        if item is not None and not 0 <= item < len(current):
            raise InputError("--vary", f"{key} has {len(current)} items; index {item} is out of range")
        start = float(current[item]) if item is not None else float(sum(current) / len(current))
    else:
        if item is not None:
            raise InputError("--vary", f"{key} is not a list; drop [{item}]")
        start = float(current)
    label = key + (f"[{item}]" if item is not None else "")
    if m["lo"] is not None:
        try:
            lo, hi = float(m["lo"]), float(m["hi"])
        except ValueError:
            raise InputError("--vary", f"{label}: bounds must be numbers lo:hi, got "
                                       f"{m['lo']}:{m['hi']}") from None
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
    for bound in (lo, hi):
        try:
            validate_value(key, [bound] * len(current) if is_list else bound)
        except InputError as exc:
            raise InputError("--vary", f"{label}: bound {bound:g} is outside the key's range "
                                       f"({exc.message})") from None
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
