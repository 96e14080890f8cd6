"""The config declaration as a JSON Schema, and the effective config as annotated TOML.

Both are generated from the one declaration of :mod:`cavityrom.config` (each key's type and
:class:`~cavityrom.config.Bound`): the bounds an editor checks a TOML file against are the bounds
:func:`~cavityrom.config.load_config` enforces. Cross-key checks (``Req > Ri``, ...) are not
expressible in the schema and are made by cavityrom only.

Examples
--------
>>> schema = json_schema()
>>> schema["properties"]["geometry"]["properties"]["wall_thickness_mm"]["exclusiveMinimum"]
0.0
>>> schema["properties"]["rom"]["properties"]["bc"]["enum"]
['free-free', 'fixed-free', 'mid-fixed']
"""

from __future__ import annotations

import json
import typing
from typing import Any

from .config import Bound, Config, default_config, key_specs

__all__ = ["SCHEMA_DIALECT", "json_schema", "value_schema", "config_toml"]

#: the JSON Schema dialect of :func:`json_schema`
SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def value_schema(tp: Any, bound: Bound) -> dict[str, Any]:
    """The JSON Schema of one value of type ``tp`` (a key's annotation) within ``bound``.

    Parameters
    ----------
    tp : type
        ``float``, ``int``, ``bool``, ``str`` or a ``tuple[...]`` of them.
    bound : Bound
        Range (of every number of a list), choices, number of entries.

    Returns
    -------
    dict
        ``type`` and ``minimum``/``exclusiveMinimum``/``maximum``/``exclusiveMaximum``, ``enum``,
        ``items``/``prefixItems``/``minItems``/``maxItems`` as declared.
    """
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            out = {"type": "array", "items": value_schema(args[0], bound)}
            if bound.items is not None:
                out["minItems"], out["maxItems"] = bound.items
            return out
        return {"type": "array", "prefixItems": [value_schema(a, bound) for a in args],
                "items": False, "minItems": len(args), "maxItems": len(args)}
    if tp is bool:
        return {"type": "boolean"}
    if tp is str:
        return {"type": "string", **({"enum": list(bound.choices)} if bound.choices else {})}
    out: dict[str, Any] = {"type": "integer" if tp is int else "number"}
    if bound.lo is not None:
        out["exclusiveMinimum" if bound.lo_open else "minimum"] = bound.lo
    if bound.hi is not None:
        out["exclusiveMaximum" if bound.hi_open else "maximum"] = bound.hi
    return out


def _description(bound: Bound) -> str:
    unit = f" [{bound.unit}]" if bound.unit else ""
    why = f" ({bound.why})" if bound.why else ""
    return f"{bound.doc}{unit}{why}"


def _section(cls: type) -> dict[str, Any]:
    doc = (cls.__doc__ or "").strip().splitlines()
    return {"type": "object", "description": doc[0] if doc else "", "properties": {},
            "additionalProperties": False}


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a config TOML file, from the config declaration.

    Every key with its type, bounds, choices, default (the built-in TESLA cavity) and
    description (with its unit). No key is required (a file gives only what it changes) and no
    other key is allowed (a typo is an error, as :func:`~cavityrom.config.load_config` has it).

    Returns
    -------
    dict
        Strict JSON (``json.dumps(..., allow_nan=False)`` succeeds).
    """
    root = {"$schema": SCHEMA_DIALECT, "title": "cavityrom configuration",
            **_section(Config)}
    defaults = default_config().to_dict()
    for s in key_specs():
        node, cls, value = root, Config, defaults
        *sections, leaf = s.key.split(".")
        for part in sections:
            cls, value = typing.get_type_hints(cls)[part], value[part]
            node = node["properties"].setdefault(part, _section(cls))
        node["properties"][leaf] = {**value_schema(s.type, s.bound),
                                    "description": _description(s.bound), "default": value[leaf]}
    return root


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return json.dumps(value)  # int, or str as a TOML basic string


def config_toml(config: Config, sources: dict[str, str] | None = None) -> str:
    """``config`` as a TOML file, each key followed by a comment saying where it came from.

    Parameters
    ----------
    config : Config
    sources : dict, optional
        Dotted key -> source (:func:`~cavityrom.config.effective_config`); no comments if None.

    Returns
    -------
    str
        TOML that :func:`~cavityrom.config.load_config` reads back to ``config``.
    """
    lines: list[str] = []

    def table(data: dict[str, Any], prefix: str) -> None:
        leaves = [k for k, v in data.items() if not isinstance(v, dict)]
        if leaves:
            lines.append(f"\n[{prefix}]")
        for k in leaves:
            note = f"  # {sources[f'{prefix}.{k}']}" if sources else ""
            lines.append(f"{k} = {_toml_value(data[k])}{note}")
        for k, v in data.items():
            if isinstance(v, dict):
                table(v, f"{prefix}.{k}" if prefix else k)

    table(config.to_dict(), "")
    return "\n".join(lines).lstrip("\n") + "\n"

