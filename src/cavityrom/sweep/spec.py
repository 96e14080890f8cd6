"""Sweep specifications: a grid (Cartesian product) or a Monte Carlo sample of config keys.

A :class:`SweepSpec` holds the varied keys (:class:`Axis`: the values of one key of a grid) or the
sampled keys (:class:`Distribution`), the outputs and, for Monte Carlo, the sample count, the seed
and whether to use a Latin hypercube. It comes from command-line items (:func:`parse_vary`,
:func:`parse_sample`) or a TOML file (:func:`spec_from_toml`); :meth:`SweepSpec.points` gives the
sample points (key -> value), reproducibly.

Examples
--------
>>> spec = SweepSpec(axes=(parse_vary("geometry.wall_thickness_mm=2.6:3.0:3"),
...                        parse_vary("material.youngs_modulus_gpa=100,110")))
>>> [tuple(p.values()) for p in spec.points()][:3]
[(2.6, 100), (2.6, 110), (2.8, 100)]
>>> parse_sample("material.poisson_ratio=normal(0.397, 0.005)").describe()
'normal(mean 0.397, sd 0.005)'
>>> parse_vary("mesh.size_mm=3:1:0")
Traceback (most recent call last):
...
cavityrom.errors.InputError: --vary: mesh.size_mm=3:1:0: the number of values must be an integer >= 1, got 0
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["Axis", "Distribution", "SweepSpec", "parse_vary", "parse_sample", "spec_from_toml",
           "DISTRIBUTIONS", "MAX_SWEEP_POINTS", "check_point_count"]

#: distribution name -> its two parameters
DISTRIBUTIONS = {"normal": ("mean", "sd"), "uniform": ("lo", "hi")}

#: most points of one sweep: each point is a `modes`-sized job (seconds to minutes), and every
#: point's config is built and checked before the first runs (about 10 ms each)
MAX_SWEEP_POINTS = 10_000

#: a config key, ``section.key`` (``KEY[i]``: one item of a list key)
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+(\[\d+\])?$")
_DIST = re.compile(r"^\s*([a-z]+)\s*\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)\s*$")


def check_point_count(count: int, parameter: str, what: str) -> int:
    """Refuse a sweep of more than :data:`MAX_SWEEP_POINTS` points, before any is made.

    Parameters
    ----------
    count : int
        The number of points (a grid's product of axis lengths, a Monte Carlo sample count, or
        one axis's number of values).
    parameter : str
        The option named in the refusal (``--vary``, ``--samples``).
    what : str
        What gives the count, for the message (e.g. ``"the grid"``).

    Returns
    -------
    int
        ``count``, when it is allowed.

    Raises
    ------
    InputError

    Examples
    --------
    >>> check_point_count(10**9, "--samples", "--samples")
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: --samples: --samples asks for 1000000000 points, at most 10000 allowed (each point is a modes-sized job); sweep a coarser grid or fewer samples
    """
    if count > MAX_SWEEP_POINTS:
        raise InputError(parameter, f"{what} asks for {count} points, at most {MAX_SWEEP_POINTS} "
                                    "allowed (each point is a modes-sized job); sweep a coarser "
                                    "grid or fewer samples")
    return count


def _split(item: str, parameter: str) -> tuple[str, str]:
    if "=" not in item:
        raise InputError(parameter, f"expects KEY=VALUES, got {item!r}")
    key, text = (s.strip() for s in item.split("=", 1))
    if not _KEY.match(key):
        raise InputError(parameter, f"{item}: {key!r} is not a config key (section.key, e.g. "
                                    "geometry.wall_thickness_mm)")
    if not text:
        raise InputError(parameter, f"{item}: no values after '='")
    return key, text


def _scalar(text: str, where: str) -> Any:
    """A TOML value (number, boolean, string, list); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        word = text.strip()
        if not word or any(c in word for c in "[]{}\"'"):
            raise InputError(where, f"cannot read the value {text!r}") from None
        return word


def _number(text: str, where: str) -> float:
    value = _scalar(text, where)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(where, f"{text!r} is not a finite number")
    return value


@dataclass(frozen=True)
class Axis:
    """One varied key of a grid and its values, in order."""

    key: str
    values: tuple[Any, ...]

    def describe(self) -> str:
        return ", ".join(map(str, self.values))


@dataclass(frozen=True)
class Distribution:
    """One sampled key: ``normal(mean, sd)`` (sd > 0) or ``uniform(lo, hi)`` (hi > lo)."""

    key: str
    kind: str
    a: float
    b: float

    def __post_init__(self) -> None:
        where = "--sample"
        if self.kind not in DISTRIBUTIONS:
            raise InputError(where, f"{self.key}: unknown distribution {self.kind!r}; allowed: "
                                    "normal(mean,sd), uniform(lo,hi)")
        if self.kind == "normal" and not self.b > 0:
            raise InputError(where, f"{self.key}=normal({self.a:g},{self.b:g}): the standard "
                                    f"deviation must be > 0, got {self.b:g}")
        if self.kind == "uniform" and not self.b > self.a:
            raise InputError(where, f"{self.key}=uniform({self.a:g},{self.b:g}): needs hi > lo")

    @property
    def mean(self) -> float:
        return self.a if self.kind == "normal" else 0.5 * (self.a + self.b)

    @property
    def sd(self) -> float:
        return self.b if self.kind == "normal" else (self.b - self.a) / math.sqrt(12.0)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF: values of the distribution at probabilities ``u`` in (0, 1)."""
        from scipy.stats import norm

        if self.kind == "normal":
            return self.a + self.b * norm.ppf(u)
        return self.a + (self.b - self.a) * u

    def describe(self) -> str:
        names = DISTRIBUTIONS[self.kind]
        return f"{self.kind}({names[0]} {self.a:g}, {names[1]} {self.b:g})"


def parse_vary(item: str, parameter: str = "--vary") -> Axis:
    """``KEY=start:stop:num`` (``num`` evenly spaced values, ends included) or ``KEY=v1,v2,...``.

    Integer ends whose values are all whole numbers stay integers (``geometry.cells=1:3:3``).
    """
    key, text = _split(item, parameter)
    if ":" in text and not text.lstrip().startswith("["):
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(parameter, f"{item}: a range is start:stop:num, got {text!r}")
        start, stop = (_number(p, parameter) for p in parts[:2])
        num = _scalar(parts[2], parameter)
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(parameter, f"{item}: the number of values must be an integer >= 1, "
                                        f"got {parts[2].strip()}")
        check_point_count(num, parameter, f"{item}:")
        if num > 1 and start == stop:
            raise InputError(parameter, f"{item}: start and stop are equal, so the {num} values "
                                        "would repeat")
        grid = np.linspace(start, stop, num)
        if isinstance(start, int) and isinstance(stop, int) and np.all(grid == np.round(grid)):
            values: tuple[Any, ...] = tuple(int(v) for v in np.round(grid))
        else:
            values = tuple(float(v) for v in grid)
    else:
        try:  # TOML values: 2.6, 2.8 or [0], [0, 1] or "a", "b"
            values = tuple(tomllib.loads(f"v = [{text}]")["v"])
        except tomllib.TOMLDecodeError:  # bare words: fixed-free,mid-fixed
            values = tuple(_scalar(v, parameter) for v in _split_commas(text))
        if not values:
            raise InputError(parameter, f"{item}: no values")
        check_point_count(len(values), parameter, f"{item.split('=', 1)[0]}=...:")
    if len(set(map(repr, values))) != len(values):
        raise InputError(parameter, f"{item}: a value repeats")
    return Axis(key, values)


def _split_commas(text: str) -> list[str]:
    """Split at commas outside brackets (``modes.harmonics=[0],[0,1]``)."""
    out, depth, cur = [], 0, ""
    for c in text:
        depth += c == "["
        depth -= c == "]"
        if c == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += c
    out.append(cur)
    if any(not s.strip() for s in out):
        raise InputError("--vary", f"empty value in {text!r}")
    return out


def parse_sample(item: str, parameter: str = "--sample") -> Distribution:
    """``KEY=normal(mean,sd)`` or ``KEY=uniform(lo,hi)``."""
    key, text = _split(item, parameter)
    m = _DIST.match(text)
    if not m:
        raise InputError(parameter, f"{item}: expects normal(mean,sd) or uniform(lo,hi)")
    kind = m.group(1)
    return Distribution(key, kind, float(_number(m.group(2), parameter)),
                        float(_number(m.group(3), parameter)))


@dataclass(frozen=True)
class SweepSpec:
    """What to vary, how, and what to compute.

    Attributes
    ----------
    axes : tuple of Axis
        Grid keys (Cartesian product, the first key varying slowest).
    distributions : tuple of Distribution
        Monte Carlo keys (independent).
    samples : int
        Monte Carlo sample count (>= 1).
    seed : int
        Seed of the random numbers (same seed, same points).
    latin_hypercube : bool
        Latin hypercube (each of ``samples`` equal-probability strata of every key holds one
        point) instead of independent draws.
    outputs : tuple of str
        Output names (:data:`cavityrom.sweep.outputs.OUTPUTS`); empty = the default set.
    """

    axes: tuple[Axis, ...] = ()
    distributions: tuple[Distribution, ...] = ()
    samples: int = 0
    seed: int = 0
    latin_hypercube: bool = False
    outputs: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if bool(self.axes) == bool(self.distributions):
            raise InputError("--vary", "give either --vary (a grid) or --sample (Monte Carlo), "
                                       "at least one and not both" if not self.axes else
                             "give either --vary (a grid) or --sample (Monte Carlo), not both")
        keys = [a.key for a in self.axes] + [d.key for d in self.distributions]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise InputError(dup[0], "is varied twice")
        if self.distributions and (isinstance(self.samples, bool) or not isinstance(self.samples, int)
                                   or self.samples < 1):
            raise InputError("--samples", f"must be an integer >= 1 for Monte Carlo, got {self.samples!r}")
        if self.axes and self.samples:
            raise InputError("--samples", "applies to --sample (Monte Carlo), not to a --vary grid")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError("--seed", f"must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.latin_hypercube, bool):
            raise InputError("--lhs", f"latin_hypercube must be true or false, got "
                                      f"{self.latin_hypercube!r}")
        if self.axes and self.latin_hypercube:
            raise InputError("--lhs", "applies to --sample (Monte Carlo), not to a --vary grid, "
                                      "whose points are fixed")
        if self.axes and self.seed:
            raise InputError("--seed", "applies to --sample (Monte Carlo), not to a --vary grid, "
                                       "which draws no random numbers")
        if self.axes:  # the product, counted before any point is made
            check_point_count(math.prod(len(a.values) for a in self.axes), "--vary",
                              "the grid " + " x ".join(str(len(a.values)) for a in self.axes))
        else:
            check_point_count(self.samples, "--samples", "--samples")

    @property
    def kind(self) -> str:
        return "grid" if self.axes else "monte-carlo"

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys, in order."""
        return tuple(a.key for a in self.axes) or tuple(d.key for d in self.distributions)

    def __len__(self) -> int:
        return math.prod(len(a.values) for a in self.axes) if self.axes else self.samples

    def points(self) -> list[dict[str, Any]]:
        """Every sample point as {key: value}, in order (grid: last key fastest)."""
        if self.axes:
            return [dict(zip(self.keys, combo))
                    for combo in itertools.product(*(a.values for a in self.axes))]
        rng = np.random.default_rng(self.seed)
        n, d = self.samples, len(self.distributions)
        if self.latin_hypercube:
            from scipy.stats import qmc

            try:
                sampler = qmc.LatinHypercube(d=d, rng=rng)
            except TypeError:   # SciPy < 1.15 calls it seed: the same generator, the same points
                sampler = qmc.LatinHypercube(d=d, seed=rng)
            u = sampler.random(n)
        else:
            u = rng.random((n, d))
        u = np.clip(u, 1e-12, 1 - 1e-12)
        cols = [dist.from_unit(u[:, j]) for j, dist in enumerate(self.distributions)]
        return [{dist.key: float(cols[j][i]) for j, dist in enumerate(self.distributions)}
                for i in range(n)]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form (for ``sweep.json``)."""
        return {"kind": self.kind, "vary": {a.key: list(a.values) for a in self.axes},
                "sample": {d.key: {"distribution": d.kind, DISTRIBUTIONS[d.kind][0]: d.a,
                                   DISTRIBUTIONS[d.kind][1]: d.b} for d in self.distributions},
                "samples": len(self), "seed": self.seed if self.distributions else None,
                "latin_hypercube": self.latin_hypercube, "outputs": list(self.outputs)}

    def describe(self) -> str:
        if self.axes:
            return "grid of " + " x ".join(f"{a.key} ({len(a.values)}: {a.describe()})"
                                           for a in self.axes) + f" = {len(self)} points"
        how = "Latin hypercube" if self.latin_hypercube else "Monte Carlo"
        return (f"{how}, {self.samples} samples (seed {self.seed}) of "
                + ", ".join(f"{d.key} ~ {d.describe()}" for d in self.distributions))


def spec_from_toml(path: str | Path, parameter: str = "--spec") -> dict[str, Any]:
    """The items of a spec file, as keyword arguments of :class:`SweepSpec`.

    The file holds ``[vary]`` (``"KEY" = "start:stop:num"`` or a list of values) or ``[sample]``
    (``"KEY" = "normal(mean, sd)"``), and optionally ``samples``, ``seed``, ``latin_hypercube``
    and ``outputs`` (a list of names).
    """
    from ..config import read_text_file

    path = Path(path)
    text = read_text_file(path, parameter)  # missing, oversized or not UTF-8: InputError
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(parameter, f"{path} is not valid TOML: {exc}") from None
    allowed = {"vary", "sample", "samples", "seed", "latin_hypercube", "outputs"}
    for key in data:
        if key not in allowed:
            raise InputError(f"{parameter} {key}", f"unknown item; allowed: {', '.join(sorted(allowed))}")
    out: dict[str, Any] = {}
    vary, sample = _flat(data.get("vary", {}), "vary"), _flat(data.get("sample", {}), "sample")
    axes = []
    for key, value in vary.items():
        if isinstance(value, list):
            axes.append(parse_vary(f"{key}={', '.join(map(_toml, value))}", f"{parameter} vary"))
        else:
            axes.append(parse_vary(f"{key}={value}", f"{parameter} vary"))
    out["axes"] = tuple(axes)
    out["distributions"] = tuple(parse_sample(f"{k}={v}", f"{parameter} sample")
                                 for k, v in sample.items())
    for key in ("samples", "seed", "latin_hypercube"):
        if key in data:
            out[key] = data[key]
    if "outputs" in data:
        if not isinstance(data["outputs"], list) or not all(isinstance(v, str) for v in data["outputs"]):
            raise InputError(f"{parameter} outputs", "must be a list of output names")
        out["outputs"] = tuple(data["outputs"])
    return out


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(map(_toml, value)) + "]"
    return repr(value)


def _flat(table: Any, name: str, prefix: str = "") -> dict[str, Any]:
    """``{"geometry": {"wall_thickness_mm": ...}}`` or ``{"geometry.wall_thickness_mm": ...}`` ->
    dotted keys."""
    if not isinstance(table, dict):
        raise InputError(f"--spec {name}", "must be a table of KEY = VALUES")
    out: dict[str, Any] = {}
    for key, value in table.items():
        full = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            out.update(_flat(value, name, full))
        else:
            out[full] = value
    return out
