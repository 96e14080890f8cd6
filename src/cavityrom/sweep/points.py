"""Sample points: each point's config built, validated and checked before any work, and hashed.

:func:`prepare` turns a :class:`~cavityrom.sweep.spec.SweepSpec` over a base config into
:class:`SamplePoint` objects. Every point's config is built by
:func:`cavityrom.config.config_from_dict` (every key's type and range checks apply), then every
stage the outputs need runs its ``check`` on its config part (e.g. the geometry's feasibility)
and the point's own work is estimated (:func:`check_point_budget`: the estimates of its stages
against the budget); the first failure raises :class:`~cavityrom.errors.InputError` naming the key and the point.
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
from .outputs import stage_wants, stages_needed
from .spec import SweepSpec

__all__ = ["SamplePoint", "prepare", "point_hash", "check_point_budget", "split_item"]


@dataclass(frozen=True)
class SamplePoint:
    """One sample: its index, the varied values, its whole config and its content hash."""

    index: int
    values: dict[str, Any]
    config: Config
    hash: str

    def describe(self) -> str:
        return f"point {self.index} (" + ", ".join(f"{k}={v!r}" for k, v in self.values.items()) + ")"


def split_item(key: str) -> tuple[str, int | None]:
    """``("a.b", 1)`` for ``"a.b[1]"``, ``("a.b", None)`` for ``"a.b"`` (a spec key names one item
    of a list key so; the spec's key pattern admits only digits in the brackets)."""
    if key.endswith("]") and "[" in key:
        name, index = key[:-1].split("[", 1)
        return name, int(index)
    return key, None


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``key`` in the config dict ``data``: ``KEY[i]`` sets one item of a list key, and one
    number given for a list key sets every item (``geometry.beam_pipe_length_mm=121``)."""
    node = data
    key, item = split_item(key)
    *sections, last = key.split(".")
    for i, name in enumerate(sections):
        if name not in node or not isinstance(node[name], dict):
            raise InputError(key, f"unknown config section {'.'.join(sections[:i + 1])!r}; "
                                  f"allowed: {', '.join(k for k, v in node.items() if isinstance(v, dict))}")
        node = node[name]
    if last not in node:
        raise InputError(key, f"unknown config key; allowed here: {', '.join(sorted(node))}")
    current = node[last]
    if item is not None:
        if not isinstance(current, list):
            raise InputError(f"{key}[{item}]", f"{key} is not a list; drop [{item}]")
        if not 0 <= item < len(current):
            raise InputError(f"{key}[{item}]", f"{key} has {len(current)} items; index {item} "
                                               "is out of range")
        if value is not None:
            current[item] = value
        return
    if isinstance(current, list) and isinstance(value, (int, float)) and not isinstance(value, bool):
        node[last] = [value] * len(current)   # one value for every item
        return
    node[last] = list(value) if isinstance(value, tuple) else value


def point_hash(config: Config, stages: Sequence[str], outputs: Sequence[str],
               method: dict[str, Any] | None = None) -> str:
    """Content hash of the config parts of ``stages``, the ``outputs``, the method (full, or
    reduced with its tolerance) and the package source."""
    from ..registry import stage_named

    parts = {name: stage_named(name).part(config).to_dict() for name in stages}
    data = {"parts": parts, "outputs": list(outputs), "code": source_digest()}
    if method and method.get("method", "full") != "full":
        data["method"] = method
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


#: config sections the stages' estimates read (:attr:`cavityrom.stage.Stage.estimate`)
_BUDGET_SECTIONS = ("geometry", "mesh", "modes", "limits")


def check_point_budget(config: Config, stages: Sequence[str], checked: set | None = None,
                       wants: dict | None = None) -> None:
    """Refuse a sample point whose own work would not fit, before any point runs: the combined
    estimate of the stages it evaluates (each with the options its outputs ask for) against the
    budget (:func:`cavityrom.geometry.budget.check_budget`).

    Parameters
    ----------
    config : Config
        The point's whole config.
    stages : sequence of str
        The stages the point runs (:func:`~cavityrom.sweep.outputs.stages_needed`).
    checked : set, optional
        Estimates already made (their config sections), updated: points that share them are
        not estimated again.
    wants : dict, optional
        Stage -> options its outputs ask for (:func:`~cavityrom.sweep.outputs.stage_wants`).

    Raises
    ------
    InputError
        Naming the key that drives the estimate, with the estimate and the budget.
    """
    from ..geometry.budget import check_budget
    from ..registry import stage_named
    from ..stage import option_values

    checked = set() if checked is None else checked
    whole = config.to_dict()
    tag = json.dumps({k: whole[k] for k in _BUDGET_SECTIONS}, sort_keys=True)
    if tag in checked:
        return
    chosen = [(stage_named(n), option_values(stage_named(n).options, (wants or {}).get(n)))
              for n in stages]
    check_budget(config, "sweep point", lambda cfg: [st.estimate(cfg, o) for st, o in chosen])
    checked.add(tag)


#: from this many points on, :func:`prepare` checks them on the executor's processes
PARALLEL_CHECKS = 64


def prepare(spec: SweepSpec, base: Config, outputs: Sequence[str],
            method: dict[str, Any] | None = None) -> list[SamplePoint]:
    """Every point of ``spec`` over ``base``, validated and checked (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    base : Config
        The config the varied keys replace values of (``--config`` and ``--set``).
    outputs : sequence of str
        Output names (already checked); decide the stages whose checks run and the hash.
    method : dict, optional
        ``{"method": "reduced", "tolerance": ...}`` for a reduced study (in the hash).

    Returns
    -------
    list of SamplePoint

    Raises
    ------
    InputError
        An unknown key, an invalid value, an infeasible geometry at some point (naming the key
        and the point), or a varied key that none of the needed stages reads.
    """
    from ..executor import current
    from ..registry import stage_named

    stages = stages_needed(outputs)
    _check_keys_read(spec.keys, stages, base)
    base_dict = base.to_dict()
    wants = stage_wants(outputs)
    checked: set = set()

    def point(index: int, values: dict[str, Any]) -> SamplePoint:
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
            check_point_budget(config, stages, checked, wants)
        except InputError as exc:
            raise InputError(exc.parameter, f"{exc.message} (at sweep {label})") from None
        return SamplePoint(index, values, config, point_hash(config, stages, outputs, method))

    todo = list(enumerate(spec.points()))
    # a Monte Carlo's checks (a geometry's offset check is some 60 ms) run on every core: a few
    # chunks per process of the executor; a failure names its point either way
    executor = current()
    parts = 4 * executor.threads if len(todo) >= PARALLEL_CHECKS else 1
    size = max(1, -(-len(todo) // parts))
    chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
    points = [p for part in executor.map([lambda c=c: [point(i, v) for i, v in c] for c in chunks],
                                         "sweep point checks") for p in part]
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
        key = split_item(key)[0]
        if not any(key == r or key.startswith(r + ".") for r in reads):
            raise InputError(key, "is not read by any stage the outputs need "
                                  f"({', '.join(stages)}), so varying it would change nothing; "
                                  "choose --outputs that depend on it")
