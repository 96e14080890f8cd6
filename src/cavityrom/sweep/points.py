"""Sample points: each point's config built, validated and checked before any work, and hashed.

:func:`prepare` turns a :class:`~cavityrom.sweep.spec.SweepSpec` over a base config into
:class:`SamplePoint` objects. Every point's config is built by
:func:`cavityrom.config.config_from_dict` (every key's type and range checks apply), then every
stage the outputs need runs its ``check`` on its config part (e.g. the geometry's feasibility);
the first failure raises :class:`~cavityrom.errors.InputError` naming the key and the point.
A point's hash covers the config parts of the stages its outputs need, the outputs and the
package source (:func:`cavityrom.stage.source_digest`): the name of its result file.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..config import Config, config_from_dict
from ..errors import InputError
from ..stage import source_digest
from .outputs import stages_needed
from .spec import SweepSpec

__all__ = ["SamplePoint", "prepare", "point_hash"]


@dataclass(frozen=True)
class SamplePoint:
    """One sample: its index, the varied values, its whole config and its content hash."""

    index: int
    values: dict[str, Any]
    config: Config
    hash: str

    def describe(self) -> str:
        return f"point {self.index} (" + ", ".join(f"{k}={v!r}" for k, v in self.values.items()) + ")"


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    node = data
    *sections, last = key.split(".")
    for i, name in enumerate(sections):
        if name not in node or not isinstance(node[name], dict):
            raise InputError(key, f"unknown config section {'.'.join(sections[:i + 1])!r}; "
                                  f"allowed: {', '.join(k for k, v in node.items() if isinstance(v, dict))}")
        node = node[name]
    if last not in node:
        raise InputError(key, f"unknown config key; allowed here: {', '.join(sorted(node))}")
    node[last] = list(value) if isinstance(value, tuple) else value


def point_hash(config: Config, stages: Sequence[str], outputs: Sequence[str]) -> str:
    """Content hash of the config parts of ``stages``, the ``outputs`` and the package source."""
    from ..registry import stage_named

    parts = {name: stage_named(name).part(config).to_dict() for name in stages}
    text = json.dumps({"parts": parts, "outputs": list(outputs), "code": source_digest()},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def prepare(spec: SweepSpec, base: Config, outputs: Sequence[str]) -> list[SamplePoint]:
    """Every point of ``spec`` over ``base``, validated and checked (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    base : Config
        The config the varied keys replace values of (``--config`` and ``--set``).
    outputs : sequence of str
        Output names (already checked); decide the stages whose checks run and the hash.

    Returns
    -------
    list of SamplePoint

    Raises
    ------
    InputError
        An unknown key, an invalid value, an infeasible geometry at some point (naming the key
        and the point), or a varied key that none of the needed stages reads.
    """
    from ..registry import stage_named

    stages = stages_needed(outputs)
    _check_keys_read(spec.keys, stages, base)
    base_dict = base.to_dict()
    points, checked = [], set()
    for index, values in enumerate(spec.points()):
        data = copy.deepcopy(base_dict)
        label = "point " + str(index) + " (" + ", ".join(f"{k}={v!r}" for k, v in values.items()) + ")"
        try:
            for key, value in values.items():
                _set(data, key, value)
            config = config_from_dict(data)
            for name in stages:
                st = stage_named(name)
                if st.check is None:
                    continue
                part = st.part(config)
                tag = (name, json.dumps(part.to_dict(), sort_keys=True))
                if tag not in checked:  # e.g. one geometry check per distinct geometry
                    st.check(config, {})
                    checked.add(tag)
        except InputError as exc:
            raise InputError(exc.parameter, f"{exc.message} (at sweep {label})") from None
        points.append(SamplePoint(index, values, config, point_hash(config, stages, outputs)))
    seen: dict[str, SamplePoint] = {}
    for p in points:
        if p.hash in seen:
            raise InputError(spec.keys[0], f"{p.describe()} and {seen[p.hash].describe()} give "
                                           "the same config (values that round to the same number?)")
        seen[p.hash] = p
    return points


def _check_keys_read(keys: Sequence[str], stages: Sequence[str], base: Config) -> None:
    """Every varied key must exist and be read by one of the stages (else every point would
    give the same row)."""
    from ..registry import stage_named

    reads = {r for name in stages for r in stage_named(name).reads}
    for key in keys:
        _set(copy.deepcopy(base.to_dict()), key, None)  # an unknown key: InputError naming it
        if not any(key == r or key.startswith(r + ".") for r in reads):
            raise InputError(key, "is not read by any stage the outputs need "
                                  f"({', '.join(stages)}), so varying it would change nothing; "
                                  "choose --outputs that depend on it")
