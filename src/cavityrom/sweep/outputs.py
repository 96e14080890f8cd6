"""The registry of sweep outputs: named numbers of a sample, each declaring the stages it needs.

An :class:`Output` names the registry stages it reads, each with the stage options it asks for
(``needs``: the detuning figures without the re-solve check, the design ROM alone), and computes
a flat ``{column: number or None}`` from their artifacts and the sample's config. A sample
evaluates the stages its outputs need through the stage graph (:func:`cavityrom.graph.evaluate`,
in memory): the same ``compute`` as ``cavityrom run``, with those options. Where two outputs ask
one stage for different values of an option, the stage's default (its whole product) is used.
Each stage declares its outputs (:attr:`cavityrom.stage.Stage.outputs`), so a new stage's
outputs appear here with its registry line.

Columns end in their unit (``_hz``, ``_db``, ``_kg``); ``None`` means "not found among the
computed modes" (e.g. no torsional mode within ``modes.count``) and is an empty CSV cell.

Examples
--------
>>> stages_needed(["lowest"])
('geometry', 'modes')
>>> stages_needed(["attenuation"])
('geometry', 'modes', 'rom', 'control')
>>> stages_needed(["lorentz"])
('geometry', 'modes', 'rf', 'detuning')
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import InputError
from ..stage import Output

__all__ = ["Output", "OUTPUTS", "DEFAULT_OUTPUTS", "stage_wants", "stages_needed",
           "check_outputs"]

class _Outputs(Mapping):
    """Output name -> :class:`~cavityrom.stage.Output`, gathered from the stages of the registry
    when read (a new stage's outputs appear with its registry line)."""

    def _all(self) -> dict[str, Output]:
        from .. import registry

        return {o.name: o for st in registry.STAGES for o in st.outputs}

    def __getitem__(self, name: str) -> Output:
        return self._all()[name]

    def __iter__(self):
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


#: every output of every stage, by name
OUTPUTS: Mapping[str, Output] = _Outputs()

#: outputs when ``--outputs`` is not given
DEFAULT_OUTPUTS = ("lowest", "mass")


def check_outputs(names: Sequence[str], parameter: str = "--outputs") -> tuple[str, ...]:
    """``names`` (default: :data:`DEFAULT_OUTPUTS`) if all are known, without repeats."""
    names = tuple(dict.fromkeys(names)) or DEFAULT_OUTPUTS
    for name in names:
        if name not in OUTPUTS:
            raise InputError(parameter, f"unknown output {name!r}; allowed: {', '.join(OUTPUTS)}")
    return names


def stage_wants(names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Stage -> options that the outputs ``names`` ask for together (:func:`cavityrom.graph.evaluate`):
    an option that two outputs ask different values of (or one does not ask) takes the stage's
    default."""
    wants: dict[str, dict[str, Any]] = {}
    for name in names:
        for stage, options in OUTPUTS[name].needs.items():
            if stage not in wants:
                wants[stage] = dict(options)
            else:
                wants[stage] = {k: v for k, v in wants[stage].items()
                                if k in options and options[k] == v}
    return wants


def stages_needed(names: Sequence[str]) -> tuple[str, ...]:
    """Registry stages the outputs need, their required upstream included, in registry order."""
    from ..graph import wanted_stages

    return tuple(st.name for st in wanted_stages(stage_wants(names)))
