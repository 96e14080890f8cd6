"""The ``cavityrom table2`` command end to end, on coarse meshes."""

from __future__ import annotations

import csv
import math

import pytest

from cavityrom.cli import main
from cavityrom.compare import PAPER_TABLE2_HZ, Table2Comparison

COARSE = "mesh.size_mm=3.0"


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("t2")
    assert main(["modes", "--set", COARSE, "--no-figures", "--out", str(base / "modes"),
                 "--quiet"]) == 0
    assert main(["table2", "--set", COARSE, "--no-sensitivity", "--out", str(base / "table2"),
                 "--quiet"]) == 0
    return base


def test_table2_numbers_equal_modes_command(runs):
    """Oracle: cross-check of two commands. Every computed_hz of table2.csv is a frequency of
    `cavityrom modes` for the same config, support and harmonic (to the 9 digits modes.csv prints), and
    rigid entries are the rigid modes; the 24 paper entries are all there, one-to-one."""
    modes = _read_csv(runs / "modes" / "modes.csv")
    rows = _read_csv(runs / "table2" / "table2.csv")
    assert list(rows[0]) == ["support", "paper_mode", "paper_hz", "computed_hz", "family",
                             "harmonic", "relative_difference"]
    assert len(rows) == 24
    assert [float(r["paper_hz"]) for r in rows] == [f for v in PAPER_TABLE2_HZ.values() for f in v]
    for r in rows:
        same = [m for m in modes if m["bc"] == r["support"] and m["harmonic"] == r["harmonic"]]
        f = float(r["computed_hz"])
        if r["family"] == "rigid":
            assert f == 0.0 and float(r["paper_hz"]) == 0.0
            assert any(m["family"] == "rigid" for m in same)
            continue
        hit = [m for m in same if math.isclose(float(m["frequency_hz"]), f, rel_tol=1e-8)]
        assert hit, r
        assert hit[0]["family"] == r["family"]
        assert float(r["relative_difference"]) == pytest.approx(f / float(r["paper_hz"]) - 1, rel=1e-12)
    # one-to-one: an n = 1 mode may serve at most its two 3-D copies, an n = 0 mode once
    cmp = Table2Comparison.load(runs / "table2")
    for bc in PAPER_TABLE2_HZ:
        keys = [(r.harmonic, r.index, r.copy) for r in cmp.rows_of(bc) if r.family != "rigid"]
        assert len(keys) == len(set(keys))


def test_listing_is_the_3d_view_of_modes(runs):
    """Oracle: 3-D multiplicity. The listing up to fmax holds each elastic n = 0 mode of
    modes.csv below fmax once and each n = 1 mode twice; free-free has 6 rigid entries."""
    modes = _read_csv(runs / "modes" / "modes.csv")
    listing = _read_csv(runs / "table2" / "listing.csv")
    cmp = Table2Comparison.load(runs / "table2")
    for bc in PAPER_TABLE2_HZ:
        want = sorted(
            float(m["frequency_hz"]) for m in modes if m["bc"] == bc and m["family"] != "rigid"
            and float(m["frequency_hz"]) <= cmp.fmax_hz for _ in range(1 if m["harmonic"] == "0" else 2)
        )
        got = sorted(float(e["frequency_hz"]) for e in listing if e["support"] == bc and e["family"] != "rigid")
        assert got == pytest.approx(want, rel=1e-8)
    assert sum(e["support"] == "free-free" and e["family"] == "rigid" for e in listing) == 6


def test_outputs_present_and_state_assumptions(runs):
    """Oracle: the issue's list of files; the report must name the model's assumptions (bare
    cavity, no helium vessel, no tuner, the material constants and the pipe lengths)."""
    out = runs / "table2"
    for name in ("table2.csv", "table2.md", "table2.json", "listing.csv", "lines.csv",
                 "table2.png", "lines.png", "summary.md"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "table2.md").read_text()
    for phrase in ("bare 9-cell cavity", "no helium vessel", "no tuner", "104.9", "0.397", "8570",
                   "[120.0, 120.0]", "Verdict"):
        assert phrase in md, phrase
    assert (out / "table2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_with_sensitivity_on_a_tube(tmp_path):
    """Oracle: f ∝ sqrt(E/ρ) — the command's sensitivity table must show +0.500 and −0.500
    for every mode (plain tube, cells = 0, coarse mesh, free-free only: Table 2 keeps its column
    of the one support computed)."""
    out = tmp_path / "tube"
    assert main(["table2", "--set", "geometry.cells=0", "--set", "mesh.size_mm=3.0",
                 "--set", "geometry.beam_pipe_length_mm=[150.0, 150.0]",
                 "--set", 'modes.supports=["free-free"]',
                 "--sensitivity-size-mm", "3.0", "--out", str(out), "--quiet"]) == 0
    rows = _read_csv(out / "sensitivity.csv")
    assert {r["parameter"] for r in rows} == {"wall_thickness", "youngs_modulus", "density",
                                              "beam_pipe_length"}
    for r in rows:
        if r["parameter"] in ("youngs_modulus", "density"):
            want = 0.5 if r["parameter"] == "youngs_modulus" else -0.5
            assert float(r["sensitivity"]) == pytest.approx(want, abs=1e-6)
    assert "Sensitivity" in (out / "table2.md").read_text()
    assert {r["support"] for r in _read_csv(out / "table2.csv")} == {"free-free"}


def test_reuse_modes_folder(runs, tmp_path):
    """Oracle: the table2 run that solved itself. Reading the `cavityrom modes` folder instead
    (--modes) gives the same table2.csv to 1e-8; a folder of another mesh is refused (exit 2)."""
    out = tmp_path / "reuse"
    assert main(["table2", "--set", COARSE, "--modes", str(runs / "modes"), "--no-sensitivity",
                 "--out", str(out), "--quiet"]) == 0
    a, b = _read_csv(runs / "table2" / "table2.csv"), _read_csv(out / "table2.csv")
    assert [r["family"] for r in a] == [r["family"] for r in b]
    assert [float(r["computed_hz"]) for r in b] == pytest.approx([float(r["computed_hz"]) for r in a], rel=1e-8)
    assert main(["table2", "--set", "mesh.size_mm=2.5", "--modes", str(runs / "modes"),
                 "--out", str(tmp_path / "other"), "--quiet"]) == 2
    assert not (tmp_path / "other").exists()


@pytest.mark.parametrize("argv, parameter", [
    (["--fmax-hz", "100"], "--fmax-hz"),
    (["--sensitivity-step", "0.5"], "--sensitivity-step"),
    (["--sensitivity-size-mm", "-1"], "--sensitivity-size-mm"),
    (["--set", "mesh.size_mm=0"], "mesh.size_mm"),
])
def test_bad_input_exit_2_and_nothing_written(tmp_path, capsys, argv, parameter):
    """Oracle: the CLI contract — exit code 2, one line naming the parameter, no output folder."""
    out = tmp_path / "bad"
    assert main(["table2", *argv, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and parameter in err[0]
    assert not out.exists()
