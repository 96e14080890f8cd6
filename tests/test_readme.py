"""Every number of the README's verification table is what the test or benchmark named beside it
recorded (``docs/_data/verification_tests.json``, ``docs/_data/bench/*.txt``).

Oracle: the recorded outputs themselves. A README number given to k significant digits must equal
a value its source recorded, rounded to those digits; a percentage is compared with the fraction a test recorded.
The README is also at most about 150 lines (issue 23).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.])[-+−]?\d+(?:\.\d+)?(?:e[-+−]?\d+)?(?![\w.])")


def _numbers(text: str) -> list[str]:
    return NUMBER.findall(text.replace("−", "-"))


def _matches(quoted: str, value: float, percent: bool) -> bool:
    x = float(quoted.replace("−", "-"))
    mantissa = quoted.lstrip("+-−").split("e")[0]
    digits = len(mantissa.replace(".", "").lstrip("0")) or 1
    v = 100 * value if percent else value
    if v == 0 or x == 0:
        return v == x
    step = 10 ** (math.floor(math.log10(abs(x))) - digits + 1)
    return abs(abs(v) - abs(x)) <= 0.5 * step * (1 + 1e-9)


def _table_rows() -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Verification", 1)[1].split("\n## ", 1)[0]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in section.splitlines() if line.startswith("|")]
    return rows[2:]          # after the header and its rule


def test_readme_numbers_are_the_recorded_outputs():
    recorded = json.loads((ROOT / "docs" / "_data" / "verification_tests.json").read_text(encoding="utf-8"))["rows"]
    rows = _table_rows()
    assert len(rows) >= 5
    for what, _oracle, measured, source in rows:
        name = source.strip("`")
        if name.startswith("bench/"):
            text = (ROOT / "docs" / "_data" / "bench" / (Path(name.split()[0]).stem + ".txt")).read_text(encoding="utf-8")
            values = [float(n) for n in _numbers(text)]
        else:
            values = [r["measured"] for r in recorded if r["test"].startswith(name)
                      and isinstance(r["measured"], float)]
        assert values, f"{what}: {name} recorded nothing"
        percent = "%" in measured and not name.startswith("bench/")   # the tests record fractions
        for quoted in _numbers(measured):
            assert any(_matches(quoted, v, percent) for v in values), (what, quoted, name)


def test_readme_is_a_landing_page():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 150
