"""`cavityrom control --bc mid-fixed`: the ROMs built from the FE model of the TESLA cavity."""

import json
import os

import pytest

from cavityrom.cli import stage_options
from cavityrom.config import load_config
from cavityrom.graph import run_command
from cavityrom.rom.model import ModalROM

REDUCED = os.environ.get("CAVITYROM_REDUCED") == "1"


@pytest.mark.slow
def test_bc_path_builds_roms_and_meets_20_db(tmp_path, verification):
    """Oracles: two methods (closed-loop frequency response vs steady-state simulation within 1 dB,
    both >= 20 dB at each of the three mid-fixed longitudinal modes, zeta = 0.01); closed-loop
    eigenvalues on the full FE model (spillover verdict recorded); the ROM written into design.json
    reloads as a valid ModalROM. Reduced: 3 mm mesh, full model to 2 kHz, the n = 0 modes alone
    (the control command reads no other harmonic)."""
    overrides = ["mesh.size_mm=3.0", "control.spillover_fmax_hz=2000",
                 "modes.harmonics=[0]"] if REDUCED else []
    cfg = load_config(overrides=overrides)
    out = tmp_path / "out"
    run_command("control", cfg, stage_options("control", ["--bc", "mid-fixed"]), out)
    d = json.loads((out / "design.json").read_text())
    rom = ModalROM.from_dict(d["rom"])
    assert rom.bc == "mid-fixed" and rom.n_modes == 3
    modes = d["attenuation_db"]["modes"]
    assert all(m["frequency_response"] >= 20.0 for m in modes), modes
    assert all(abs(m["steady_state_simulation"] - m["frequency_response"]) < 1.0 for m in modes)
    sp = d["spillover"]
    assert sp["full_model_modes"] > 3
    assert isinstance(sp["stable"], bool)
    assert sp["remedies"]["collocated_velocity_sensing"]["stable"] is True   # passivity
    setting = "3 mm mesh, reduced" if REDUCED else "default mesh"
    verification(f"suppression, mid-fixed TESLA FE ROM ({setting}): smallest attenuation at a kept mode [dB]",
                 "closed-loop frequency response", min(m["frequency_response"] for m in modes), ">= 20 dB")
    verification(f"suppression, mid-fixed TESLA FE ROM ({setting}): frequency response vs simulation [dB]",
                 "steady-state time simulation", max(abs(m["steady_state_simulation"] - m["frequency_response"])
                                                     for m in modes), "< 1 dB")
    verification(f"spillover on the full FE model ({setting}, {sp['full_model_modes']} modes to "
                 f"{sp['full_model_fmax_hz']:g} Hz): stability margin -max Re(pole) [1/s]",
                 "closed-loop eigenvalues of the design around the full FE model",
                 -sp["design_on_full_model"]["spectral_abscissa_per_s"],
                 "verdict recorded, not asserted; collocated sensing stable")
