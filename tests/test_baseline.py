"""Every number of `cavityrom run` is unchanged by the stage redesign.

Oracle: copies of ``design.json``, ``rom.json`` (each support and the spillover model),
``modes.json`` and ``table2.csv`` made with the code before the redesign (``tests/data``), to
1e-9 relative. The full form runs the built-in TESLA cavity (``CAVITYROM_FULL=1``); the reduced
form, which CI runs, the small one-cell cavity of the pipeline tests.

The default cavity's copy (``baseline_default``) was made anew at d25525d (issue 14): the full
form had failed since an earlier eigen-solver change (not bisected), which moved 95 numbers of
the first copy: the frequencies by at most 8.2e-8 (the 5.6 Hz fixed-free n = 1 bending mode) and
the split of the mid-fixed mode pairs by 5e-7 relative. That is the float64 floor of those modes, not an error of
either solver: on that mode ARPACK with SuperLU, ARPACK with the banded factor and the Lanczos
solver differ by 7e-8 to 9e-8 (each with backward error 3e-17), and the float64 Rayleigh quotient
of one vector differs from its extended-precision value by 1.2e-7 (K φ of a low mode cancels to
ε·‖K‖/(λ‖M‖) = 7e-5 per row). The small cavity's copy is the first one.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from baseline import differences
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
