"""Issue 20 items 9 and 10: the library checks behind the second round of hostile input.

Each check is called directly (the corpus, ``tests/bad_inputs``, runs them through the CLI).
Oracles: the file system itself (a probe where nothing can be written, NAME_MAX, PATH_MAX),
Gmsh's own triangle count for the vacuum-mesh estimate, a good folder that passes beside each
damaged one (so a check refuses the damage, not the folder), and counts made before any point
or value is materialised (a 10^9-point request returns at once, without MemoryError).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from cavityrom.config import load_config
from cavityrom.errors import InputError, SolverError

CORPUS = Path(__file__).resolve().parent / "bad_inputs"


# ---------------------------------------------------------------------------- item 9: --out
def test_out_dir_refuses_where_nothing_can_be_written(tmp_path):
    from cavityrom.outdir import check_out_dir

    for where in ("/proc/cavityrom-test/out", "/sys/cavityrom-test"):
        with pytest.raises(InputError) as exc:
            check_out_dir(where)
        assert exc.value.parameter == "--out" and "cannot write" in exc.value.message
    with pytest.raises(InputError, match="which is a file"):
        check_out_dir(CORPUS / "existing_file.txt" / "sub")
    # a writable place passes, and the probe leaves nothing behind
    assert check_out_dir(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert list(tmp_path.iterdir()) == []


def test_out_dir_refuses_names_beyond_the_file_system_limits(tmp_path):
    from cavityrom.outdir import PATH_MARGIN, check_out_dir

    name_max = os.pathconf(tmp_path, "PC_NAME_MAX")
    path_max = os.pathconf(tmp_path, "PC_PATH_MAX")
    check_out_dir(tmp_path / ("n" * name_max))            # at the limit: allowed
    with pytest.raises(InputError, match=f"at most {name_max} bytes"):
        check_out_dir(tmp_path / ("n" * (name_max + 1)))
    with pytest.raises(InputError, match="PATH_MAX"):
        check_out_dir(tmp_path.joinpath(*["p" * 200] * (path_max // 200)))
    deep = tmp_path.joinpath(*["q" * 50] * ((path_max - PATH_MARGIN - len(str(tmp_path))) // 51))
    check_out_dir(deep)                                    # long but within the margin
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------- item 10: resources
def test_vacuum_mesh_estimate_matches_gmsh_and_bounds_the_mesh():
    from cavityrom.rf.mesh import (
        MAX_VACUUM_ELEMENTS,
        check_vacuum_mesh,
        estimate_vacuum_elements,
        mesh_vacuum,
        pillbox_contour,
    )

    contour = pillbox_contour(100.0, 50.0)
    for h, w in ((10.0, 2.5), (5.0, 5.0)):
        made = mesh_vacuum(contour, h, w).n_elements
        assert estimate_vacuum_elements(contour, h, w) == pytest.approx(made, rel=0.2)
    with pytest.raises(InputError) as exc:
        check_vacuum_mesh(contour, 0.1, 0.1)
    assert exc.value.parameter == "rf.mesh_size_mm" and f"{MAX_VACUUM_ELEMENTS:.3g}" in exc.value.message
    with pytest.raises(InputError) as exc:
        check_vacuum_mesh(contour, 10.0, 1e-3)
    assert exc.value.parameter == "rf.wall_mesh_size_mm"


def test_rf_mesh_of_the_config_is_checked_without_meshing():
    from cavityrom.rf.checks import check_rf_mesh

    t = time.process_time()
    assert 15_000 < check_rf_mesh(load_config()) < 30_000          # Gmsh: 23 353
    with pytest.raises(InputError, match="rf.mesh_size_mm"):
        check_rf_mesh(load_config(overrides=["rf.mesh_size_mm=0.3", "rf.wall_mesh_size_mm=0.3"]))
    assert time.process_time() - t < 2.0


def test_amplitudes_are_few_distinct_and_in_range():
    from cavityrom.detuning.resolve import MAX_AMPLITUDES, check_amplitudes

    assert check_amplitudes([1e-6, 1e-3]) == (1e-6, 1e-3)
    for bad, words in (([], "at least one"), ([1e-6 * (i + 1) for i in range(MAX_AMPLITUDES + 1)],
                                               f"at most {MAX_AMPLITUDES}"),
                       ([0.0], "(0, 0.01)"), ([float("nan")], "(0, 0.01)"), ([1e-5, 1e-5], "twice"),
                       ([True], "(0, 0.01)")):
        with pytest.raises(InputError) as exc:
            check_amplitudes(bad, "--amplitudes")
        assert exc.value.parameter == "--amplitudes" and words in exc.value.message


def test_sweep_sizes_are_counted_before_any_point_is_made():
    from cavityrom.sweep import SweepSpec, parse_sample, parse_vary
    from cavityrom.sweep.spec import MAX_SWEEP_POINTS

    t = time.perf_counter()
    with pytest.raises(InputError, match="at most"):
        parse_vary("geometry.wall_thickness_mm=2:3:1000000000")       # no 8 GB linspace
    axes = (parse_vary("geometry.wall_thickness_mm=2:3:1000"),
            parse_vary("material.youngs_modulus_gpa=100:110:1000"))
    with pytest.raises(InputError, match="1000000 points") as exc:
        SweepSpec(axes=axes)
    assert exc.value.parameter == "--vary"
    dist = (parse_sample("geometry.wall_thickness_mm=normal(2.8, 0.1)"),)
    with pytest.raises(InputError) as exc:
        SweepSpec(distributions=dist, samples=10**9)
    assert exc.value.parameter == "--samples"
    assert time.perf_counter() - t < 1.0
    assert len(SweepSpec(distributions=dist, samples=MAX_SWEEP_POINTS)) == MAX_SWEEP_POINTS


def test_every_sweep_point_has_its_budget_checked_before_any_runs():
    from cavityrom.sweep import SweepSpec, parse_vary, prepare
    from cavityrom.sweep.points import check_point_budget

    base = load_config()
    for item, key in (("mesh.size_mm=4,0.2", "mesh.size_mm"),
                      ("modes.harmonics=[0],[100]", "modes.harmonics")):
        with pytest.raises(InputError) as exc:
            prepare(SweepSpec(axes=(parse_vary(item),)), base, ("lowest",))
        assert exc.value.parameter == key and "at sweep point 1" in exc.value.message
    with pytest.raises(InputError) as exc:
        prepare(SweepSpec(axes=(parse_vary("rf.wall_mesh_size_mm=1,0.01"),)), base, ("tuning",))
    assert exc.value.parameter == "rf.wall_mesh_size_mm"
    # a point that only meshes is estimated as a mesh, and estimates are shared between points
    checked: set = set()
    check_point_budget(base, ("geometry",), checked)
    check_point_budget(dataclasses.replace(base, material=dataclasses.replace(
        base.material, youngs_modulus_gpa=110.0)), ("geometry",), checked)
    assert len(checked) == 1


def test_workers_and_scheduler_addresses():
    from cavityrom.sweep.engine import check_scheduler_address, check_workers, max_workers

    assert check_workers(None) is None and check_workers("2") == 2
    assert check_workers(0, minimum=0) == 0 and max_workers() == 4 * (os.cpu_count() or 1)
    for bad in (max_workers() + 1, 0, "2.5", "two", True, -1):
        with pytest.raises(InputError, match="per core"):
            check_workers(bad)
    assert check_scheduler_address("tcp://10.0.0.5:8786") == ("10.0.0.5", 8786)
    assert check_scheduler_address("localhost:8786") == ("localhost", 8786)
    for bad in ("tcp://h:99999", "tcp://h:port", "tcp://:8786", "http://h:8786", "tcp://h",
                "tcp://h:0", "", None, "tcp://h:8786/x", "tcp://h :8786"):
        with pytest.raises(InputError) as exc:
            check_scheduler_address(bad)
        assert exc.value.parameter == "--scheduler"


# ---------------------------------------------------------------------------- upstream folders
def _rf_copy(tmp_path: Path, edit=None, npz: bytes | None = None) -> Path:
    folder = tmp_path / "rf"
    shutil.copytree(CORPUS / "rf_one_cell", folder)
    if edit is not None:
        d = json.loads((folder / "rf.json").read_text())
        edit(d)
        (folder / "rf.json").write_text(json.dumps(d))
    if npz is not None:
        (folder / "fields.npz").write_bytes(npz)
    return folder


def test_rf_loader_reads_a_good_folder_and_refuses_each_damage(tmp_path):
    from cavityrom.geometry import build_geometry
    from cavityrom.rf.checks import check_rf_folder
    from cavityrom.rf.result import RFResult

    one_cell = load_config(overrides=["geometry.cells=1"])
    good = check_rf_folder(CORPUS / "rf_one_cell", build_geometry(one_cell.geometry))
    assert good.cells == 1 and good.pi_mode_frequency_hz > 1e9
    with pytest.raises(InputError, match="1-cell cavity"):
        check_rf_folder(CORPUS / "rf_one_cell", build_geometry(load_config().geometry))
    moved = load_config(overrides=["geometry.cells=1", "geometry.beam_pipe_length_mm=[200.0, 200.0]"])
    with pytest.raises(InputError, match="another geometry"):
        check_rf_folder(CORPUS / "rf_one_cell", build_geometry(moved.geometry))
    damages = [
        (lambda d: d.pop("cell_peaks"), "lacks the key 'cell_peaks'"),
        (lambda d: d.update(loaded_q=-1.0), "loaded_q"),
        (lambda d: d.update(cells=True), "cells"),
        (lambda d: d.update(pi_mode_index=5), "pi_mode_index"),
        (lambda d: d.update(end_closure="open"), "end_closure"),
        (lambda d: d.update(iris_planes_m=[0.0]), "iris_planes_m"),
        (lambda d: d.update(pi_mode_frequency_hz=d["pi_mode_frequency_hz"] * 1.01), "different runs"),
    ]
    for i, (edit, words) in enumerate(damages):
        with pytest.raises(InputError, match=words.replace("(", r"\(")):
            RFResult.load(_rf_copy(tmp_path / str(i), edit))
    npz = (CORPUS / "rf_one_cell" / "fields.npz").read_bytes()
    with pytest.raises(InputError, match="fields.npz"):
        RFResult.load(_rf_copy(tmp_path / "truncated", npz=npz[:-100]))


def test_modes_loader_refuses_non_finite_rows_and_short_arrays(tmp_path):
    from cavityrom.fem.checks import check_modes_folder
    from cavityrom.fem.result import ModalResult, Mode, check_modal_files

    row = Mode("free-free", 0, 1, 12.5, "longitudinal", 1, {"r": 0.0, "z": 1.0, "theta": 0.0},
               1.0, 0.0)
    check_modal_files([row], {("free-free", 0): np.zeros((6, 1))}, "m")
    from cavityrom.fem.result import check_mode_row

    for field, value in (("frequency_hz", float("inf")), ("frequency_hz", -1.0), ("index", 0)):
        with pytest.raises(InputError) as exc:   # the rows: by their declaration, as read
            check_mode_row({**dataclasses.asdict(row), field: value}, "m/modes.json: modes[0]")
        assert field in exc.value.parameter
    for modes, shapes, words in (
            ([row], {("free-free", 0): np.full((6, 1), np.nan)}, "finite 2-D"),
            ([row], {("free-free", 0): np.zeros((6, 1)), ("free-free", 1): np.zeros((9, 1))},
             "different dof counts"),
            ([dataclasses.replace(row, index=2)], {("free-free", 0): np.zeros((6, 1))}, "1 shapes")):
        with pytest.raises(InputError, match=words):
            check_modal_files(modes, shapes, "m")
    for name, words in (("modes_nan", "finite"), ("modes_wrong_length", "2 shapes"),
                        ("modes_bad_npz", "truncated or damaged")):
        with pytest.raises(InputError, match=words) as exc:
            ModalResult.load(CORPUS / name)
        assert name in exc.value.parameter
    with pytest.raises(InputError, match=r"\[geometry\]") as exc:
        check_modes_folder(CORPUS / "modes_other_geometry", load_config())
    assert "modes_other_geometry" in exc.value.message
    # the same folder with the config it was computed with passes up to the missing mesh
    with pytest.raises(InputError, match="mesh.msh"):
        check_modes_folder(CORPUS / "modes_other_geometry", load_config(overrides=["geometry.cells=1"]))


def test_detuning_checks_its_folders_against_the_config():
    from cavityrom.detuning.checks import check_upstream

    check_upstream(load_config())            # nothing given: the RF mesh of the config fits
    with pytest.raises(InputError, match="1-cell"):
        check_upstream(load_config(), rf=CORPUS / "rf_one_cell")
    check_upstream(load_config(overrides=["geometry.cells=1"]), rf=CORPUS / "rf_one_cell")
    with pytest.raises(InputError, match=r"\[geometry\]"):
        check_upstream(load_config(), modes=CORPUS / "modes_other_geometry")


# ---------------------------------------------------------------------------- options and values
def test_tune_options_and_targets():
    from cavityrom.rf.tuning import TuningResult, check_converged, check_tune_options, check_tune_target

    assert check_tune_options(True) == 0.95 and check_tune_options(True, 0.9) == 0.9
    check_tune_options(False)
    for kw, option in (({"min_flatness": 0.9}, "--min-flatness"), ({"tuned_config": "x.toml"}, "--tuned-config")):
        with pytest.raises(InputError) as exc:
            check_tune_options(False, **kw)
        assert exc.value.parameter == option
    with pytest.raises(InputError, match="--min-flatness"):
        check_tune_options(True, 1.5)
    for bad in ("/proc/cavityrom-test/tuned.toml", str(CORPUS)):
        with pytest.raises(InputError) as exc:
            check_tune_options(True, tuned_config=bad)
        assert exc.value.parameter == "--tuned-config"
    for target in (1.2e9, 1.3e9, 1.5e9):
        check_tune_target(load_config(overrides=[f"rf.target_frequency_hz={target}"]))
    for target in (1e8, 1e10):
        with pytest.raises(InputError, match="out of reach"):
            check_tune_target(load_config(overrides=[f"rf.target_frequency_hz={target}"]))
    g = load_config().geometry
    missed = TuningResult(g, 103.0, 55.0, 55.0, 1.25e9, 0.97, False, [{}] * 16)
    with pytest.raises(SolverError, match="did not converge within 16 RF solves"):
        check_converged(missed, 1.3e9)
    assert check_converged(dataclasses.replace(missed, converged=True), 1.3e9).converged


def test_unconverged_tuning_writes_no_tuned_file(tmp_path, monkeypatch):
    from cavityrom.cli import stage_options
    from cavityrom.graph import run_command
    from cavityrom.rf import tuning

    g = load_config().geometry
    monkeypatch.setattr(tuning, "tune_equator", lambda config, min_flatness: tuning.TuningResult(
        g, 103.0, 55.0, 55.0, 1.25e9, 0.97, False, [{}] * 16))
    args = stage_options("rf", ["--tune", "--tuned-config", str(tmp_path / "my.toml")])
    with pytest.raises(SolverError):
        run_command("rf", load_config(overrides=["geometry.cells=1", "mesh.size_mm=3"]), args,
                    tmp_path / "out", background=False)
    assert list(tmp_path.iterdir()) == []


def test_grid_options_and_spec_values_that_mean_nothing(tmp_path):
    from cavityrom.sweep import SweepSpec, parse_vary, spec_from_toml

    axes = (parse_vary("geometry.wall_thickness_mm=2.6,2.8"),)
    for kw, option in (({"latin_hypercube": True}, "--lhs"), ({"seed": 3}, "--seed"),
                       ({"latin_hypercube": "yes"}, "--lhs")):
        with pytest.raises(InputError) as exc:
            SweepSpec(axes=axes, **kw)
        assert exc.value.parameter == option
    with pytest.raises(InputError, match="UTF-8"):
        spec_from_toml(CORPUS / "sweep_latin1.toml")
    with pytest.raises(InputError, match="true or false"):
        SweepSpec(**spec_from_toml(CORPUS / "sweep_lhs_string.toml"))


def test_targets_with_a_repeated_column():
    from cavityrom.calibrate.targets import parse_targets

    with pytest.raises(InputError, match="'frequency_hz' appears 2 times"):
        parse_targets("support,frequency_hz,frequency_hz\nfixed-free,56.9,60.1\n", "t.csv")


def test_an_input_error_found_by_a_sample_is_a_failed_row(monkeypatch):
    import dataclasses

    import cavityrom.registry as registry
    from cavityrom.sweep import task

    def refuse(inputs, part, options):
        raise InputError("geometry.beam_pipe_radius_mm", "no TM010 passband below the cut-off")

    stages = tuple(dataclasses.replace(st, compute=refuse) if st.name == "geometry" else st
                   for st in registry.STAGES)
    monkeypatch.setattr(registry, "STAGES", stages)
    task.clear_cache()
    row = task.evaluate(load_config().to_dict(), ["mass"])
    assert row["outputs"] == {} and "beam_pipe_radius_mm" in row["error"]
