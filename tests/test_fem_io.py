"""FE stage: bad input, solver failure, artifact round trip and the ``cavityrom modes`` command."""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest

from cavityrom.cli import main
from cavityrom.config import MaterialConfig
from cavityrom.errors import InputError, SolverError
from cavityrom.fem import ModalResult, assemble, compute_modes, solve_modes, tube_mesh
from cavityrom.fem.export import write_vtu
from cavityrom.fem.system import harmonic_basis

NIOBIUM = MaterialConfig(youngs_modulus_gpa=104.9, poisson_ratio=0.397, density_kg_m3=8570.0)
C_T = np.sqrt(NIOBIUM.youngs_modulus_pa / (2 * (1 + NIOBIUM.poisson_ratio)) / NIOBIUM.density_kg_m3)


@pytest.fixture(scope="module")
def small():
    mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=1, n_axial=30)
    return mesh, facets


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("argv, parameter", [
    (["--harmonics=-1"], "--harmonics"),
    (["--harmonics", "0,x"], "--harmonics"),
    (["--count", "0"], "--count"),
    (["--count", "-3"], "--count"),
    (["--bc", "clamped-free"], "--bc"),
    (["--set", "material.poisson_ratio=0.5"], "material.poisson_ratio"),
    (["--set", "material.youngs_modulus_gpa=0"], "material.youngs_modulus_gpa"),
    (["--set", "material.youngs_modulus_gpa=-5"], "material.youngs_modulus_gpa"),
    (["--mesh", "/nonexistent/mesh.msh"], "--mesh"),
])
def test_bad_input_exits_2_naming_the_parameter(tmp_path, capsys, argv, parameter):
    """Oracle: the CLI contract — exit code 2, one line naming the parameter, nothing written."""
    out = tmp_path / "out"
    assert main(["modes", "--quiet", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and parameter in err[0], err
    assert not out.exists()


def test_api_rejects_bad_input(small):
    """Oracle: the interface contract — InputError naming harmonic, material, count, bc."""
    mesh, facets = small
    with pytest.raises(InputError, match="harmonic"):
        assemble(mesh, facets, NIOBIUM, -1)
    bad = MaterialConfig(youngs_modulus_gpa=104.9, poisson_ratio=0.5, density_kg_m3=8570.0)
    with pytest.raises(InputError, match="poisson_ratio"):
        assemble(mesh, facets, bad, 0)
    system = assemble(mesh, facets, NIOBIUM, 0)
    with pytest.raises(InputError, match="count"):
        solve_modes(system, "free-free", 0)
    with pytest.raises(InputError, match="must be one of free-free"):
        solve_modes(system, "pinned", 3)
    with pytest.raises(InputError, match="lacks"):
        solve_modes(assemble(mesh, {"end_left": facets["end_left"]}, NIOBIUM, 0), "mid-fixed", 3)


@pytest.mark.parametrize("value", ["x", "2", float("nan"), float("inf"), 2.5, True])
def test_api_rejects_non_integer_harmonic_and_count(small, value):
    """Oracle: the interface contract — a harmonic or mode count that is not an integer is an
    InputError naming it (never a ValueError or OverflowError from inside int())."""
    mesh, facets = small
    with pytest.raises(InputError) as exc:
        assemble(mesh, facets, NIOBIUM, value)
    assert exc.value.parameter == "harmonic"
    with pytest.raises(InputError) as exc:
        compute_modes(mesh, facets, NIOBIUM, [0], ["free-free"], value)
    assert exc.value.parameter == "count"


def test_tube_mesh_names_the_bad_parameter():
    """Oracle: the interface contract — InputError naming the one bad tube_mesh argument."""
    for kwargs, parameter in [({"n_radial": 0}, "n_radial"), ({"n_axial": 0}, "n_axial"),
                              ({"thickness_m": 0.0}, "thickness_m")]:
        args = {"inner_radius_m": 0.039, "thickness_m": 0.0028, "length_m": 0.3, **kwargs}
        with pytest.raises(InputError) as exc:
            tube_mesh(**args)
        assert exc.value.parameter == parameter


def test_non_converged_eigen_solve_is_a_solver_error(small):
    """Oracle: ARPACK stopped after one restart cannot converge 10 modes → SolverError (exit 1),
    not partial garbage."""
    mesh, facets = small
    system = assemble(mesh, facets, NIOBIUM, 1)
    with pytest.raises(SolverError, match="did not converge"):
        solve_modes(system, "free-free", 10, maxiter=1)


# ----------------------------------------------------------------------------- artifact
def test_modal_result_round_trip(tmp_path, small):
    """Oracle: save → load reproduces every mode row and shape exactly; the JSON carries the
    docs/design.md schema and keys; the CSV one row per mode; the VTU one vector per mode."""
    mesh, facets = small
    res = compute_modes(mesh, facets, NIOBIUM, [0, 1], ["free-free", "fixed-free"], 3,
                        config={"material": {"density_kg_m3": 8570.0}})
    res.save(tmp_path)
    back = ModalResult.load(tmp_path)
    assert back.modes == res.modes
    for key, X in res.shapes.items():
        np.testing.assert_array_equal(back.shapes[key], X)
    data = json.loads((tmp_path / "modes.json").read_text())
    assert data["schema"] == "cavityrom.modes/1"
    assert set(data["modes"][0]) >= {"bc", "harmonic", "index", "frequency_hz", "family",
                                     "multiplicity", "energy_share", "effective_axial_mass_kg"}
    assert len((tmp_path / "modes.csv").read_text().splitlines()) == len(res.modes) + 1
    # shapes map back to their modes: the stored column is a mode of K, M
    m = res.select(bc="fixed-free", harmonic=1)[0]
    sys1 = assemble(mesh, facets, NIOBIUM, 1)
    phi = back.shape(m)
    lam = (2 * np.pi * m.frequency_hz) ** 2
    free = sys1.free_dofs("fixed-free")  # the clamped dofs carry the support reactions
    r = (sys1.K @ phi - lam * (sys1.M @ phi))[free]
    assert np.linalg.norm(r) < 1e-6 * np.linalg.norm((sys1.K @ phi)[free])
    write_vtu(tmp_path / "modes.vtu", res, harmonic_basis(mesh))
    vtu = meshio.read(tmp_path / "modes.vtu")
    assert len(vtu.point_data) == len(res.modes)
    assert vtu.cells[0].type == "triangle6"


def test_load_rejects_foreign_file(tmp_path):
    """Oracle: a JSON without the cavityrom.modes/1 schema is an InputError, not a crash."""
    (tmp_path / "modes.json").write_text(json.dumps({"schema": "other/1", "modes": []}))
    with pytest.raises(InputError, match="cavityrom.modes/1"):
        ModalResult.load(tmp_path)


# ----------------------------------------------------------------------------- command
def test_modes_command_on_plain_tube(tmp_path):
    """Oracle: the geometry stage's plain tube (cells = 0, 240 mm) run through the command:
    fixed-free torsion f₁ = c_T/(4L) within 1e-4, and every promised file written."""
    out = tmp_path / "modes"
    code = main(["modes", "--quiet", "--out", str(out), "--set", "geometry.cells=0",
                 "--set", "mesh.size_mm=2.0", "--bc", "fixed-free", "--harmonics", "0,1",
                 "--count", "3"])
    assert code == 0
    for name in ("modes.json", "modes.csv", "modes.npz", "modes.vtu", "mesh.msh", "summary.md",
                 "frequencies.png", "shapes_fixed-free.png", "bending_3d.png"):
        assert (out / name).is_file(), name
    res = ModalResult.load(out)
    L = 0.24
    f_t = [m.frequency_hz for m in res.select(family="torsional")][0]
    assert f_t == pytest.approx(C_T / (4 * L), rel=1e-4)
    assert res.config["modes"]["supports"] == ["fixed-free"]
