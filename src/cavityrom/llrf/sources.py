"""The detuning sources of the LLRF stage other than the Lorentz force: microphonic forces, the
helium-pressure swing and a user's measured detuning series (CSV of time, Hz).

The microphonic forces act through the end flanges with the tuner's spatial distribution
(:mod:`cavityrom.control.disturbance`), so they add to the tuner-force input of the mechanical
plant; by default they are the lines measured on the TRIUMF cavity, each of amplitude
``control.disturbance_force_n``, with the control stage's deterministic phases. A measured
detuning series is added to the plant's detuning as it is (linear interpolation onto the
simulation's samples; outside its time range it holds its end values).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.disturbance import LINE_PHASES_RAD, MEASURED_LINES_HZ, golden_angle_phases, microphonic_force
from ..errors import InputError

__all__ = ["DetuningSeries", "read_detuning_csv", "check_detuning_csv", "microphonic_lines",
           "microphonic_force_n", "helium_pressure_mbar", "MAX_CSV_BYTES", "MAX_CSV_ROWS"]

#: the largest detuning CSV read (bytes) and its most rows
MAX_CSV_BYTES = 64 * 1024 * 1024
MAX_CSV_ROWS = 2_000_000


@dataclass(frozen=True)
class DetuningSeries:
    """A measured detuning: ``time_s`` (strictly increasing) and ``detuning_hz``, both finite."""

    time_s: np.ndarray
    detuning_hz: np.ndarray
    source: str = ""

    def at(self, t: np.ndarray) -> np.ndarray:
        """The series on the times ``t`` (s): linear interpolation, end values held outside."""
        return np.interp(t, self.time_s, self.detuning_hz)

    def to_option(self) -> dict[str, Any]:
        """A JSON form of the series (the stage option hashed by its content)."""
        return {"source": self.source, "time_s": self.time_s.tolist(),
                "detuning_hz": self.detuning_hz.tolist()}

    @classmethod
    def from_option(cls, value: dict[str, Any]) -> "DetuningSeries":
        return cls(np.asarray(value["time_s"], dtype=float),
                   np.asarray(value["detuning_hz"], dtype=float), value.get("source", ""))


def _number(text: str, parameter: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(parameter, f"row {row}: {column} {text.strip()[:40]!r} is not a number") \
            from None
    if not math.isfinite(value):
        raise InputError(parameter, f"row {row}: {column} must be finite, got {text.strip()}")
    return value


def read_detuning_csv(text: str, parameter: str = "--detuning-csv") -> DetuningSeries:
    """Parse a detuning series: two columns, time (s) and detuning (Hz), one optional header.

    Parameters
    ----------
    text : str
        The file's content.
    parameter : str
        The name in messages (the option, or the file).

    Returns
    -------
    DetuningSeries

    Raises
    ------
    InputError
        Fewer than two rows, a row without two numbers, a value that is not finite, times that
        do not increase strictly, or more than :data:`MAX_CSV_ROWS` rows.
    """
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if rows and rows[0] and not _is_number(rows[0][0]):
        rows = rows[1:]   # a header line
    if len(rows) < 2:
        raise InputError(parameter, "needs at least two rows of: time (s), detuning (Hz)")
    if len(rows) > MAX_CSV_ROWS:
        raise InputError(parameter, f"has {len(rows)} rows; at most {MAX_CSV_ROWS} are read")
    t = np.empty(len(rows))
    d = np.empty(len(rows))
    for i, r in enumerate(rows):
        if len(r) < 2:
            raise InputError(parameter, f"row {i + 1}: needs two columns, time (s) and detuning (Hz)")
        t[i] = _number(r[0], parameter, i + 1, "time")
        d[i] = _number(r[1], parameter, i + 1, "detuning")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0])
        raise InputError(parameter, f"times must increase strictly: row {i + 2} ({t[i + 1]:g} s) "
                                    f"follows {t[i]:g} s")
    return DetuningSeries(t, d)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_detuning_csv(value: Any, flag: str = "--detuning-csv") -> dict[str, Any] | None:
    """The ``--detuning-csv FILE`` option: read and check the file before any work.

    Returns the series as a JSON object (:meth:`DetuningSeries.to_option`), so that the stage's
    hash covers the file's numbers and not its name; ``None`` when not given.
    """
    if value is None or isinstance(value, dict):
        return value
    path = Path(value)
    if not path.is_file():
        raise InputError(flag, f"no such file: {path}")
    if path.stat().st_size > MAX_CSV_BYTES:
        raise InputError(flag, f"{path} is larger than {MAX_CSV_BYTES // 2**20} MB")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(flag, f"{path} cannot be read as UTF-8 text ({exc.__class__.__name__})") \
            from None
    series = read_detuning_csv(text, f"{flag} {path.name}")
    return {**series.to_option(), "source": path.name}


def microphonic_lines(llrf: Any, control: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frequencies Hz, force amplitudes N, phases rad) of the microphonic force lines.

    ``llrf.microphonic_lines_hz`` (empty: the measured TRIUMF lines, with the control stage's
    phases) with ``llrf.microphonic_forces_n`` (empty: ``control.disturbance_force_n`` each).
    """
    if llrf.microphonic_lines_hz:
        f = np.asarray(llrf.microphonic_lines_hz, dtype=float)
        phases = golden_angle_phases(f.size)
    else:
        f, phases = MEASURED_LINES_HZ, LINE_PHASES_RAD
    amps = (np.asarray(llrf.microphonic_forces_n, dtype=float) if llrf.microphonic_forces_n
            else np.full(f.size, float(control.disturbance_force_n)))
    return f, amps, phases


def microphonic_force_n(t: np.ndarray, lines: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Σ_j A_j sin(2π f_j t + φ_j) (N) on the times ``t``."""
    f, amps, phases = lines
    out = np.zeros(np.asarray(t).size)
    for fj, aj, pj in zip(f, amps, phases):
        out += microphonic_force(t, float(aj), np.array([fj]), np.array([pj]))
    return out


def helium_pressure_mbar(t: np.ndarray, amplitude_mbar: float, frequency_hz: float) -> np.ndarray:
    """A helium-pressure swing ``A sin(2π f t)`` (mbar above the operating pressure)."""
    return amplitude_mbar * np.sin(2 * np.pi * frequency_hz * np.asarray(t, dtype=float))
