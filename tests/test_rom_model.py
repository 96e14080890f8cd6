"""ModalROM artifact: state space, rom.json / rom.mat round trips, validation of loaded files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io

from cavityrom.errors import InputError
from cavityrom.rom import ModalROM


@pytest.fixture
def rom():
    return ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[143.16, 424.5, 685.1],
                    modal_mass_kg=[1.0, 1.0, 1.0], damping_ratio=[0.01, 0.01, 0.02],
                    b=[0.42, 0.377, 0.35], c=[0.21, 0.188, 0.17], feedthrough_m_per_n=1.3e-9,
                    source={"kind": "hand-made"}, mode_info=[{"n": 1}, {"n": 2}, {"n": 3}])


def test_round_trip_gives_identical_statespace(rom, tmp_path):
    """Oracle: exact equality -- save -> load -> to_statespace reproduces A, B, C, D bit for bit."""
    rom.save(tmp_path / "rom.json")
    back = ModalROM.load(tmp_path / "rom.json")
    s1, s2 = rom.to_statespace(), back.to_statespace()
    for name in "ABCD":
        assert np.array_equal(getattr(s1, name), getattr(s2, name)), name
    assert back.mode_info == rom.mode_info and back.source == rom.source


def test_mat_file_holds_the_same_matrices(rom, tmp_path):
    """Oracle: scipy.io.loadmat of rom.mat returns the state matrices and modal matrices written."""
    rom.save_mat(tmp_path / "rom.mat")
    data = scipy.io.loadmat(tmp_path / "rom.mat")
    A, B, C, D = rom.state_matrices()
    M, Dm, K = rom.matrices()
    for key, ref in (("A", A), ("B", B), ("C", C), ("Dss", D), ("M", M), ("K", K), ("D", Dm)):
        assert np.array_equal(data[key], ref), key
    assert data["b"].shape == (3, 1) and data["c"].shape == (1, 3)
    assert str(data["bc"][0]) == "mid-fixed"


def test_frequency_response_matches_statespace(rom):
    """Oracle: independent evaluation C (sI - A)^-1 B + D of the state space (eqs. 33, 35-38)."""
    f = np.array([1.0, 100.0, 143.0, 300.0, 700.0, 2000.0])
    A, B, C, D = rom.state_matrices()
    ref = np.array([(C @ np.linalg.solve(2j * np.pi * x * np.eye(A.shape[0]) - A, B) + D)[0, 0]
                    for x in f])
    np.testing.assert_allclose(rom.frequency_response(f), ref, rtol=1e-10)


def test_dc_gain_is_static_modal_sum(rom):
    """Oracle: at s = 0, y/u = sum c_i b_i / k_i + d (eq. 33 with s = 0)."""
    dc = np.sum(rom.c * rom.b / rom.modal_stiffness_n_per_m) + rom.feedthrough_m_per_n
    assert rom.frequency_response([0.0])[0].real == pytest.approx(dc, rel=1e-12)


def test_truncated_file_is_a_clear_error(rom, tmp_path):
    """Oracle: a half-written rom.json raises InputError naming the file and 'truncated'."""
    text = json.dumps(rom.to_dict() | {"frequencies_hz": list(rom.frequencies_hz),
                                       "modal_mass_kg": list(rom.modal_mass_kg),
                                       "modal_stiffness_n_per_m": list(rom.modal_stiffness_n_per_m),
                                       "damping_ratio": list(rom.damping_ratio),
                                       "b": list(rom.b), "c": list(rom.c)})
    (tmp_path / "rom.json").write_text(text[: len(text) // 2])
    with pytest.raises(InputError, match="truncated"):
        ModalROM.load(tmp_path / "rom.json")


@pytest.mark.parametrize("change, field", [
    ({"schema": "cavityrom.rom/9"}, "schema"),
    ({"schema": "something-else"}, "schema"),
    ({"modal_mass_kg": [1.0, -1.0, 1.0]}, "modal_mass_kg"),
    ({"b": [0.1, float("nan"), 0.2]}, "b"),
    ({"c": [0.1, 0.2]}, "c"),
    ({"frequencies_hz": [1.0, "x", 3.0]}, "frequencies_hz"),
    ({"frequencies_hz": [0.0, 2.0, 3.0]}, "frequencies_hz"),
    ({"damping_ratio": [0.01, 1.5, 0.01]}, "damping_ratio"),
    ({"bc": "fixed-fixed"}, "bc"),
    ({"modal_stiffness_n_per_m": [1.0, 2.0, 3.0]}, "modal_stiffness_n_per_m"),
    ({"modal_stiffness_n_per_m": [-1.0, 2.0, 3.0]}, "modal_stiffness_n_per_m"),
    ({"feedthrough_m_per_n": "big"}, "feedthrough_m_per_n"),
    ({"mode_info": [{}]}, "mode_info"),
])
def test_corrupted_fields_name_the_field(rom, tmp_path, change, field):
    """Oracle: each corrupted field gives an InputError whose parameter names that field."""
    data = json.loads(json.dumps(rom.to_dict(), default=lambda a: a.tolist()))
    data.update(change)
    (tmp_path / "rom.json").write_text(json.dumps(data))
    with pytest.raises(InputError) as err:
        ModalROM.load(tmp_path / "rom.json")
    assert field in err.value.parameter
