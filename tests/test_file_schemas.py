"""The declared schemas of the ROM file (rom/model.py ROM_FIELDS) and of a modes.json row
(fem/result.py MODE_FIELDS): every field checked by one table and one generic checker.

Oracle: the declaration tables themselves (each bound is refused just outside and accepted at its
closed end, in a rom.json and in a ModalROM built in memory), the limits of the hand-written
checks they replaced (issue 11's values, pinned below) and a modes.json the fem stage wrote.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from cavityrom.config import key_spec
from cavityrom.errors import InputError
from cavityrom.rom.model import REQUIRED, ROM_FIELDS, ROM_LIMITS, ModalROM


@pytest.fixture
def data():
    rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[143.16, 424.5, 685.1],
                   modal_mass_kg=[1.0, 1.0, 1.0], damping_ratio=[0.01, 0.01, 0.02],
                   b=[0.42, 0.377, 0.35], c=[0.21, 0.188, 0.17], feedthrough_m_per_n=1.3e-9,
                   c_detuning_hz_per_unit=[1e9, -2e8, 3e7])
    return json.loads(json.dumps(rom.to_dict(), default=lambda a: a.tolist()))


def test_limits_are_those_of_the_hand_written_checks():
    assert ROM_LIMITS == {"frequencies_hz": 1e6, "modal_mass_kg": 1e12, "b": 1e12, "c": 1e12,
                          "feedthrough_m_per_n": 1e3, "c_detuning_hz_per_unit": 1e16,
                          "detuning_feedthrough_hz_per_n": 1e12,
                          # issue 21 (cavityrom.rom/3): the Lorentz and helium-pressure inputs
                          "b_lorentz": 1e12, "b_pressure": 1e12,
                          "feedthrough_lorentz_m_per_mv_m2": 1e3,
                          "detuning_feedthrough_lorentz_hz_per_mv_m2": 1e12,
                          "feedthrough_pressure_m_per_mbar": 1e3,
                          "detuning_feedthrough_pressure_hz_per_mbar": 1e12}
    assert ROM_FIELDS["damping_ratio"].bound == key_spec("rom.damping_ratio").bound


def _ends(bound):
    """(value just outside, value at the closed end or None) for each declared end."""
    for end, open_, step in ((bound.lo, bound.lo_open, -1), (bound.hi, bound.hi_open, +1)):
        if end is not None:
            yield (end if open_ else end + step * max(abs(end) * 1e-6, 1e-9)), (None if open_ else end)


@pytest.mark.parametrize("name", [n for n in ROM_FIELDS if n != "modal_stiffness_n_per_m"])
def test_each_declared_bound_is_enforced_on_files(name, data, tmp_path):
    """Just outside each end of a field's bound: refused naming the file and the field, with the
    declared range in the message; at a closed end: read (file) and built (memory)."""
    f = ROM_FIELDS[name]
    path = tmp_path / "rom.json"
    for outside, end in _ends(f.bound):
        for value, ok in ((outside, False), (end, True)):
            if value is None:
                continue
            new = dict(data, **{name: [value, *data["frequencies_hz"][1:]] if name == "frequencies_hz"
                                else ([value] * 3 if f.per_mode else value)})
            partner = {"b_lorentz": "b_pressure", "b_pressure": "b_lorentz"}.get(name)
            if partner:   # the two loads come together
                new[partner] = [1.0] * 3
            new.pop("modal_stiffness_n_per_m")
            path.write_text(json.dumps(new))
            if ok:
                rom = ModalROM.load(path)
                assert np.atleast_1d(getattr(rom, name))[0] == value
                continue
            with pytest.raises(InputError) as err:
                ModalROM.load(path)
            assert err.value.parameter == f"{path}: {name}"
            assert f.bound.range_text() in err.value.message
            with pytest.raises(InputError) as err:  # the same table checks a model in memory
                ModalROM(**{k: new[k] for k in ("bc", "normalisation", *ROM_FIELDS)
                            if k in new})
            assert err.value.parameter == f"rom.{name}"


@pytest.mark.parametrize("name", [n for n, f in ROM_FIELDS.items() if f.default == REQUIRED]
                         + ["bc", "normalisation"])
def test_required_fields_are_named_when_missing(name, data):
    del data[name]
    with pytest.raises(InputError, match="missing") as err:
        ModalROM.from_dict(data, where="x/rom.json")
    assert err.value.parameter == f"x/rom.json: {name}"


def test_optional_fields_take_their_declared_defaults(data):
    for name in ("c_detuning_hz_per_unit", "feedthrough_m_per_n", "detuning_feedthrough_hz_per_n",
                 "modal_stiffness_n_per_m"):
        del data[name]
    rom = ModalROM.from_dict(data)
    assert rom.c_detuning_hz_per_unit is None and not rom.has_detuning
    assert rom.feedthrough_m_per_n == ROM_FIELDS["feedthrough_m_per_n"].default == 0.0


@pytest.mark.parametrize("change, message", [
    ({"frequencies_hz": [1.0, True, 3.0]}, "must be a list of numbers (one per mode)"),
    ({"b": [1.0, 2.0]}, "must have 3 entries (one per mode), got 2"),
    ({"feedthrough_m_per_n": "big"}, "must be a number in [-1000, 1000] m/N, got 'big'"),
    ({"c": [1.0, 10 ** 400, 2.0]}, "an integer beyond the float range"),
    ({"bc": "fixed-fixed"}, "a clamped end cannot be actuated"),
    ({"normalisation": "unit"}, "must be one of mass, sensor, got 'unit'"),
])
def test_messages_say_what_is_allowed(change, message, data):
    with pytest.raises(InputError) as err:
        ModalROM.from_dict(data | change, where="x/rom.json")
    assert message in err.value.message
    assert err.value.parameter == f"x/rom.json: {next(iter(change))}"


MODES_DIR = Path(__file__).parent / "data" / "baseline_small"


def _modes_folder(tmp_path, row, change):
    data = json.loads((MODES_DIR / "modes.json").read_text(encoding="utf-8"))
    if change is None:
        data["modes"][row] = "not a row"
    else:
        data["modes"][row].update(change)
    (tmp_path / "modes.json").write_text(json.dumps(data))  # bare NaN as Python's json writes it
    return tmp_path


def test_modes_rows_of_the_fem_stage_pass_their_declaration():
    from cavityrom.fem.result import ModalResult

    result = ModalResult.load(MODES_DIR)
    assert len(result.modes) == 100 and result.modes[0].family == "rigid"


@pytest.mark.parametrize("field, value, message", [
    ("frequency_hz", float("nan"), "must be a finite number >= 0 Hz, got nan"),
    ("frequency_hz", -1.0, "must be a number >= 0 Hz, got -1.0"),
    ("bc", "pinned", "must be one of free-free, fixed-free, mid-fixed, fixed-fixed"),
    ("harmonic", 1.5, "must be an integer"),
    ("index", 0, "must be an integer >= 1, got 0"),
    ("family", "wobble", "must be one of rigid, longitudinal, torsional, bending, shell"),
    ("multiplicity", 3, "must be an integer in [1, 2], got 3"),
    ("energy_share", {"r": 1.0}, "must be an object with the keys r, z, theta"),
    ("residual", "small", "must be a number >= 0, got 'small'"),
    (None, None, "must be a JSON object"),
])
def test_a_bad_modes_row_names_the_folder_row_and_field(field, value, message, tmp_path):
    """Oracle: MODE_FIELDS and the modes.* rules -- refused naming file, row and field."""
    from cavityrom.fem.result import ModalResult

    folder = _modes_folder(tmp_path, 7, None if field is None else {field: value})
    with pytest.raises(InputError) as err:
        ModalResult.load(folder)
    where = f"{folder / 'modes.json'}: modes[7]"
    assert err.value.parameter == (where if field is None else f"{where}.{field}")
    assert message in err.value.message


def test_a_missing_modes_field_is_named(tmp_path):
    from cavityrom.fem.result import ModalResult

    shutil.copy(MODES_DIR / "modes.json", tmp_path / "modes.json")
    data = json.loads((tmp_path / "modes.json").read_text())
    del data["modes"][3]["residual"]
    (tmp_path / "modes.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="missing") as err:
        ModalResult.load(tmp_path)
    assert err.value.parameter.endswith("modes.json: modes[3].residual")
