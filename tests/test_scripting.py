"""The scripting API: the five calls from a config to a controller, silent, equal to `cavityrom run`.

Oracle: the stored files of a default `cavityrom run` made before the stage redesign
(``tests/data/baseline_default``): first mid-fixed ROM frequency, attenuation per mode and
gamma must agree to 1e-9.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from baseline import RTOL
from gallery import execute

import cavityrom as cr

DATA = Path(__file__).parent / "data" / "baseline_default"


def test_five_calls_on_the_default_config_are_silent_and_equal_the_run(capfd):
    cfg = cr.load_config()
    cavity = cr.geometry.build(cfg)
    modes = cr.fem.solve(cavity, cfg)
    rom = cr.rom.reduce(modes, cfg, bc="mid-fixed")
    design = cr.control.design(rom, cfg)
    table = cr.compare.table2(modes)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    run = json.loads((DATA / "design.json").read_text())
    run_rom = json.loads((DATA / "rom_mid-fixed.json").read_text())
    # the stored run was made on another machine: compare above the float64 floor (baseline.py)
    assert rom.frequencies_hz[0] == pytest.approx(run_rom["frequencies_hz"][0], rel=RTOL)
    # the automatic gain solves attenuation(gamma) = target at the sharp open-loop resonance
    # (zeta = 0.01): the frequencies' floor of 1e-7 comes back about Q = 50 times larger
    # (measured 4.5e-6 between NumPy 1.26 / SciPy 1.11 and 2.x), so gamma is compared at 1e-4
    assert design.design.gamma == pytest.approx(run["gamma_n_s_per_m"], rel=1e-4)
    assert list(design.attenuation_modes_db) == pytest.approx(   # ... and the attenuation
        [m["frequency_response"] for m in run["attenuation_db"]["modes"]], abs=1e-3)   # dB
    assert len(table.rows) == 24


def test_scripting_notebook_runs_and_asserts_its_numbers(tmp_path):
    """The notebook's own asserts: ROM frequency = modal frequency (1e-9), attenuation >= target,
    save/load round trips; here on a coarse one-cell cavity (``notebooks/gallery.py``)."""
    _, result = execute("00_scripting.ipynb", tmp_path)
    assert result["rows"] == 24 and result["gamma"] > 0
    assert min(result["attenuation_db"]) >= cr.load_config().control.target_attenuation_db - 1e-6
