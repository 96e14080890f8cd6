"""``cavityrom rf --tune``: Req to the target pi frequency, end-cell lengths to a flat field.

Oracle: the tuned geometry, solved again from the written TOML, has its pi mode at the target
(within the tuning tolerance) and a flatness of at least 95 %. Full form: the nine-cell cavity
with its equator 0.2 mm too large and the left end half-cell 1.5 mm too short; reduced form
(CAVITYROM_REDUCED): three cells with the left end half-cell 1.7 mm too short (flatness 60 %),
on a coarser RF mesh.
"""

import json
import os

import pytest

from cavityrom.cli import stage_options
from cavityrom.config import load_config
from cavityrom.graph import run_command
from cavityrom.rf.tuning import tune_equator

REDUCED = bool(os.environ.get("CAVITYROM_REDUCED"))


@pytest.mark.slow
def test_tune_then_solve_the_written_config(tmp_path):
    if REDUCED:
        over = ["geometry.cells=3", "geometry.end_cell_left.L=54.0",
                "rf.mesh_size_mm=6.0", "rf.wall_mesh_size_mm=2.0"]   # the tuning logic, not accuracy
    else:
        over = ["geometry.mid_cell.Req=103.553", "geometry.end_cell_left.Req=103.553",
                "geometry.end_cell_right.Req=103.553", "geometry.end_cell_left.L=54.216"]
    cfg = load_config(overrides=over)
    args = stage_options("rf", ["--tune", "--no-figures", "--tuned-config", str(tmp_path / "my.toml")])
    result = run_command("rf", cfg, args, tmp_path / "out")
    tuning = json.loads((tmp_path / "out" / "tuning.json").read_text())
    assert tuning["converged"]
    assert tuning["history"][0]["flatness"] < 0.95      # the starting point needed flattening
    target = cfg.rf.target_frequency_hz
    assert abs(result.pi_mode_frequency_hz - target) <= 1e-6 * target
    assert result.field_flatness >= 0.95
    # the written configuration reproduces the tuned cavity
    tuned = load_config(tmp_path / "my.toml")
    assert tuned.geometry.mid_cell.Req == pytest.approx(tuning["req_mm"], abs=1e-12)
    assert tuned.geometry.end_cell_left.L == pytest.approx(tuning["end_left_L_mm"], abs=1e-12)
    assert tuned.rf == cfg.rf and tuned.material == cfg.material
    assert (tmp_path / "out" / "tuned.toml").read_text() == (tmp_path / "my.toml").read_text()


def test_tuning_rejects_bad_flatness():
    from cavityrom.errors import InputError

    with pytest.raises(InputError) as exc:
        tune_equator(load_config(overrides=["geometry.cells=1"]), min_flatness=1.5)
    assert exc.value.parameter == "--min-flatness"
