"""Configuration: defaults match the published TESLA shape, typos and bad values are refused."""

import pytest

from cavityrom.config import config_from_dict, load_config
from cavityrom.errors import InputError


def test_default_is_tesla_nine_cell_niobium():
    """Oracle: TESLA half-cell table (Aune et al. 2000, via cavsim2d) and the niobium handbook."""
    cfg = load_config()
    g = cfg.geometry
    assert g.cells == 9
    assert (g.mid_cell.A, g.mid_cell.B, g.mid_cell.a, g.mid_cell.b) == (42.0, 42.0, 12.0, 19.0)
    assert (g.mid_cell.Ri, g.mid_cell.L, g.mid_cell.Req) == (35.0, 57.7, 103.353)
    assert (g.end_cell_left.a, g.end_cell_left.b, g.end_cell_left.L) == (10.0, 13.5, 55.716)
    assert (g.end_cell_right.a, g.end_cell_right.b, g.end_cell_right.L) == (9.0, 12.8, 56.815)
    # active length of DESIGN/issue 2: 16 mid half-cells + two end half-cells
    active = 16 * g.mid_cell.L + g.end_cell_left.L + g.end_cell_right.L
    assert active == pytest.approx(1035.731, abs=1e-9)
    assert cfg.material.youngs_modulus_pa == pytest.approx(104.9e9)


def test_overrides_are_typed_toml_values():
    cfg = load_config(overrides=["geometry.wall_thickness_mm=3", "rom.bc=fixed-free",
                                 "modes.harmonics=[0, 1, 2]"])
    assert cfg.geometry.wall_thickness_mm == 3.0 and isinstance(cfg.geometry.wall_thickness_mm, float)
    assert cfg.rom.bc == "fixed-free"
    assert cfg.modes.harmonics == (0, 1, 2)


@pytest.mark.parametrize(
    "override, parameter",
    [
        ("geometry.wall_thicknes_mm=3", "geometry.wall_thicknes_mm"),   # typo
        ("geometry.mid_cell.q=1", "geometry.mid_cell.q"),
        ("geometry.cells=9.5", "geometry.cells"),
        ("geometry.cells=-1", "geometry.cells"),
        ("geometry.wall_thickness_mm=0", "geometry.wall_thickness_mm"),
        ("geometry.mid_cell.Req=30", "geometry.mid_cell.Req"),
        ("material.poisson_ratio=0.5", "material.poisson_ratio"),
        ("material.youngs_modulus_gpa=-1", "material.youngs_modulus_gpa"),
        ("mesh.size_mm=0", "mesh.size_mm"),
        ("modes.count=0", "modes.count"),
        ("modes.harmonics=[-1]", "modes.harmonics"),
        ("modes.supports=['pinned']", "modes.supports"),
        ("modes.supports=[]", "modes.supports"),
        ("rom.bc=fixed-fixed", "rom.bc"),
        ("rom.normalisation=unit", "rom.normalisation"),
        ("control.observer=magic", "control.observer"),
    ],
)
def test_bad_values_name_the_parameter(override, parameter):
    with pytest.raises(InputError) as err:
        load_config(overrides=[override])
    assert err.value.parameter == parameter


def test_user_file_over_defaults(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[geometry]\ncells = 3\n[material]\ndensity_kg_m3 = 8600.0\n")
    cfg = load_config(f)
    assert cfg.geometry.cells == 3 and cfg.material.density_kg_m3 == 8600.0
    assert cfg.geometry.mid_cell.Req == 103.353  # untouched defaults stay
    f.write_text("[geometry\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(f)


def test_digest_changes_with_any_key():
    a = load_config().digest()
    assert a == config_from_dict({}).digest()
    assert a != load_config(overrides=["mesh.size_mm=2.0"]).digest()


# ---------------------------------------------------------------- declared bounds (issue 11)
import dataclasses  # noqa: E402
import math  # noqa: E402
import tomllib  # noqa: E402
import typing  # noqa: E402
from importlib import resources  # noqa: E402

from cavityrom.config import key_spec, key_specs, validate_value  # noqa: E402

SPECS = key_specs()


def _flat(d, prefix=""):
    for k, v in d.items():
        name = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield from _flat(v, name)
        else:
            yield name


def _scalar_type(tp):
    while typing.get_origin(tp) is tuple:
        tp = typing.get_args(tp)[0]
    return tp


def _toml(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if value != value else ("inf" if value > 0 else "-inf")
    return repr(value) if not isinstance(value, str) else f'"{value}"'


def _with_first(value, new, key=None):
    """``value`` (a scalar or nested list) with its first scalar replaced by ``new``; an empty
    list becomes one item of the key's type (a pair [re, im] for observer_poles, else a number)."""
    if isinstance(value, (list, tuple)):
        if not value:
            item = typing.get_args(key_spec(key).type)[0] if key else tuple
            return [[new, 1.0]] if typing.get_origin(item) is tuple or item is tuple else [new]
        return [_with_first(value[0], new, None)] + list(value[1:])
    return new


DEFAULTS = load_config().to_dict()


def _default(key):
    node = DEFAULTS
    for part in key.split("."):
        node = node[part]
    return node


def test_every_key_is_declared_once_with_its_documentation():
    """Oracle: default.toml is the list of keys; each has a Bound with a meaning and a unit/range."""
    toml_keys = set(_flat(tomllib.loads(resources.files("cavityrom").joinpath("default.toml")
                                        .read_text(encoding="utf-8"))))
    assert {s.key for s in SPECS} == toml_keys
    for s in SPECS:
        assert s.bound.doc, s.key
        tp = _scalar_type(s.type)
        if tp in (int, float):
            assert s.bound.lo is not None and s.bound.hi is not None, f"{s.key} needs a range"
        if tp is str:
            assert s.bound.choices, s.key


NUMBER_KEYS = [s.key for s in SPECS if _scalar_type(s.type) in (int, float)]


@pytest.mark.parametrize("key", NUMBER_KEYS)
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_non_finite_values_are_refused_for_every_number_key(key, bad):
    value = _with_first(_default(key), bad, key)
    with pytest.raises(InputError) as err:
        load_config(overrides=[f"{key}={_toml(value)}"])
    assert err.value.parameter == key


@pytest.mark.parametrize("key", NUMBER_KEYS)
def test_every_range_end_is_enforced(key):
    """Just outside each declared end is refused (naming the key); the closed ends are allowed."""
    b = key_spec(key).bound
    tp = _scalar_type(key_spec(key).type)
    default = _default(key)
    for end, open_, step in ((b.lo, b.lo_open, -1), (b.hi, b.hi_open, +1)):
        outside = end + step * (1 if tp is int else max(abs(end) * 1e-6, 1e-9))
        if open_:
            outside = end
        with pytest.raises(InputError) as err:
            validate_value(key, _with_first(default, tp(outside), key))
        assert err.value.parameter == key
        if not open_:
            validate_value(key, _with_first(default, tp(end), key))


@pytest.mark.parametrize("key", [s.key for s in SPECS if _scalar_type(s.type) is int])
def test_integer_keys_refuse_fractions(key):
    with pytest.raises(InputError) as err:
        load_config(overrides=[f"{key}={_toml(_with_first(_default(key), 2.5, key))}"])
    assert err.value.parameter == key


def test_key_spec_and_validate_value_serve_sweeps_and_calibration():
    s = key_spec("geometry.wall_thickness_mm")
    assert (s.bound.unit, s.bound.lo, s.bound.lo_open, s.type) == ("mm", 0.0, True, float)
    assert validate_value("geometry.wall_thickness_mm", 3) == 3.0
    assert validate_value("modes.harmonics", [0, 1, 2]) == (0, 1, 2)
    with pytest.raises(InputError, match="allowed here"):
        key_spec("geometry.wall_thicknes_mm")
    with pytest.raises(InputError) as err:
        validate_value("rom.bc", "fixed-fixed")
    assert err.value.parameter == "rom.bc" and "cannot be actuated" in err.value.message
    # a direct construction is checked by the same declarations
    bad = dataclasses.replace(load_config().geometry, cells=2.5)
    with pytest.raises(InputError, match="geometry.cells"):
        bad.validate("geometry")


def test_duration_bound_keeps_the_lines_resolved():
    """Oracle: sampling -- the longest allowed run still has 20 samples per period of the
    top measured line (300.088 Hz) within the grid's sample cap."""
    from cavityrom.control.disturbance import MEASURED_LINES_HZ
    from cavityrom.control.simulation import SAMPLES_PER_PERIOD, max_duration_s, time_grid

    hi = key_spec("control.duration_s").bound.hi
    top = float(MEASURED_LINES_HZ.max())
    assert hi <= max_duration_s(top)
    t = time_grid(hi, top)
    assert (t[1] - t[0]) * top <= 1 / SAMPLES_PER_PERIOD
    t = time_grid(1e6, top)  # what 1e6 s would have given: steps far beyond the line's period
    assert (t[1] - t[0]) * top > 100


def test_limits_do_not_change_the_digest():
    assert load_config(overrides=["limits.memory_gb=64"]).digest() == load_config().digest()


def test_config_files_are_decoded_strictly(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes("# Wandstärke\n[geometry]\ncells = 3\n".encode("latin-1"))
    with pytest.raises(InputError, match="latin1.toml is not UTF-8") as err:
        load_config(f)
    assert err.value.parameter == "--config"
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * 1_100_000 + "\n")
    with pytest.raises(InputError, match="larger than any such file"):
        load_config(big)
    with pytest.raises(InputError, match="is not a file"):
        load_config(tmp_path)
    huge = tmp_path / "huge.toml"
    huge.write_text("[geometry]\ncells = " + "9" * 5000 + "\n")
    with pytest.raises(InputError, match="huge.toml"):
        load_config(huge)


def test_messages_show_numbers_as_the_user_writes_them():
    import numpy as np

    err = InputError("control.observer_poles", f"pole {np.float64(-0.0418)!r} and {np.int64(3)!r}")
    assert str(err) == "control.observer_poles: pole -0.0418 and 3"


# ---------------------------------------------------------------- one declaration (issue 20)
import json  # noqa: E402

import jsonschema  # noqa: E402

from cavityrom.cli import main  # noqa: E402
from cavityrom.config import effective_config  # noqa: E402
from cavityrom.config_schema import config_toml, json_schema  # noqa: E402

SCHEMA = json_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def _node(key):
    node = SCHEMA
    for part in key.split("."):
        node = node["properties"][part]
    return node


def _scalar_node(node):
    while node["type"] == "array":
        node = node["items"] if isinstance(node["items"], dict) else node["prefixItems"][0]
    return node


def test_schema_is_draft_2020_12_and_accepts_the_defaults():
    """Oracle: the jsonschema package's own check of the schema, and of the default config."""
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    json.dumps(SCHEMA, allow_nan=False)  # strict JSON
    VALIDATOR.validate(DEFAULTS)
    VALIDATOR.validate(tomllib.loads(resources.files("cavityrom").joinpath("default.toml")
                                     .read_text(encoding="utf-8")))
    VALIDATOR.validate({"geometry": {"cells": 3}})  # a partial file: nothing is required
    assert not VALIDATOR.is_valid({"geometry": {"cell": 3}})  # a typo: unknown key


def test_schema_states_every_declared_key_with_its_bounds():
    """Oracle: the declaration (key_specs) -- every key, its bounds, choices, default, unit."""
    for s in SPECS:
        node = _node(s.key)
        assert node["default"] == _default(s.key), s.key
        assert s.bound.doc in node["description"] and s.bound.unit in node["description"]
        scalar, b = _scalar_node(node), s.bound
        lo = "exclusiveMinimum" if b.lo_open else "minimum"
        hi = "exclusiveMaximum" if b.hi_open else "maximum"
        assert scalar.get(lo) == b.lo and scalar.get(hi) == b.hi, s.key
        assert scalar.get("enum") == (list(b.choices) if b.choices else None), s.key
        assert scalar["type"] == {int: "integer", float: "number", bool: "boolean",
                                  str: "string"}[_scalar_type(s.type)]
        if b.items:
            assert (node["minItems"], node["maxItems"]) == b.items, s.key
    assert _node("control.gamma") == {"type": "number", "minimum": 0.0, "maximum": 1e9,
                                      "description": "Lyapunov velocity-feedback gain; 0 = "
                                                     "automatic [N s/m]", "default": 0.0}


@pytest.mark.parametrize("key", NUMBER_KEYS)
def test_schema_and_loader_refuse_the_same_bound(key, tmp_path):
    """Oracle: one declaration gives both -- a TOML file with a value just outside the bound the
    schema states is refused by the schema and by load_config (naming the key); a closed end
    itself is accepted by the schema and by the key's check."""
    scalar = _scalar_node(_node(key))
    tp = _scalar_type(key_spec(key).type)
    section, leaf = key.rsplit(".", 1)
    f = tmp_path / "c.toml"
    for side, step in (("Minimum", -1), ("Maximum", +1)):
        exclusive = f"exclusive{side}" in scalar
        end = scalar[f"exclusive{side}" if exclusive else side.lower()]
        outside = end if exclusive else end + step * (1 if tp is int else max(abs(end) * 1e-6, 1e-9))
        f.write_text(f"[{section}]\n{leaf} = {_toml(_with_first(_default(key), tp(outside), key))}\n")
        assert not VALIDATOR.is_valid(tomllib.loads(f.read_text())), (key, outside)
        with pytest.raises(InputError) as err:
            load_config(f)
        assert err.value.parameter == key
        if not exclusive:
            value = _with_first(_default(key), tp(end), key)
            f.write_text(f"[{section}]\n{leaf} = {_toml(value)}\n")
            assert VALIDATOR.is_valid(tomllib.loads(f.read_text())), (key, end)
            validate_value(key, value)


def test_show_reports_where_each_value_came_from(tmp_path, capsys):
    """Oracle: the layers given -- a --set key is from --set (also over the file), a file key
    from the file, every other key default; the printed TOML reads back to the same config."""
    f = tmp_path / "c.toml"
    f.write_text("[geometry]\ncells = 3\n[mesh]\nsize_mm = 4.0\n")
    args = ["config", "--show", "--config", str(f), "--set", "mesh.size_mm=5",
            "--set", "rom.bc=fixed-free"]
    assert main([*args, "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    sources = shown["sources"]
    assert sources.pop("geometry.cells") == "file"
    assert sources.pop("mesh.size_mm") == "--set" and sources.pop("rom.bc") == "--set"
    assert set(sources.values()) == {"default"} and len(sources) == len(SPECS) - 3
    assert shown["config"]["mesh"]["size_mm"] == 5.0 and shown["config"]["geometry"]["cells"] == 3
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "cells = 3  # file" in text and "size_mm = 5.0  # --set" in text
    assert "wall_thickness_mm = 2.8  # default" in text
    assert tomllib.loads(text) == load_config(f, ["mesh.size_mm=5", "rom.bc=fixed-free"]).to_dict()


def test_schema_command_prints_the_schema(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["config", "--schema"]) == 0
    assert json.loads(capsys.readouterr().out) == SCHEMA
    assert main(["config", "--schema", "--json"]) == 2  # an option without effect is refused
    assert "--json" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # the command writes no file


def test_config_toml_round_trips_every_default():
    cfg, sources = effective_config()
    assert tomllib.loads(config_toml(cfg)) == cfg.to_dict()
    assert set(sources) == {s.key for s in SPECS}


@pytest.mark.parametrize("check, key, parameter", [
    ("cavityrom.control.lyapunov:check_gamma", "control.gamma", "--gamma"),
    ("cavityrom.fem.springs:check_spring", "supports.end_spring_n_per_m", "k_end"),
    ("cavityrom.fem.supports:check_count", "modes.count", "--count"),
])
def test_library_checks_are_the_keys_rules(check, key, parameter):
    """Oracle: the declaration -- a library check refuses just beyond the key's declared upper
    bound and accepts the bound itself, naming the parameter it is given, not the key."""
    import importlib

    module, name = check.split(":")
    fn = getattr(importlib.import_module(module), name)
    b = key_spec(key).bound
    assert fn(b.hi, parameter) == b.hi
    with pytest.raises(InputError) as err:
        fn(type(b.hi)(b.hi * 1.5), parameter)
    assert err.value.parameter == parameter and f"{b.hi:g}]" in err.value.message


def test_explicit_values_refuse_the_automatic_zero():
    """Oracle: the declaration -- control.gamma = 0 means automatic in the config; an explicit
    gain (check_gamma, --gamma) and the rom command's --fmax / --modes, aliases of rom.fmax_hz /
    rom.modes, must be > 0 and within the key's declared bound, the refusal naming the option."""
    from cavityrom.control.lyapunov import check_gamma
    from cavityrom.graph import apply_options
    from cavityrom.registry import STAGES

    assert load_config(overrides=["control.gamma=0"]).control.gamma == 0.0
    with pytest.raises(InputError, match=r"^--gamma: must be a number in \(0, 1e\+09\] N s/m"):
        check_gamma(0, "--gamma")
    rom = next(st for st in STAGES if st.name == "rom")
    hi = key_spec("rom.modes").bound.hi
    for option, value in (("fmax", 0.0), ("modes", 0), ("modes", hi + 1), ("fmax", 1e5 * 1.01),
                          ("bc", "fixed-fixed")):
        with pytest.raises(InputError) as err:
            apply_options(rom, load_config(), {option: value})
        assert err.value.parameter == "--" + option
    config, _ = apply_options(rom, load_config(), {"modes": hi})
    assert (config.rom.modes, config.rom.fmax_hz) == (hi, 0.0)
    config, _ = apply_options(rom, load_config(), {"fmax": 1e5})
    assert config.rom.fmax_hz == 1e5
