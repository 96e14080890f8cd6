"""The resource guard: its estimate against real meshes, its refusals and the key it names."""

import math

import pytest

from cavityrom.geometry.budget import (
    available_memory_gb,
    check_harmonics,
    contour_length_mm,
    estimate_work,
    max_resolved_harmonic,
)
from cavityrom.graph import check, estimate, plan


def check_budget(cfg, command):
    """The graph's checks of ``command`` (its stages' checks and their combined estimate)."""
    the_plan = plan(cfg, None if command == "run" else command)
    check(the_plan, label=command)
    return estimate(the_plan, label=command)
from cavityrom.config import load_config
from cavityrom.errors import InputError
from cavityrom.geometry import build_geometry, mesh_geometry


@pytest.mark.parametrize("overrides", [[], ["geometry.cells=2"], ["geometry.cells=0"],
                                       ["geometry.stiffening_rings.enabled=true"]])
def test_contour_length_equals_the_built_contour(overrides):
    """Cross-check of two methods: three solved half-cells vs the whole placed contour."""
    cfg = load_config(overrides=overrides)
    geom = build_geometry(cfg.geometry)
    assert contour_length_mm(cfg.geometry) == pytest.approx(
        sum(s.length() for s in geom.segments_mm), rel=1e-12)


@pytest.mark.parametrize("overrides, size", [([], 2.8), (["geometry.cells=2"], 1.4),
                                             (["geometry.cells=0"], 1.0)])
def test_size_estimate_matches_gmsh(overrides, size):
    """Oracle: the Gmsh mesh itself (triangles, and unknowns = 3 x nodes), within 15 %."""
    cfg = load_config(overrides=overrides + [f"mesh.size_mm={size}"])
    mesh = mesh_geometry(build_geometry(cfg.geometry), size)
    est = estimate_work(cfg, extra=("mesh",))
    assert est.elements == pytest.approx(mesh.n_elements, rel=0.15)
    assert est.unknowns == pytest.approx(3 * mesh.n_nodes, rel=0.15)


def test_refusals_name_the_driving_key_and_carry_the_estimate():
    cfg = load_config(overrides=["geometry.cells=1000"])
    with pytest.raises(InputError) as err:
        check_budget(cfg, "geometry")
    assert err.value.parameter == "geometry.cells" and "GB" in err.value.message
    with pytest.raises(InputError) as err:
        check_budget(load_config(overrides=["mesh.size_mm=0.06"]), "geometry")
    assert err.value.parameter == "mesh.size_mm" and "triangles" in err.value.message
    # a thick wall on a fine mesh: the wall drives it (the unknowns grow as t / h^2)
    with pytest.raises(InputError) as err:
        check_budget(load_config(overrides=["geometry.wall_thickness_mm=6", "mesh.size_mm=0.2",
                                            "limits.memory_gb=20"]), "modes")
    assert err.value.parameter in ("geometry.wall_thickness_mm", "mesh.size_mm")
    # many modes: the time budget, driven by modes.count
    with pytest.raises(InputError) as err:
        check_budget(load_config(overrides=["modes.count=1000", "limits.time_s=60",
                                            "limits.memory_gb=100"]), "modes")
    assert err.value.parameter == "modes.count" and "time budget" in err.value.message


def test_the_budget_can_be_raised():
    cfg = load_config(overrides=["geometry.cells=20", "limits.memory_gb=0.5"])
    with pytest.raises(InputError, match="limits.memory_gb"):
        check_budget(cfg, "modes")
    assert check_budget(load_config(overrides=["geometry.cells=20", "limits.memory_gb=8"]),
                        "modes").memory_gb < 8


def test_default_jobs_fit_the_default_budget():
    cfg = load_config()
    for command in ("geometry", "modes", "table2", "rom", "control", "run"):
        est = check_budget(cfg, command)
        assert 0 < est.memory_gb < 2 and 0 < est.time_s < 600, command
    assert available_memory_gb() > 0


def test_harmonic_resolution():
    """2 pi r_min / n >= 4 h at the smallest wall radius (the mid-cell iris, 35 mm)."""
    g = load_config().geometry
    n_max = max_resolved_harmonic(g, 1.4)
    assert n_max == math.floor(2 * math.pi * 35.0 / (4 * 1.4)) == 39
    check_harmonics([0, 1, 2, n_max], g, 1.4)
    with pytest.raises(InputError, match="n <= 39") as err:
        check_harmonics([n_max + 1], g, 1.4)
    assert err.value.parameter == "modes.harmonics"
    check_harmonics([0, 1], g, 90.0)  # no circumferential wave: any mesh
