"""cavityrom.calibrate: finite-element model updating against measured or reference frequencies.

Public API
----------
read_targets, parse_targets, table2_targets, Target     what to fit (CSV or the paper's Table 2)
parse_vary, Parameter                                    which config keys, within which bounds
calibrate(config, targets, parameters) -> CalibrationResult
Problem                                                  residuals and Jacobian at scaled x
analyse_identifiability(J, r, parameters, values)        errors, correlation, null directions
SerialEvaluator, DaskEvaluator                           where the FE solves run
save_outputs(result, folder)                             calibration.json, calibrated.toml, figure, summary
"""

from .driver import CalibrationResult, Problem, calibrate
from .identifiability import Identifiability, analyse_identifiability
from .model import DaskEvaluator, SerialEvaluator, evaluate, model_listing
from .parameters import Parameter, check_box, parse_vary
from .report import save_outputs
from .targets import Target, check_targets, parse_targets, read_targets, table2_targets

__all__ = ["calibrate", "CalibrationResult", "Problem", "Identifiability",
           "analyse_identifiability", "DaskEvaluator", "SerialEvaluator", "evaluate",
           "model_listing", "Parameter", "check_box", "parse_vary", "save_outputs", "Target",
           "check_targets", "parse_targets", "read_targets", "table2_targets"]
