"""Mesh convergence of the rf stage: halving both mesh sizes (vacuum and wall).

Oracle: a converged discretisation (the issue's bounds: pi frequency < 1e-5 relative, R/Q <
0.2 %). Full form: the default nine-cell TESLA cavity; reduced form (CAVITYROM_REDUCED): three
TESLA cells (same cell shapes and mesh sizes, a third of the unknowns).
"""

import dataclasses
import os

import pytest

from cavityrom.config import load_config
from cavityrom.geometry import build_geometry
from cavityrom.rf import analyse_rf

REDUCED = bool(os.environ.get("CAVITYROM_REDUCED"))


@pytest.mark.slow
def test_halving_mesh_sizes_converges(verification):
    cfg = load_config(overrides=["geometry.cells=3"] if REDUCED else [])
    geom = build_geometry(cfg.geometry)
    coarse = analyse_rf(geom, cfg.rf)
    fine_cfg = dataclasses.replace(cfg.rf, mesh_size_mm=cfg.rf.mesh_size_mm / 2,
                                   wall_mesh_size_mm=cfg.rf.wall_mesh_size_mm / 2)
    fine = analyse_rf(geom, fine_cfg)
    assert fine.mesh["dofs"] > 2.5 * coarse.mesh["dofs"]
    assert abs(coarse.pi_mode_frequency_hz / fine.pi_mode_frequency_hz - 1) < 1e-5
    assert abs(coarse.r_over_q_ohm / fine.r_over_q_ohm - 1) < 2e-3
    # the surface peaks converge too (gradients at the wall: looser)
    assert abs(coarse.epk_over_eacc / fine.epk_over_eacc - 1) < 1e-2
    assert abs(coarse.bpk_over_eacc_mt_per_mv_m / fine.bpk_over_eacc_mt_per_mv_m - 1) < 1e-2
    body = "three TESLA cells (reduced)" if REDUCED else "TESLA nine-cell"
    verification(f"RF, {body}: pi mode frequency, halving both mesh sizes", "the refined discretisation",
                 abs(coarse.pi_mode_frequency_hz / fine.pi_mode_frequency_hz - 1), "< 1e-5 relative")
    verification(f"RF, {body}: R/Q, halving both mesh sizes", "the refined discretisation",
                 abs(coarse.r_over_q_ohm / fine.r_over_q_ohm - 1), "< 2e-3 relative")
