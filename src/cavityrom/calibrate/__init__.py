"""cavityrom.calibrate: finite-element model updating against measured or reference frequencies.

Public API
----------
read_targets, parse_targets, table2_targets, Target     what to fit (CSV or the paper's Table 2)
parse_vary, Parameter                                    which config keys, within which bounds
calibrate(config, targets, parameters) -> CalibrationResult
analyse_identifiability(J, r, parameters, values)        errors, correlation, null directions
SerialEvaluator, DaskEvaluator                           where the FE solves run
save_outputs(result, folder)                             calibration.json, calibrated.toml, figure, summary
"""

from .driver import CalibrationResult, calibrate
from .identifiability import Identifiability, analyse_identifiability
from .model import DaskEvaluator, SerialEvaluator, model_listing
from .parameters import Parameter, parse_vary
from .targets import Target, check_targets, parse_targets, read_targets, table2_targets

__all__ = ["calibrate", "CalibrationResult", "Identifiability", "analyse_identifiability",
           "DaskEvaluator", "SerialEvaluator", "model_listing", "Parameter", "parse_vary",
           "Target", "check_targets", "parse_targets", "read_targets", "table2_targets"]
