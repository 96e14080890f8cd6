"""cavityrom.rb: certified reduced-basis models of the parametric modal problem (issue 22).

Public API
----------
build_reduced_model(config, parameters, tolerance) -> ReducedModel   the offline greedy
ReducedModel.solve(config) -> ReducedSolution                        one sample, with estimates
check_tolerance(value)                                               ``--rb-tolerance``
"""

from .model import (
                    DEFAULT_TOLERANCE,
                    MAX_SNAPSHOTS,
                    SNAPSHOT_MARGIN,
                    TRAINING_POINTS,
                    ReducedModel,
                    ReducedSolution,
                    build_reduced_model,
                    check_same_model,
                    check_tolerance,
)

__all__ = ["ReducedModel", "ReducedSolution", "build_reduced_model", "check_tolerance",
           "check_same_model", "DEFAULT_TOLERANCE", "SNAPSHOT_MARGIN", "MAX_SNAPSHOTS",
           "TRAINING_POINTS"]
