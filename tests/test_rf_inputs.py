"""Bad input to the rf stage: an InputError naming the key, raised before any file is written."""


import pytest

from cavityrom.cli import stage_options
from cavityrom.config import load_config
from cavityrom.errors import InputError
from cavityrom.geometry import build_geometry
from cavityrom.graph import run_command
from cavityrom.rf import mesh_vacuum, pillbox_contour, solve_tm0


def _args(**kw):
    return {**stage_options("rf", []), **kw}


def test_unknown_end_closure_names_the_key():
    with pytest.raises(InputError) as exc:
        load_config(overrides=["rf.end_closure=perfect"])
    assert exc.value.parameter == "rf.end_closure"
    mesh = mesh_vacuum(pillbox_contour(100.0, 50.0), 20.0, 20.0)
    with pytest.raises(InputError) as exc:
        solve_tm0(mesh, 1, end_closure="open")
    assert exc.value.parameter == "rf.end_closure"


@pytest.mark.parametrize("override, key", [
    ("rf.mesh_size_mm=0", "rf.mesh_size_mm"),
    ("rf.wall_mesh_size_mm=-1", "rf.wall_mesh_size_mm"),
    ("rf.modes=-2", "rf.modes"),
    ("rf.target_frequency_hz=0", "rf.target_frequency_hz"),
    ("rf.loaded_q=0", "rf.loaded_q"),
    ("rf.colour=1", "rf.colour"),
])
def test_bad_rf_values(override, key):
    with pytest.raises(InputError) as exc:
        load_config(overrides=[override])
    assert exc.value.parameter == key


def test_too_few_modes_and_plain_tube(tmp_path):
    cfg = load_config(overrides=["rf.modes=3"])
    with pytest.raises(InputError) as exc:
        run_command("rf", cfg, _args(), tmp_path / "out")
    assert exc.value.parameter == "rf.modes"
    cfg = load_config(overrides=["geometry.cells=0"])
    with pytest.raises(InputError) as exc:
        run_command("rf", cfg, _args(), tmp_path / "out")
    assert exc.value.parameter == "geometry.cells"
    assert not (tmp_path / "out").exists()


def test_contour_without_trapped_tm010_mode(tmp_path):
    """A 6 mm long, 3 mm deep groove in the 39 mm pipe: its lowest TM0 mode lies above the
    TM01 cut-off of the pipe (2.942 GHz) with a magnetic closure, i.e. nothing is trapped."""
    over = ["geometry.cells=1", "geometry.wall_thickness_mm=0.5"]
    for side in ("end_cell_left", "end_cell_right"):
        over += [f"geometry.{side}.{k}={v}" for k, v in
                 dict(A=1.0, B=1.0, a=1.0, b=1.0, L=3.0, Req=42.0).items()]
    cfg = load_config(overrides=over)
    with pytest.raises(InputError) as exc:
        run_command("rf", cfg, _args(), tmp_path / "out")
    assert exc.value.parameter == "geometry.beam_pipe_radius_mm"
    assert "cut-off" in exc.value.message
    assert not (tmp_path / "out").exists()


def test_mesh_too_fine_is_refused():
    cfg = load_config()
    geom = build_geometry(cfg.geometry)
    with pytest.raises(InputError) as exc:
        mesh_vacuum(geom.segments_mm, 0.05, 0.05)
    assert exc.value.parameter == "rf.mesh_size_mm"
    with pytest.raises(InputError) as exc:   # the wall must not be coarser than the vacuum
        load_config(overrides=["rf.wall_mesh_size_mm=5.0"])
    assert exc.value.parameter == "rf.wall_mesh_size_mm"
