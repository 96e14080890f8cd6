"""Configuration: defaults match the published TESLA shape, typos and bad values are refused."""

import pytest

from cavityrom.config import config_from_dict, load_config
from cavityrom.errors import InputError


def test_default_is_tesla_nine_cell_niobium():
    """Oracle: TESLA half-cell table (Aune et al. 2000, via cavsim2d) and the niobium handbook."""
    cfg = load_config()
    g = cfg.geometry
    assert g.cells == 9
    assert (g.mid_cell.A, g.mid_cell.B, g.mid_cell.a, g.mid_cell.b) == (42.0, 42.0, 12.0, 19.0)
    assert (g.mid_cell.Ri, g.mid_cell.L, g.mid_cell.Req) == (35.0, 57.7, 103.353)
    assert (g.end_cell_left.a, g.end_cell_left.b, g.end_cell_left.L) == (10.0, 13.5, 55.716)
    assert (g.end_cell_right.a, g.end_cell_right.b, g.end_cell_right.L) == (9.0, 12.8, 56.815)
    # active length of DESIGN/issue 2: 16 mid half-cells + two end half-cells
    active = 16 * g.mid_cell.L + g.end_cell_left.L + g.end_cell_right.L
    assert active == pytest.approx(1035.731, abs=1e-9)
    assert cfg.material.youngs_modulus_pa == pytest.approx(104.9e9)


def test_overrides_are_typed_toml_values():
    cfg = load_config(overrides=["geometry.wall_thickness_mm=3", "rom.bc=fixed-free",
                                 "modes.harmonics=[0, 1, 2]"])
    assert cfg.geometry.wall_thickness_mm == 3.0 and isinstance(cfg.geometry.wall_thickness_mm, float)
    assert cfg.rom.bc == "fixed-free"
    assert cfg.modes.harmonics == (0, 1, 2)


@pytest.mark.parametrize(
    "override, parameter",
    [
        ("geometry.wall_thicknes_mm=3", "geometry.wall_thicknes_mm"),   # typo
        ("geometry.mid_cell.q=1", "geometry.mid_cell.q"),
        ("geometry.cells=9.5", "geometry.cells"),
        ("geometry.cells=-1", "geometry.cells"),
        ("geometry.wall_thickness_mm=0", "geometry.wall_thickness_mm"),
        ("geometry.mid_cell.Req=30", "geometry.mid_cell.Req"),
        ("material.poisson_ratio=0.5", "material.poisson_ratio"),
        ("material.youngs_modulus_gpa=-1", "material.youngs_modulus_gpa"),
        ("mesh.size_mm=0", "mesh.size_mm"),
        ("modes.count=0", "modes.count"),
        ("modes.harmonics=[-1]", "modes.harmonics"),
        ("modes.supports=['pinned']", "modes.supports"),
        ("modes.supports=[]", "modes.supports"),
        ("rom.bc=fixed-fixed", "rom.bc"),
        ("rom.normalisation=unit", "rom.normalisation"),
        ("control.observer=magic", "control.observer"),
    ],
)
def test_bad_values_name_the_parameter(override, parameter):
    with pytest.raises(InputError) as err:
        load_config(overrides=[override])
    assert err.value.parameter == parameter


def test_user_file_over_defaults(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[geometry]\ncells = 3\n[material]\ndensity_kg_m3 = 8600.0\n")
    cfg = load_config(f)
    assert cfg.geometry.cells == 3 and cfg.material.density_kg_m3 == 8600.0
    assert cfg.geometry.mid_cell.Req == 103.353  # untouched defaults stay
    f.write_text("[geometry\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(f)


def test_digest_changes_with_any_key():
    a = load_config().digest()
    assert a == config_from_dict({}).digest()
    assert a != load_config(overrides=["mesh.size_mm=2.0"]).digest()
