"""The one registry of stages, in an order where every stage follows its upstream stages.

A new stage plugs in here (and nowhere else): the pipeline, the hashes, the report and the
key-coverage tests all walk this tuple.
"""

from __future__ import annotations

from .compare.stage import STAGE as TABLE2
from .control.stage import STAGE as CONTROL
from .detuning.stage import STAGE as DETUNING
from .fem.stage import STAGE as MODES
from .geometry.stage import STAGE as GEOMETRY
from .llrf.stage import STAGE as LLRF
from .rf.stage import STAGE as RF
from .rom.stage import STAGE as ROM
from .stage import Stage

__all__ = ["STAGES", "stage_named", "downstream_of"]

STAGES: tuple[Stage, ...] = (GEOMETRY, MODES, TABLE2, RF, DETUNING, ROM, CONTROL, LLRF)


def stage_named(name: str, stages: tuple[Stage, ...] = STAGES) -> Stage:
    """The stage called ``name``."""
    for st in stages:
        if st.name == name:
            return st
    raise KeyError(name)


def downstream_of(names: set[str], stages: tuple[Stage, ...] = STAGES) -> set[str]:
    """``names`` and every stage that depends on one of them, directly or not (an optional
    upstream counts: where it is computed, its digest is in the hash)."""
    out = set(names)
    for st in stages:  # upstream stages come first, so one pass suffices
        if out & (set(st.upstream) | set(st.optional_upstream)):
            out.add(st.name)
    return out
