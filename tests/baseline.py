"""Comparison of a run's machine-readable files with a stored copy, above each number's float64 floor.

Every number in ``design.json``, ``rom.json`` (each support and the spillover model),
``modes.json`` and ``table2.csv`` must agree with the stored copy; provenance (config records,
digests) and timings are not results and are skipped. Strings must be equal, except prose.

Tolerances
----------
The lowest modes have a float64 floor of about 1e-7 relative: ARPACK with SuperLU, ARPACK with
the banded factor and the Lanczos solver differ by 7e-8 to 9e-8 on the default cavity's 5.6 Hz
fixed-free bending mode, each with backward error 3e-17 (issue 14, stop 18). A comparison below
that floor passes or fails on the machine's last bits. So:

- **Results** (frequencies and everything derived from them and the mode shapes: ROM
  matrices, stiffnesses, gains, poles, Gramians, attenuations, demands) agree to
  :data:`RTOL` = 1e-6 relative: ten times the floor of the lowest frequency, and 20 times the
  largest change any of the derived results showed when issue 14 changed the solver path (5.2e-8,
  the fixed-free feedthrough, a difference of two compliances). A physics change that moves a
  frequency by 1e-5 still fails.
- **Differences of frequencies relative to a frequency** (:data:`FREQUENCY_DIFFERENCE_KEYS`:
  ``relative_difference = f/f_paper - 1``, the ``split_relative`` of a mode pair) are linear
  in the frequencies, so a relative change ``d`` of each frequency moves them by at most
  ``2 d (1 + |v|)``: they agree to ``2 RTOL (1 + |v|)`` absolutely. Relative to themselves
  they amplify the floor by ``f / (f - f_ref)`` (7.4e-7 for a 0.7 % table entry at issue 14).
- **Round-off measures** (:data:`ROUNDOFF_KEYS`: backward errors, closed-form checks,
  condition numbers of numerically singular matrices) move with any change of arithmetic, so
  errors must both lie below :data:`ROUNDOFF_ERROR` and condition numbers within a decade.
- **Round-off zeros** (quantities zero by symmetry: the azimuthal energy share of an n = 0
  mode, a squeeze mode's effective axial mass, the left sensor's view of a right-half mode)
  come out between 1e-42 and 6e-12 of their natural scale (issue 14's change moved the
  largest, a ``partner_c_relative``, from 3.2e-12 to 5.6e-12). A number agrees if it is within
  :data:`ZERO_FRACTION` (1e-10, 18 times that largest) of its key's scale: the largest
  magnitude the key has in the stored file, and at least 1 for shares and ratios to a largest value
  (:data:`UNIT_SCALE_KEYS`, ``*_relative``), whose scale is 1 even when every stored value is
  round-off; or within :data:`ZERO_ABS` (1e-12) where every value of a dimensional key is
  below it (a key that is all round-off, like the free-free squeeze modes' axial masses). 1e-10
  of a key's scale is 1e4 times finer than :data:`RTOL`, so a small but real value (a Gramian
  entry 4e-4 of its largest, the 5.6 Hz mode among modes up to 2.1 kHz) is still compared at
  about :data:`RTOL`.

Integers (mesh sizes, indices, sample counts) go through the same relative test; at 1e-6 that
is exact equality below 10**6.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator
from pathlib import Path

#: keys whose values are provenance or timing, not results
SKIPPED_KEYS = {"config", "config_digest", "timings_s", "elapsed_s", "finished_utc"}

#: keys of explanatory text, which may be worded anew (every other string must be equal)
PROSE_KEYS = {"notes", "warnings", "text", "control_law", "definition", "role", "reason"}

#: string changes a later issue made on purpose (old -> new): issue 13 added the ROM's detuning row,
#: issue 21 its Lorentz and helium-pressure inputs
ALLOWED_CHANGES = {("cavityrom.rom/1", "cavityrom.rom/2"), ("cavityrom.rom/1", "cavityrom.rom/3"),
                   ("cavityrom.rom/2", "cavityrom.rom/3")}

#: relative tolerance of every result (ten times the 1e-7 float64 floor of the lowest modes)
RTOL = 1e-6

#: keys that are (f - f_ref) / f_ref: compared to 2 RTOL (1 + |v|) absolutely
FREQUENCY_DIFFERENCE_KEYS = {"relative_difference", "split_relative"}

#: keys that measure round-off (backward errors, condition numbers of numerically singular
#: matrices): any change of the eigen solver's arithmetic moves them, so they are compared by
#: order of magnitude (errors: both below ROUNDOFF_ERROR; condition numbers: within a decade)
ROUNDOFF_KEYS = {"placement_error_relative", "gramian_closed_form_rel_error", "residual",
                 "controllability_condition_number", "observability_condition_number"}
ROUNDOFF_ERROR = 1e-8

#: a number within this fraction of its key's scale is a round-off zero
ZERO_FRACTION = 1e-10
#: dimensionless keys of scale 1 (energy shares), beside every ``*_relative`` key
UNIT_SCALE_KEYS = {"r", "z", "theta"}
#: absolute floor for keys whose every stored value is round-off (all below it)
ZERO_ABS = 1e-12

#: stored file -> the file of a run folder it is compared with
FILES = {
    "design.json": "control/design.json",
    "modes.json": "modes/modes.json",
    "table2.csv": "table2/table2.csv",
    "rom_free-free.json": "rom/free-free/rom.json",
    "rom_fixed-free.json": "rom/fixed-free/rom.json",
    "rom_mid-fixed.json": "rom/mid-fixed/rom.json",
    "full_rom_mid-fixed.json": "rom/full_rom_mid-fixed.json",
}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _leaves(value, key: str = "") -> Iterator[tuple[str, float]]:
    """(key, number) for every number of a JSON value, skipped keys left out."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k not in SKIPPED_KEYS:
                yield from _leaves(v, k)
    elif isinstance(value, list):
        for v in value:
            yield from _leaves(v, key)
    elif _is_number(value):
        yield key, float(value)


def _scales(value) -> dict[str, float]:
    """Largest magnitude of each key's numbers (its natural scale)."""
    out: dict[str, float] = {}
    for key, v in _leaves(value):
        if math.isfinite(v):
            out[key] = max(out.get(key, 0.0), abs(v))
    return out


def _same_number(key: str, old: float, new: float, rtol: float, scale: float) -> bool:
    if key in ROUNDOFF_KEYS:
        return _same_roundoff(key, old, new)
    if key in FREQUENCY_DIFFERENCE_KEYS:
        return abs(new - old) <= 2 * rtol * (1 + abs(old))
    if key in UNIT_SCALE_KEYS or key.endswith("_relative"):
        scale = max(scale, 1.0)
    floor = ZERO_ABS if scale < ZERO_ABS else ZERO_FRACTION * scale
    return math.isclose(old, new, rel_tol=rtol, abs_tol=floor) or (math.isnan(old) and math.isnan(new))


def _compare(old, new, where: str, rtol: float, scales: dict[str, float], out: list[str]) -> None:
    if isinstance(old, dict):
        if not isinstance(new, dict):
            out.append(f"{where}: not a table any more")
            return
        for key, value in old.items():
            if key in SKIPPED_KEYS:
                continue
            if key not in new:
                out.append(f"{where}.{key}: missing")
                continue
            _compare(value, new[key], f"{where}.{key}", rtol, scales, out)
    elif isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            out.append(f"{where}: list length {len(old)} -> {len(new) if isinstance(new, list) else new}")
            return
        for i, (a, b) in enumerate(zip(old, new)):
            _compare(a, b, f"{where}[{i}]", rtol, scales, out)
    elif isinstance(old, bool) or old is None or isinstance(old, str):
        if old != new and _key(where) not in PROSE_KEYS and (old, new) not in ALLOWED_CHANGES:
            out.append(f"{where}: {old!r} -> {new!r}")
    elif _is_number(old):
        if not _is_number(new):
            out.append(f"{where}: {old!r} -> {new!r}")
        elif not _same_number(_key(where), old, new, rtol, scales.get(_key(where), 0.0)):
            kind = " (round-off measure)" if _key(where) in ROUNDOFF_KEYS else ""
            out.append(f"{where}: {old!r} -> {new!r}{kind}")


def _key(where: str) -> str:
    """The key a path ends in, list indices dropped (``a.b[3]`` -> ``b``)."""
    return where.rsplit(".", 1)[-1].split("[", 1)[0]


def _same_roundoff(key: str, old: float, new: float) -> bool:
    if key.endswith("condition_number"):
        return old > 0 and new > 0 and abs(math.log10(new / old)) <= 1
    return abs(old) <= ROUNDOFF_ERROR and abs(new) <= ROUNDOFF_ERROR


def _numeric(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _csv_rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: (float(v) if _numeric(v) else v) for k, v in row.items()}
                for row in csv.DictReader(fh)]


def read_numbers(path: Path):
    """A JSON file's value, or a CSV file's rows as dicts (numeric cells as floats)."""
    if path.suffix == ".csv":
        return _csv_rows(path)
    return json.loads(path.read_text(encoding="utf-8"))


def value_differences(old, new, name: str, rtol: float = RTOL) -> list[str]:
    """Every number or string of ``old`` (a JSON value or CSV rows) that ``new`` does not
    reproduce within the tolerances of this module, as ``path: old -> new`` lines."""
    out: list[str] = []
    _compare(old, new, name, rtol, _scales(old), out)
    return out


def file_differences(old: Path, new: Path, name: str | None = None, rtol: float = RTOL) -> list[str]:
    """:func:`value_differences` of two JSON or CSV files (lines prefixed ``name``, default
    the file name)."""
    return value_differences(read_numbers(old), read_numbers(new), name or old.name, rtol)


def differences(stored: Path, run: Path, rtol: float = RTOL) -> list[str]:
    """Every number of the stored files that the run does not reproduce (empty list: all do)."""
    out: list[str] = []
    for name, rel in FILES.items():
        out += value_differences(read_numbers(stored / name), read_numbers(run / rel), name, rtol)
    return out
