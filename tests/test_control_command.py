"""`cavityrom control` end to end on a hand-made ROM file and the analytic rod as the full model."""

import json
from pathlib import Path

import numpy as np
import pytest

from cavityrom.cli import stage_options
from cavityrom.config import load_config
from cavityrom.control.disturbance import LINE_PHASES_RAD, MEASURED_LINES_HZ
from cavityrom.errors import InputError
from cavityrom.graph import run_command
from cavityrom.rom.analytic import UniformRod, rod_rom
from cavityrom.rom.model import ModalROM

DATA = Path(__file__).parent / "data"
FIGURES = ("fig09_end_displacement_open.png", "fig10_end_displacement_closed.png",
           "fig11_control_force.png", "fig12_mode1.png", "fig13_modes.png", "bode.png",
           "controller.png", "root_locus.png", "spillover.png")


def _args(*argv):
    return stage_options("control", list(argv))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("control")
    full = rod_rom(UniformRod(1.28, 15.0, 572.0), "mid-fixed", 11, normalisation="sensor",
                   static_correction=False)
    full.save(tmp / "full_rom.json")
    out = tmp / "out"
    run_command("control", load_config(), _args("--rom", str(DATA / "rom_tesla_like_3modes.json"), "--full-rom",
                      str(tmp / "full_rom.json")), out)
    return out


def test_files_written(run_dir):
    """Oracle: the file contract - design.json, response.csv, summary.md and every figure, non-empty."""
    for name in ("design.json", "response.csv", "summary.md") + FIGURES:
        assert (run_dir / name).stat().st_size > 1000, name
    d = json.loads((run_dir / "design.json").read_text())
    assert d["schema"] == "cavityrom.control/1"
    for key in ("gamma_n_s_per_m", "feedback_gain_F", "observer", "controllability",
                "closed_loop_poles_design", "closed_loop_poles_full", "attenuation_db",
                "actuator_demand", "spillover"):
        assert key in d, key
    att = d["attenuation_db"]["modes"]
    assert all(m["frequency_response"] >= 20 for m in att)
    assert all(abs(m["steady_state_simulation"] - m["frequency_response"]) < 1 for m in att)
    assert len(d["attenuation_db"]["measured_lines"]) == 7
    assert d["spillover"]["stable"] is True
    assert "Spillover" in (run_dir / "summary.md").read_text()


def test_response_csv_matches_frequency_response(run_dir):
    """Oracle: linearity - after the transients the simulated open-loop end displacement equals the
    sum over the measured lines of |G(j w)| sin(w t + phi + arg G) from the ROM's frequency response
    (eq. 33 with damping), to 1 % of its peak."""
    data = np.genfromtxt(run_dir / "response.csv", delimiter=",", names=True)
    rom = ModalROM.load(DATA / "rom_tesla_like_3modes.json")
    t = data["t_s"]
    G = rom.frequency_response(MEASURED_LINES_HZ)
    y = sum(abs(g) * np.sin(2 * np.pi * f * t + p + np.angle(g))
            for f, g, p in zip(MEASURED_LINES_HZ, G, LINE_PHASES_RAD))
    late = t > 0.8 * t[-1]
    err = np.abs(data["y_open_m"][late] - y[late]).max()
    assert err < 0.01 * np.abs(y[late]).max()
    # the closed loop is quieter overall and the force stays finite
    assert np.std(data["y_closed_m"][late]) < np.std(data["y_open_m"][late])


@pytest.mark.parametrize("argv, parameter", [(("--gamma", "0"), "--gamma"), (("--gamma", "-3"), "--gamma")])
def test_bad_gamma_before_writing(tmp_path, argv, parameter):
    """Oracle: the CLI contract - InputError naming the option, and nothing written."""
    out = tmp_path / "never"
    with pytest.raises(InputError) as err:
        run_command("control", load_config(), _args("--rom", str(DATA / "rom_tesla_like_3modes.json"), *argv), out)
    assert err.value.parameter == parameter and not out.exists()


def test_zero_b_rom_file_before_writing(tmp_path):
    """Oracle: a ROM whose actuator drives no mode is refused (rom.b) before any file is written."""
    d = json.loads((DATA / "rom_tesla_like_3modes.json").read_text())
    d["b"] = [0.0, 0.0, 0.0]
    (tmp_path / "rom.json").write_text(json.dumps(d))
    out = tmp_path / "never"
    with pytest.raises(InputError) as err:
        run_command("control", load_config(), _args("--rom", str(tmp_path / "rom.json")), out)
    assert err.value.parameter == "rom.b" and not out.exists()


@pytest.mark.parametrize("extra, key", [
    (["--gamma", "0"], "--gamma"),
    (["--set", "control.observer_poles=[[-100,200],[-100,200],[-5,0],[-7,0]]"], "control.observer_poles"),
    (["--set", "control.observer_poles=[[100,200],[-300,400],[-5,0],[-7,0]]"], "control.observer_poles"),
])
def test_cli_exit_code_2_names_the_key(tmp_path, capsys, extra, key):
    """Oracle: the CLI contract - exit code 2, one line naming the parameter, nothing written."""
    from cavityrom.cli import main

    out = tmp_path / "never"
    rc = main(["control", "--quiet", "--rom", str(DATA / "rom_tesla_like_3modes.json"), "--out", str(out), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and key in err[0]
    assert not out.exists()
