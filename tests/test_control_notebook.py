"""Execute notebooks/02_rom_and_control.ipynb and check the numbers it reports."""

from __future__ import annotations

from pathlib import Path

from gallery import execute

from cavityrom.control import design_controller
from cavityrom.rom.model import ModalROM

ROOT = Path(__file__).resolve().parents[1]


def test_notebook_02_runs_and_reports_physics(tmp_path):
    """Oracles: the notebook's hand-written rom.json must give the same design as the API on the shipped
    hand-made ROM (gamma to 1e-9, cross-check of two routes to one file format); >= 20 dB at each mode,
    the steady-state simulation within 1 dB of it; dV/dt <= 0 (Lyapunov); spillover stable on the rod."""
    _, res = execute("02_rom_and_control.ipynb", tmp_path)
    ref = design_controller(ModalROM.load(ROOT / "tests" / "data" / "rom_tesla_like_3modes.json"))
    assert abs(res["gamma"] - ref.gamma) < 1e-9 * ref.gamma
    assert res["min_attenuation_db"] >= 20.0
    assert all(abs(s - a) < 1.0 for s, a in zip(res["simulated_db"], ref.design_attenuation_db()))
    assert res["vdot_max"] <= 1e-12          # W; the energy is ~1e-5 J, its rate ~1e-2 W
    assert res["spillover_stable"] is True
    assert (tmp_path / "bode_nb.png").stat().st_size > 0
    assert (tmp_path / "closed_loop_nb.png").stat().st_size > 0
