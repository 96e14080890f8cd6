"""Every number of `cavityrom run` is unchanged by the stage redesign.

Oracle: copies of ``design.json``, ``rom.json`` (each support and the spillover model),
``modes.json`` and ``table2.csv`` made with the code before the redesign (``tests/data``), to
1e-6 relative, above the float64 floor of each quantity (``tests/baseline.py`` gives each
tolerance and its reason). The full form runs the built-in TESLA cavity (``CAVITYROM_FULL=1``);
the reduced form, which CI runs, the small one-cell cavity of the pipeline tests.

The default cavity's copy (``baseline_default``) was made anew at d25525d (issue 14): the full
form had failed since an earlier eigen-solver change (not bisected), which moved 95 numbers of
the first copy: the frequencies by at most 8.2e-8 (the 5.6 Hz fixed-free n = 1 bending mode) and
the split of the mid-fixed mode pairs by 5e-7 relative. That is the float64 floor of those modes, not an error of
either solver: on that mode ARPACK with SuperLU, ARPACK with the banded factor and the Lanczos
solver differ by 7e-8 to 9e-8 (each with backward error 3e-17), and the float64 Rayleigh quotient
of one vector differs from its extended-precision value by 1.2e-7 (K φ of a low mode cancels to
ε·‖K‖/(λ‖M‖) = 7e-5 per row). The first copy is kept (``baseline_default_issue14_before``, from
9bde059^) as a sample of two solver paths: the comparator must accept it, and the former 1e-9
comparison did not. The small cavity's copy is the first one, except ``table2.csv``, whose
assignment of tied entries follows the deterministic tie-break of issue 20 (order-preserving:
the lowest paper entry of a column takes the lowest of its modes).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from baseline import FILES, differences, read_numbers, value_differences

from cavityrom import load_config
from cavityrom.pipeline import run_pipeline

DATA = Path(__file__).parent / "data"


@pytest.mark.slow
def test_run_reproduces_the_numbers_stored_before_the_redesign(small_run, tmp_path):
    if os.environ.get("CAVITYROM_REDUCED") == "1":
        stored, out = DATA / "baseline_small", small_run[1]
    else:
        stored, out = DATA / "baseline_default", tmp_path / "out"
        run_pipeline(load_config(), out)
    assert differences(stored, out) == []


def _stored(name: str, folder: str = "baseline_default"):
    return read_numbers(DATA / folder / name)


def _scaled(value, factor: float, keys=("frequency_hz", "frequencies_hz", "computed_hz"),
            under: bool = False):
    """A copy of a JSON value (or CSV rows) with every number under ``keys`` times ``factor``,
    and each ``relative_difference`` of a non-zero ``computed_hz`` moved with it (f / f_paper - 1;
    a paper zero's is 0 by definition)."""
    if isinstance(value, list):
        return [_scaled(v, factor, keys, under) for v in value]
    if isinstance(value, dict):
        return {k: (1 + v) * factor - 1 if k == "relative_difference" and value["computed_hz"]
                else _scaled(v, factor, keys, k in keys) for k, v in value.items()}
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    return value * factor if under and number else value


def test_comparator_flags_a_1e_5_frequency_change_and_accepts_1e_8():
    """Oracle: the comparator's stated tolerances (1e-6 relative on frequencies and the table's
    relative differences moved with them, above the 1e-7 float64 floor). Every frequency of the
    default cavity's stored files scaled by 1 + 1e-5 (a physics change) is flagged, each one;
    scaled by 1 + 1e-8 (below the floor) nothing is."""
    for name in FILES:
        stored = _stored(name)
        n_frequencies = sum(1 for line in value_differences(stored, _scaled(stored, 2.0), name)
                            if "frequenc" in line or "computed_hz" in line)
        assert n_frequencies > 0, name
        moved = value_differences(stored, _scaled(stored, 1 + 1e-5), name)
        assert sum("frequenc" in line or "computed_hz" in line for line in moved) == n_frequencies
        assert value_differences(stored, _scaled(stored, 1 + 1e-8), name) == []
    table = _stored("table2.csv")
    moved = value_differences(table, _scaled(table, 1 + 1e-5), "table2.csv")
    # the 21 non-zero entries' frequencies and relative differences; the zeros stay zero
    assert sum(".computed_hz" in line for line in moved) == 21
    assert sum(".relative_difference" in line for line in moved) == 21


def test_comparator_accepts_two_solver_paths_and_a_round_off_zero_but_not_a_large_error():
    """Oracles: issue 14's two copies of the default run, made by two eigen-solver paths of the
    same model (frequencies 8.2e-8 apart, round-off zeros 3.2e-12 -> 5.6e-12), agree; at the
    former 1e-9 they did not (at least the 5.6 Hz mode and the mid-fixed pair splits differ).
    A backward error of 1e-6 (far above the 1e-8 round-off bound) is flagged."""
    for name in FILES:
        old, new = _stored(name, "baseline_default_issue14_before"), _stored(name)
        assert value_differences(old, new, name) == [], name
    modes = value_differences(_stored("modes.json", "baseline_default_issue14_before"),
                              _stored("modes.json"), "modes.json", rtol=1e-9)
    assert any(line.endswith("-> 5.618695955370488") for line in modes)
    stored = _stored("modes.json")
    bad = {**stored, "modes": [{**m, "residual": 1e-6} if i == 4 else m
                               for i, m in enumerate(stored["modes"])]}
    assert value_differences(stored, bad, "modes.json") == [
        f"modes.json.modes[4].residual: {stored['modes'][4]['residual']!r} -> 1e-06 (round-off measure)"]
