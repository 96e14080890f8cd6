"""cavityrom.sweep: design and tolerance studies (grids and Monte Carlo) on dask.distributed.

Public API
----------
SweepSpec, parse_vary, parse_sample, spec_from_toml    what to vary and how (spec)
OUTPUTS, DEFAULT_OUTPUTS, Output                        named outputs and the stages they need
prepare(spec, config, outputs) -> [SamplePoint]         every point validated, hashed
run_sweep(spec, config, out) -> SweepResult             LocalCluster or --scheduler, resumable
evaluate(config_dict, outputs) -> row                   the pure task of one sample
reduced_model(spec, config) -> ReducedModel             the certified reduced basis of a box

Examples
--------
>>> spec = SweepSpec(axes=(parse_vary("material.youngs_modulus_gpa=100,110"),))
>>> len(spec), spec.kind
(2, 'grid')
"""

from .outputs import DEFAULT_OUTPUTS, OUTPUTS, Output, stages_needed
from .points import SamplePoint, prepare
from .reduced import box_parameters, evaluate_reduced, reduced_model
from .spec import Axis, Distribution, SweepSpec, parse_sample, parse_vary, spec_from_toml
from .study import SweepResult, run_sweep
from .summary import SweepSummary, analyse
from .task import evaluate

__all__ = ["SweepSpec", "Axis", "Distribution", "parse_vary", "parse_sample", "spec_from_toml",
           "Output", "OUTPUTS", "DEFAULT_OUTPUTS", "stages_needed", "SamplePoint", "prepare",
           "run_sweep", "SweepResult", "SweepSummary", "analyse", "evaluate", "reduced_model",
           "evaluate_reduced", "box_parameters"]
