"""RF stage: the accelerating TM0 modes of the cavity's inner contour (issue 12).

Public API
----------
mesh_vacuum(segments_mm, size_mm, wall_size_mm) -> CavityMesh   vacuum under the contour, triangle6
pillbox_contour(R_mm, d_mm)                                     closed cylinder (verification)
solve_tm0(mesh, count, end_closure) -> TM0Modes                 H_phi formulation, P2, shift-invert
ModeField                                                       one mode: exact E, H anywhere; npz/vtu
mode_figures(field) -> ModeFigures                              U, V, R/Q, G, surface peaks
analyse(cavity, config) -> RFResult                              the stage: passband, pi mode, figures of merit
analyse_rf(geom, rf_config) -> RFResult                         the same from the profile and [rf]
RFResult.save(folder) / RFResult.load(folder)                   rf.json, fields.npz, fields.vtu
summary_markdown(result), write_figures(result, folder)         presentation
tune_equator(config) -> TuningResult, write_tuned_config(...)   Req / end-cell tuning

Examples
--------
>>> from cavityrom.rf import mesh_vacuum, pillbox_contour, solve_tm0, C0, X01
>>> modes = solve_tm0(mesh_vacuum(pillbox_contour(100.0, 50.0), 10.0, 10.0), count=1)
>>> round(float(modes.frequencies_hz[0]) / (X01 * C0 / (2 * 3.141592653589793 * 0.1)), 5)
1.0
"""

from .analysis import (
    CouplingFit,
    ModeFigures,
    analyse_rf,
    fit_dispersion,
    iris_planes_m,
    mode_figures,
)
from .fields import AxisField, ModeField, WallFields
from .figures import write_figures
from .mesh import VACUUM_BOUNDARIES, mesh_vacuum, pillbox_contour
from .result import SCHEMA, RFResult
from .solve import C0, EPS0, ETA0, MU0, X01, TM0Modes, solve_tm0
from .stage import analyse, save_outputs
from .summary import summary_markdown
from .tuning import TuningResult, tune_equator, write_tuned_config

__all__ = [
    "analyse", "save_outputs",
    "mesh_vacuum", "pillbox_contour", "VACUUM_BOUNDARIES", "solve_tm0", "TM0Modes", "ModeField",
    "AxisField", "WallFields", "mode_figures", "ModeFigures", "fit_dispersion", "CouplingFit",
    "iris_planes_m", "analyse_rf", "RFResult", "SCHEMA", "summary_markdown", "write_figures",
    "tune_equator", "TuningResult", "write_tuned_config", "C0", "MU0", "EPS0", "ETA0", "X01",
]
