"""Benchmark: the rf stage on the default TESLA nine-cell cavity, with a time breakdown.

Prints the time of each step -- geometry, vacuum mesh (gmsh), assembly (P2, K and M), eigen
solve (passband, configured closure), solve of the pi mode with the other closure,
post-processing (mode identification, fields, figures of merit), files (rf.json, fields.npz,
fields.vtu), figures (4 PNG), summary -- the total (target <= 10 s on the 2-core machine), and
the mesh size and main results for reference.

    python bench/bench_rf.py [mesh_size_mm wall_mesh_size_mm]     (default: the config's)
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from cavityrom._io import write_text
from cavityrom.config import default_config
from cavityrom.geometry import build_geometry
from cavityrom.rf import analyse_rf, summary_markdown, write_figures


def main(argv: list[str]) -> None:
    cfg = default_config()
    rf = cfg.rf
    if len(argv) == 2:
        rf = dataclasses.replace(rf, mesh_size_mm=float(argv[0]), wall_mesh_size_mm=float(argv[1]))
    times = {}
    t0 = time.perf_counter()
    geom = build_geometry(cfg.geometry)
    times["geometry"] = time.perf_counter() - t0
    result = analyse_rf(geom, rf)
    times.update(result.timings_s)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        result.save(out)
        times["files"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_figures(result, out)
        times["figures"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_text(out / "summary.md", summary_markdown(result))
        times["summary"] = time.perf_counter() - t0
    total = sum(times.values())
    print(f"rf stage, TESLA {geom.cells}-cell: mesh {rf.mesh_size_mm:g} mm / wall "
          f"{rf.wall_mesh_size_mm:g} mm, {result.mesh['elements']} triangle6, "
          f"{result.mesh['dofs']} unknowns, {rf.end_closure} ends")
    for name, value in times.items():
        print(f"  {name:<22} {value:7.2f} s")
    print(f"  {'total':<22} {total:7.2f} s   (target <= 10 s)")
    print(f"pi mode {result.pi_mode_frequency_hz / 1e6:.6f} MHz, R/Q {result.r_over_q_ohm:.2f} Ohm, "
          f"G {result.geometry_factor_ohm:.2f} Ohm, Epk/Eacc {result.epk_over_eacc:.4f}, "
          f"Bpk/Eacc {result.bpk_over_eacc_mt_per_mv_m:.4f} mT/(MV/m), k_cc "
          f"{100 * result.cell_coupling:.3f} %, flatness {100 * result.field_flatness:.1f} %, "
          f"closure shift {result.closure_shift_hz:+.1f} Hz")


if __name__ == "__main__":
    main(sys.argv[1:])
