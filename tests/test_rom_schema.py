"""The declared schema of a ROM (rom/model.py ROM_FIELDS): every field checked by one table.

Oracle: the declaration table itself (each bound is refused just outside and accepted at its
closed end, in a rom.json and in a ModalROM built in memory) and the limits of the hand-written
checks it replaced (issue 11's values, pinned below).
"""

from __future__ import annotations

import json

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
                          "detuning_feedthrough_hz_per_n": 1e12}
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
