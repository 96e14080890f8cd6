"""``cavityrom geometry``: the files it writes, and exit code 2 with nothing written on bad input."""

import json

import pytest

from cavityrom import cli


@pytest.fixture
def main():
    """cli.main (the geometry command is built from the geometry stage of the registry)."""
    return cli.main


def test_geometry_command_writes_its_files(tmp_path, main, capsys):
    """Oracle: active length of a one-cell cavity = 55.716 + 56.815 mm; mass in geometry.json
    equals the thin-wall contour mass within 1 %; the .msh reloads with its names."""
    out = tmp_path / "geo"
    code = main(["geometry", "--out", str(out), "--set", "geometry.cells=1",
                 "--set", "mesh.size_mm=2.0"])
    assert code == 0
    for name in ("geometry.json", "mesh.msh", "mesh.vtu", "profile.png", "summary.md"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0
    data = json.loads((out / "geometry.json").read_text())
    for key in ("active_length_mm", "total_length_mm", "mass_kg", "wall_angle_deg", "nodes", "elements"):
        assert key in data
    assert data["active_length_mm"] == pytest.approx(55.716 + 56.815, abs=1e-9)
    assert data["wall_angle_deg"]["end_left"] == pytest.approx(16.0, abs=0.1)
    assert data["mass_kg"] == pytest.approx(data["contour_mass_kg"], rel=1e-2)
    from cavityrom.geometry import CavityGeometry, CavityMesh

    mesh = CavityMesh.load(out / "mesh.msh")
    assert mesh.n_nodes == data["nodes"] and mesh.n_elements == data["elements"]
    assert CavityGeometry.load(out / "geometry.json").active_length_mm == data["active_length_mm"]
    assert "meshing" in capsys.readouterr().err  # progress messages
    assert (out / "profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "settings, parameter",
    [
        (["geometry.wall_thickness_mm=0"], "geometry.wall_thickness_mm"),
        (["geometry.wall_thickness_mm=-2.8"], "geometry.wall_thickness_mm"),
        (["geometry.mid_cell.L=-57.7"], "geometry.mid_cell.L"),
        (["geometry.end_cell_left.A=0"], "geometry.end_cell_left.A"),
        (["geometry.beam_pipe_length_mm=[-1.0, 120.0]"], "geometry.beam_pipe_length_mm"),
        (["geometry.mid_cell.Req=35.0"], "geometry.mid_cell.Req"),
        (["geometry.mid_cell.A=50.0", "geometry.mid_cell.a=20.0"], "geometry.mid_cell.a"),
        (["geometry.wall_thickness_mm=8.0"], "geometry.wall_thickness_mm"),
        (["geometry.cells=-1"], "geometry.cells"),
        (["geometry.cells=2.5"], "geometry.cells"),
        (["geometry.cells=nine"], "geometry.cells"),
        (["geometry.wall_thicknes_mm=3.0"], "geometry.wall_thicknes_mm"),
        (["geometry.mid_cell.Rq=3.0"], "geometry.mid_cell.Rq"),
        (["mesh.size_mm=0"], "mesh.size_mm"),
        (["mesh.size_mm=0.0001"], "mesh.size_mm"),
        (["geometry.stiffening_rings.enabled=true", "geometry.stiffening_rings.outer_radius_mm=30.0"],
         "geometry.stiffening_rings.outer_radius_mm"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, main, capsys, settings, parameter):
    """Oracle: issue 2 -- exit code 2, one line naming the parameter, nothing under --out."""
    out = tmp_path / "geo"
    argv = ["geometry", "--out", str(out)]  # not quiet: the error must still be the only line
    for s in settings:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"cavityrom geometry: error: {parameter}:")
    assert not out.exists()


def test_unknown_key_in_config_file(tmp_path, main, capsys):
    """Oracle: a typo in a TOML file is refused, naming the key; nothing written."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry.mid_cell]\nReq = 103.353\nLL = 5.0\n")
    out = tmp_path / "geo"
    assert main(["geometry", "--config", str(cfg), "--out", str(out)]) == 2
    assert "geometry.mid_cell.LL" in capsys.readouterr().err
    assert not out.exists()
