"""The stage protocol: every config key is read by a stage, and a change of it recomputes exactly
the stages that declared it and their downstream stages (no stale result can be served).

Oracles: the registry's declared reads and upstream (the data flow of docs/design.md), and, end to end on
a small cavity, the scaling of the reported mass with the density and the values shown in the
report. The small run of ``test_pipeline.py`` exercises every stage's ``compute`` with a
:class:`~cavityrom.stage.ConfigPart`, which raises on any key the stage did not declare.
"""

from __future__ import annotations

import json
import re
import shutil
import tomllib
from importlib import resources

import pytest
from conftest import SMALL_RUN_OVERRIDES as SMALL  # noqa: E402

from cavityrom import load_config
from cavityrom.config import config_from_dict
from cavityrom.pipeline import digests, run_pipeline
from cavityrom.registry import STAGES, downstream_of
from cavityrom.stage import ConfigPart, UndeclaredRead, source_digest

#: another valid value for keys whose type alone does not give one
ALTERNATIVES = {
    "rom.bc": "fixed-free", "rom.normalisation": "sensor", "rom.keep": "all",
    "control.observer": "kalman", "rf.end_closure": "magnetic", "modes.harmonics": [0], "modes.supports": ["free-free", "mid-fixed"],
    "geometry.beam_pipe_length_mm": [121.0, 120.0], "control.observer_poles": [[-100.0, 1000.0], [-200.0, 2000.0], [-300.0, 3000.0]],
    "geometry.end_mass_kg": [0.5, 0.0], "rf.modes": 12,
    # the loop delay is a whole number of samples
    "llrf.operation": "pulsed", "llrf.sample_time_us": 0.5, "llrf.loop_delay_us": 2.0,
    "llrf.microphonic_lines_hz": [20.0, 40.0], "llrf.microphonic_forces_n": [1.0, 0.5],
}


#: keys that can only change together (the beam pipe joins the end cells at their iris)
_PIPE = {"geometry.beam_pipe_radius_mm": 39.39, "geometry.end_cell_left.Ri": 39.39,
         "geometry.end_cell_right.Ri": 39.39}
#: ... and the half-cells meet at one equator radius
_EQUATOR = {f"geometry.{c}.Req": 104.0 for c in ("mid_cell", "end_cell_left", "end_cell_right")}
#: ... and a microphonic force amplitude goes with each line
_LINES = {k: ALTERNATIVES[k] for k in ("llrf.microphonic_lines_hz", "llrf.microphonic_forces_n")}
COMPANIONS = {key: group for group in (_PIPE, _EQUATOR, _LINES) for key in group}


def _leaves(data: dict, prefix: str = ""):
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _leaves(value, name + ".")
        else:
            yield name, value


#: sections that change no result: the resource budget is checked before the work, read by no stage
NOT_RESULTS = ("limits.",)

DEFAULTS = {k: v for k, v in _leaves(tomllib.loads(
    resources.files("cavityrom").joinpath("default.toml").read_text(encoding="utf-8")))
    if not k.startswith(NOT_RESULTS)}


def _changed(key: str, value):
    if key in ALTERNATIVES:
        return ALTERNATIVES[key]
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 1.01 if value else 1.0
    raise AssertionError(f"no alternative value for {key} = {value!r}")


def _nested(items: dict) -> dict:
    out: dict = {}
    for key, value in items.items():
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def _declares(stage, key: str) -> bool:
    return any(key == r or key.startswith(r + ".") for r in stage.reads)


@pytest.mark.parametrize("key", sorted(DEFAULTS))
def test_every_key_recomputes_exactly_its_readers_and_their_downstream(key):
    base = load_config()
    changed = config_from_dict(_nested(COMPANIONS.get(key, {key: _changed(key, DEFAULTS[key])})))
    for st in STAGES:  # the changed value is valid for every stage's own checks too
        if st.check is not None:
            st.check(changed, {})
    readers = {st.name for st in STAGES if _declares(st, key)}
    assert readers, f"no stage declares {key}: a dead key, or one read without being hashed"
    before, after = digests(base, STAGES), digests(changed, STAGES)
    assert {n for n in before if before[n] != after[n]} == downstream_of(readers)
    for st in STAGES:  # what each stage receives changes exactly when it declared the key
        assert (st.part(base).to_dict() != st.part(changed).to_dict()) == (st.name in readers)


def test_the_budget_changes_no_stage():
    """[limits] bounds the work; no stage reads it, so raising it recomputes nothing."""
    base, raised = load_config(), load_config(overrides=["limits.memory_gb=64"])
    assert digests(base, STAGES) == digests(raised, STAGES)


def test_a_part_refuses_undeclared_keys_and_the_code_is_in_the_hash():
    part = ConfigPart(load_config(), ("rom.bc",))
    assert part.rom.bc == "mid-fixed"
    with pytest.raises(UndeclaredRead):
        part.rom.modes
    with pytest.raises(UndeclaredRead):
        part.material
    assert re.fullmatch(r"[0-9a-f]{16}", source_digest())


@pytest.fixture(scope="module")
def small_base(small_run):
    return small_run[1]


def _rerun(small_base, tmp_path, *sets):
    out = tmp_path / "out"
    shutil.copytree(small_base, out)
    res = run_pipeline(load_config(overrides=[*SMALL, *sets]), out)
    return out, {r.name for r in res.records if not r.reused}, (out / "report.md").read_text()


def test_density_reaches_every_mass_in_the_report(small_base, tmp_path):
    """Oracle: mass is proportional to density -- 9000 kg/m^3 scales every reported mass of the
    8570 kg/m^3 run by 9000/8570 (geometry, Table 2 assumptions, each ROM's cavity mass)."""
    base_mass = json.loads((small_base / "geometry" / "geometry.json").read_text())["mass_kg"]
    out, computed, report = _rerun(small_base, tmp_path, "material.density_kg_m3=9000")
    assert computed == {st.name for st in STAGES}
    want = base_mass * 9000 / 8570
    assert f"mass at 9000 kg/m^3: mesh {want:.5f} kg" in report
    assert f"**Mass (kg)**: {round(want, 3)}" in report
    assert report.count(f"cavity mass {want:.4f} kg") == 3  # free-free, fixed-free, mid-fixed ROMs
    assert "rho = 9000 kg/m^3" in report and "density_kg_m3 = 9000" in report
    assert f"{base_mass:.4f}" not in report


def test_gain_recomputes_control_alone_and_shows_in_the_report(small_base, tmp_path):
    out, computed, report = _rerun(small_base, tmp_path, "control.gamma=20000")
    assert computed == {"control", "llrf"}   # llrf runs the mechanical controller
    assert json.loads((out / "control" / "design.json").read_text())["gamma_n_s_per_m"] == 20000
    assert "gamma = 20000 N s/m (config)" in report


def test_spillover_bound_rebuilds_the_full_model(small_base, tmp_path):
    """Oracle: the full ROM holds exactly the longitudinal modes below the bound."""
    out, computed, report = _rerun(small_base, tmp_path, "control.spillover_fmax_hz=3000")
    assert computed == {"rom", "control", "llrf"}
    full = json.loads((out / "rom" / "full_rom_mid-fixed.json").read_text())
    assert max(full["frequencies_hz"]) <= 3000 < 5000
    assert json.loads((out / "control" / "design.json").read_text())["spillover"][
        "full_model_modes"] == len(full["frequencies_hz"])
    assert f"Full model: {len(full['frequencies_hz'])} modes up to" in report


def test_damping_reaches_rom_control_and_assumptions(small_base, tmp_path):
    out, computed, report = _rerun(small_base, tmp_path, "rom.damping_ratio=0.02")
    assert computed == {"rom", "control", "llrf"}
    rom = json.loads((out / "rom" / "mid-fixed" / "rom.json").read_text())
    assert set(rom["damping_ratio"]) == {0.02}
    assert "modal damping zeta = 0.02 (mechanical Q = 25)" in report
