"""cavityrom.rb: certified reduced-basis models of the parametric modal problem (issue 22).

Public API
----------
build_reduced_model(config, parameters, tolerance) -> ReducedModel   the offline greedy
ReducedModel.solve(config) -> ReducedSolution                        one sample, with estimates
ReducedModel.solve_statics(config) -> StaticFigures                  stiffness and df/dL
check_tolerance(value)                                               ``--rb-tolerance``

Modules: ``model`` (the model, its greedy and enrichment), ``pencil`` (Rayleigh-Ritz and the
estimates), ``affine`` (the separable terms of the operators), ``projection`` (the terms projected
on a basis, the mesh-free Ritz solve and the sketched residual), ``statics`` (the reduced
stretch case).
"""

from .affine import AFFINE_KEYS, AffineOperators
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
from .statics import ReducedStatics, StaticFigures

__all__ = ["ReducedModel", "ReducedSolution", "build_reduced_model", "check_tolerance",
           "check_same_model", "DEFAULT_TOLERANCE", "SNAPSHOT_MARGIN", "MAX_SNAPSHOTS",
           "TRAINING_POINTS", "AFFINE_KEYS", "AffineOperators", "ReducedStatics", "StaticFigures"]
