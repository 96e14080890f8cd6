"""Comparison of a run's machine-readable files with a stored copy made before the stage redesign.

Every number in ``design.json``, ``rom.json`` (each support and the spillover model),
``modes.json`` and ``table2.csv`` must agree to ``rtol`` (1e-9); provenance (config records,
digests) and timings are not results and are skipped.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

#: keys whose values are provenance or timing, not results
SKIPPED_KEYS = {"config", "config_digest", "timings_s", "elapsed_s", "finished_utc"}

#: keys of explanatory text, which may be worded anew (every other string must be equal)
PROSE_KEYS = {"notes", "warnings", "text", "control_law", "definition", "role", "reason"}

#: string changes a later issue made on purpose (old -> new): issue 13 added the ROM's detuning row
ALLOWED_CHANGES = {("cavityrom.rom/1", "cavityrom.rom/2")}

#: keys that measure round-off (backward errors, condition numbers of numerically singular
#: matrices): any change of the eigen solver's arithmetic moves them, so they are compared by
#: order of magnitude (errors: both below ROUNDOFF_ERROR; condition numbers: within a decade)
ROUNDOFF_KEYS = {"placement_error_relative", "gramian_closed_form_rel_error",
                 "controllability_condition_number", "observability_condition_number"}
ROUNDOFF_ERROR = 1e-8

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


def _compare(old, new, where: str, rtol: float, atol: float, out: list[str]) -> None:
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
            _compare(value, new[key], f"{where}.{key}", rtol, atol, out)
    elif isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            out.append(f"{where}: list length {len(old)} -> {len(new) if isinstance(new, list) else new}")
            return
        for i, (a, b) in enumerate(zip(old, new)):
            _compare(a, b, f"{where}[{i}]", rtol, atol, out)
    elif isinstance(old, bool) or old is None or isinstance(old, str):
        if old != new and where.rsplit(".", 1)[-1] not in PROSE_KEYS and (old, new) not in ALLOWED_CHANGES:
            out.append(f"{where}: {old!r} -> {new!r}")
    elif isinstance(old, (int, float)):
        if not isinstance(new, (int, float)) or isinstance(new, bool):
            out.append(f"{where}: {old!r} -> {new!r}")
        elif where.rsplit(".", 1)[-1] in ROUNDOFF_KEYS:
            if not _same_roundoff(where, old, new):
                out.append(f"{where}: {old!r} -> {new!r} (round-off measure)")
        elif not math.isclose(old, new, rel_tol=rtol, abs_tol=atol):
            out.append(f"{where}: {old!r} -> {new!r}")


def _same_roundoff(where: str, old: float, new: float) -> bool:
    if where.endswith("condition_number"):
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


def differences(stored: Path, run: Path, rtol: float = 1e-9, atol: float = 1e-12) -> list[str]:
    """Every number of the stored files that the run does not reproduce (empty list: all do)."""
    out: list[str] = []
    for name, rel in FILES.items():
        if name.endswith(".csv"):
            old, new = _csv_rows(stored / name), _csv_rows(run / rel)
        else:
            old = json.loads((stored / name).read_text(encoding="utf-8"))
            new = json.loads((run / rel).read_text(encoding="utf-8"))
        _compare(old, new, name, rtol, atol, out)
    return out
