"""Every number of `cavityrom run` is unchanged by the stage redesign.

Oracle: copies of ``design.json``, ``rom.json`` (each support and the spillover model),
``modes.json`` and ``table2.csv`` made with the code before the redesign (``tests/data``), to
1e-9 relative. The full form runs the built-in TESLA cavity (``CAVITYROM_FULL=1``); the reduced
form, which CI runs, the small one-cell cavity of the pipeline tests.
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
