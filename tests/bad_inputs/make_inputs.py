"""Regenerate the input files of the bad-input corpus (``cases.toml`` lists the command lines).

Run from the repository root: ``python tests/bad_inputs/make_inputs.py``. The files are
committed; this script documents how each was made (and remakes them if a format changes).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def rod_rom(modes: int, bc: str = "fixed-free") -> dict:
    """A valid ROM file (the paper's uniform rod fitted to 142 Hz) with ``modes`` modes."""
    from cavityrom.rom.analytic import UniformRod
    from cavityrom.rom.analytic import rod_rom as make

    rod = UniformRod.fitted(bc, 142.0, 1.27, 21.7)
    rom = make(rod, bc, modes, damping_ratio=0.01, normalisation="mass", static_correction=False)
    from cavityrom._io import to_jsonable

    return to_jsonable(rom.to_dict())


def write(name: str, data: bytes | str) -> None:
    path = HERE / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)


def main() -> None:
    from cavityrom.config import load_config
    from cavityrom.geometry import CavityMesh, build_geometry, mesh_geometry

    ok = rod_rom(3)
    write("rom_ok.json", json.dumps(ok, indent=1))
    write("rom_other_bc.json", json.dumps(rod_rom(3, "free-free"), indent=1))
    for k in (100, 300, 3000):
        write(f"rom_{k}_modes.json", json.dumps(rod_rom(k)))
    big = dict(ok, frequencies_hz=[1e200] * 3)
    big.pop("modal_stiffness_n_per_m")
    write("rom_freq_1e200.json", json.dumps(big, indent=1))
    text = json.dumps(ok, indent=1, ensure_ascii=False)
    write("rom_utf16.json", text.encode("utf-16"))
    write("rom_latin1.json", text.replace('"source": {', '"source": {"author": "Müller", ', 1)
          .encode("latin-1"))
    write("rom_not_json.json", text[: len(text) // 2])
    write("rom_nan.json", text.replace('"damping_ratio": [\n  0.01', '"damping_ratio": [\n  NaN', 1))
    write("rom_bigint.json", text.replace('"feedthrough_m_per_n": 0.0',
                                          '"feedthrough_m_per_n": ' + "9" * 5000, 1))
    write("rom_deep.json", "[" * 5000 + "]" * 5000)
    repeated = dict(ok, frequencies_hz=[142.0, 142.0, 710.0])
    repeated.pop("modal_stiffness_n_per_m")
    write("rom_repeated_frequency.json", json.dumps(repeated, indent=1))
    write("rom_wrong_schema.json", json.dumps(dict(ok, schema="cavityrom.modes/1")))
    write("rom_array.json", json.dumps([ok]))
    write("rom_stiffness_overflow.json", text.replace('"modal_stiffness_n_per_m": [\n  ',
                                                      '"modal_stiffness_n_per_m": [\n  1' + "0" * 400 + ", ", 1))

    write("config_binary.toml", bytes(range(256)) * 4)
    write("config_latin1.toml", "# Kavität: Wandstärke\n[geometry]\nwall_thickness_mm = 3.0\n"
          .encode("latin-1"))
    write("config_not_toml.toml", "[geometry\ncells = 9\n")
    write("config_nan.toml", "[material]\ndensity_kg_m3 = nan\n")
    write("config_overflow.toml", "[material]\nyoungs_modulus_gpa = 1e400\n")
    write("config_bigint.toml", "[geometry]\ncells = " + "9" * 5000 + "\n")
    write("config_unknown_key.toml", "[geometry]\ncell = 9\n")
    write("config_wrong_type.toml", "[mesh]\nsize_mm = \"fine\"\n")
    write("existing_file.txt", "this file stands where an output folder is asked for\n")

    cfg = load_config(overrides=["geometry.cells=0", "geometry.beam_pipe_length_mm=[60.0, 60.0]"])
    mesh = mesh_geometry(build_geometry(cfg.geometry), 4.0)
    mesh.save(HERE / "mesh_ok.msh")
    nodes = mesh.nodes.copy()
    t0 = mesh.triangles[0]
    nodes[t0[2]] = nodes[t0[0]]          # corner 2 onto corner 0: a zero-area triangle
    dataclasses.replace(mesh, nodes=nodes).save(HERE / "mesh_collapsed.msh")
    nodes = mesh.nodes.copy()
    nodes[t0[1], 1] = np.nan
    dataclasses.replace(mesh, nodes=nodes).save(HERE / "mesh_nan.msh")
    dataclasses.replace(mesh, boundaries={}).save(HERE / "mesh_no_boundaries.msh")
    text = (HERE / "mesh_ok.msh").read_text()
    write("mesh_truncated.msh", text[: len(text) // 3])
    write("mesh_not_msh.msh", "solid cavity\n  facet normal 0 0 1\nendsolid\n")
    write("mesh_binary.msh", bytes(np.random.default_rng(11).integers(0, 256, 4000, dtype=np.uint8)))
    assert CavityMesh.load(HERE / "mesh_ok.msh").n_nodes == mesh.n_nodes

    folder = HERE / "modes_not_utf8"
    folder.mkdir(exist_ok=True)
    (folder / "modes.json").write_bytes('{"schema": "cavityrom.modes/1", "note": "Müller"}'
                                        .encode("latin-1"))
    folder = HERE / "modes_bad_npz"
    folder.mkdir(exist_ok=True)
    (folder / "modes.json").write_text(json.dumps({"schema": "cavityrom.modes/1", "modes": []}))
    (folder / "modes.npz").write_bytes(b"PK\x03\x04 truncated zip archive")
    folder = HERE / "modes_too_few"
    folder.mkdir(exist_ok=True)
    (folder / "modes.json").write_text(json.dumps({"schema": "cavityrom.modes/1", "modes": []}))


def calibration_targets() -> None:
    """The target files of `cavityrom calibrate` (issue 16)."""
    ok = "support,frequency_hz\nfixed-free,56.9\n"
    write("targets_ok.csv", ok)
    write("targets_empty.csv", "")
    write("targets_header_only.csv", "support,frequency_hz\n")
    # the llrf stage's measured detuning (issue 21): times going back, a value that is not finite
    write("detuning_not_monotonic.csv", "time_s,detuning_hz\n0.0,1.0\n1e-3,2.0\n5e-4,3.0\n")
    write("detuning_nan.csv", "time_s,detuning_hz\n0.0,1.0\n1e-3,nan\n2e-3,3.0\n")
    write("targets_no_frequency.csv", "support,freq_hz\nfixed-free,56.9\n")
    write("targets_unknown_support.csv", "support,frequency_hz\nfixed-fre,56.9\n")
    write("targets_mid_fixed.csv", "support,frequency_hz\nmid-fixed,56.9\n")
    write("targets_negative.csv", "support,frequency_hz\nfixed-free,-56.9\n")
    write("targets_nan.csv", "support,frequency_hz\nfixed-free,nan\n")
    write("targets_text.csv", "support,frequency_hz\nfixed-free,high\n")
    write("targets_latin1.csv", "support,frequency_hz\n# Müller\nfixed-free,56.9\n".encode("latin-1"))
    write("targets_bending_n0.csv", "support,frequency_hz,family,harmonic\nfixed-free,56.9,bending,0\n")
    write("targets_weight_zero.csv", "support,frequency_hz,weight\nfixed-free,56.9,0\n")


def upstream_folders() -> None:
    """Damaged or foreign rf and modes folders for `detuning --rf/--modes` (issue 20 item 10),
    and the sweep spec and calibration targets of that round."""
    import shutil

    from cavityrom.config import load_config
    from cavityrom.geometry import build_geometry
    from cavityrom.rf.analysis import analyse_rf

    # a complete rf stage of another geometry (one cell, coarse): refused by its contour
    cfg = load_config(overrides=["geometry.cells=1", "rf.mesh_size_mm=10", "rf.wall_mesh_size_mm=5"])
    good = HERE / "rf_one_cell"
    shutil.rmtree(good, ignore_errors=True)
    analyse_rf(build_geometry(cfg.geometry), cfg.rf).save(good)
    (good / "fields.vtu").unlink()
    record = json.loads((good / "rf.json").read_text())
    stub = (good / "fields.npz").read_bytes()

    def rf_folder(name: str, data: dict | str, npz: bytes = stub) -> None:
        folder = HERE / name
        folder.mkdir(exist_ok=True)
        (folder / "rf.json").write_text(data if isinstance(data, str) else json.dumps(data, indent=1))
        (folder / "fields.npz").write_bytes(npz)

    rf_folder("rf_truncated_npz", record, stub[: len(stub) // 2])
    rf_folder("rf_missing_key", {k: v for k, v in record.items() if k != "pi_mode_frequency_hz"})
    rf_folder("rf_negative_frequency", dict(record, pi_mode_frequency_hz=-record["pi_mode_frequency_hz"]))
    rf_folder("rf_nan", json.dumps(dict(record, passband_hz=[1.3e9]), indent=1)
              .replace("1300000000.0", "NaN"))
    rf_folder("rf_wrong_length", dict(record, passband_hz=record["passband_hz"] * 3))

    row = {"bc": "free-free", "harmonic": 0, "index": 1, "frequency_hz": 0.0, "family": "rigid",
           "multiplicity": 1, "energy_share": {"r": 0.0, "z": 1.0, "theta": 0.0},
           "effective_axial_mass_kg": 21.7, "residual": 0.0}
    rows = [dict(row, index=i + 1, frequency_hz=f) for i, f in enumerate((0.0, 142.0, 710.0))]
    default = load_config().to_dict()
    modes = {"schema": "cavityrom.modes/1", "config": default, "modes": rows}
    folder = HERE / "modes_nan"
    folder.mkdir(exist_ok=True)
    (folder / "modes.json").write_text(json.dumps(dict(modes, modes=[dict(rows[1], frequency_hz=1.5)]),
                                                  indent=1).replace("1.5", "NaN"))
    folder = HERE / "modes_wrong_length"
    folder.mkdir(exist_ok=True)
    (folder / "modes.json").write_text(json.dumps(modes, indent=1))
    with open(folder / "modes.npz", "wb") as fh:
        np.savez(fh, **{"free-free|0": np.zeros((30, 2))})
    folder = HERE / "modes_other_geometry"
    folder.mkdir(exist_ok=True)
    other = load_config(overrides=["geometry.cells=1"]).to_dict()
    (folder / "modes.json").write_text(json.dumps(dict(modes, config=other), indent=1))

    write("sweep_lhs_string.toml", 'samples = 4\nlatin_hypercube = "yes"\n[sample]\n'
          '"geometry.wall_thickness_mm" = "normal(2.8, 0.1)"\n')
    write("sweep_latin1.toml", '# Wandstärke\n[vary]\n"geometry.wall_thickness_mm" = "2.6:3.0:3"\n'
          .encode("latin-1"))
    write("targets_duplicate_column.csv", "support,frequency_hz,frequency_hz\nfixed-free,56.9,60.1\n")


if __name__ == "__main__":
    main()
    calibration_targets()
    upstream_folders()
