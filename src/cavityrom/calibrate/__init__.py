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
prepare_job(config, targets, vary) -> CalibrationJob     the command's checks; run_job(job) fits

The names are imported on first use, so that ``cavityrom calibrate`` can refuse bad input
before SciPy, Matplotlib and the FE code are loaded.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module that defines it
_LAZY = {
    "calibrate": "driver", "CalibrationResult": "driver", "Problem": "driver",
    "Identifiability": "identifiability", "analyse_identifiability": "identifiability",
    "DaskEvaluator": "model", "SerialEvaluator": "model", "evaluate": "model",
    "model_listing": "model", "Parameter": "parameters", "check_box": "parameters",
    "parse_vary": "parameters", "save_outputs": "report", "Target": "targets",
    "check_targets": "targets", "parse_targets": "targets", "read_targets": "targets",
    "table2_targets": "targets", "CalibrationJob": "job", "prepare_job": "job", "run_job": "job",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'cavityrom.calibrate' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
