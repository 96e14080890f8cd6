"""The resource guard's estimate against measurement (cavityrom.geometry.budget).

For meshes of the default TESLA cavity (and a 2-cell and a 20-cell variant) prints the estimated
and the measured triangles, unknowns per harmonic, peak memory (ru_maxrss of a fresh process) and
the time of meshing, one assembly (n = 1) and one eigen solve (free-free, 12 modes), and the
refusal times of the hostile cases of issue 11.

Usage: ``OMP_NUM_THREADS=1 python bench/bench_budget.py [--quick]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

CHILD = r"""
import json, resource, sys, time
from cavityrom.config import load_config
from cavityrom.geometry import build_geometry, mesh_geometry
from cavityrom.fem import assemble, solve_modes
cfg = load_config(overrides=sys.argv[1:])
t = time.perf_counter(); cm = mesh_geometry(build_geometry(cfg.geometry), cfg.mesh.size_mm)
t_mesh = time.perf_counter() - t
mesh, facets = cm.to_skfem()
t = time.perf_counter(); system = assemble(mesh, facets, cfg.material, 1); t_asm = time.perf_counter() - t
t = time.perf_counter(); solve_modes(system, "free-free", 12); t_eig = time.perf_counter() - t
print(json.dumps(dict(elements=cm.n_elements, unknowns=int(system.ndof), t_mesh=t_mesh, t_asm=t_asm,
                      t_eig=t_eig, rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)))
"""


def main() -> None:
    from cavityrom.config import load_config
    from cavityrom.geometry.budget import _assembly_s, _eigen_s, estimate_work

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="only the 2.8 and 1.4 mm meshes")
    cases = [["mesh.size_mm=2.8"], ["mesh.size_mm=1.4"], ["geometry.cells=2"], ["geometry.cells=20"],
             ["mesh.size_mm=1.0"], ["mesh.size_mm=0.7"], ["mesh.size_mm=0.5"]]
    if ap.parse_args().quick:
        cases = cases[:2]
    print(f"{'case':22s} {'triangles est/meas':>20s} {'unknowns est/meas':>20s} "
          f"{'memory GB est/meas':>19s} {'mesh s est/meas':>16s} {'asm+eig s est/meas':>19s}")
    for ov in cases:
        cfg = load_config(overrides=ov)
        est = estimate_work(cfg, harmonics=None, extra=("mesh",), label="modes")
        m = json.loads(subprocess.run([sys.executable, "-c", CHILD, *ov], capture_output=True,
                                      text=True, check=True).stdout)
        mem_one = 0.3 + 8e-6 * est.unknowns  # one harmonic, 12 modes (what the child measures)
        mesh_s = 0.3 + 5e-5 * est.elements
        solve_s = _assembly_s(est.unknowns) + _eigen_s(est.unknowns, 12)
        print(f"{' '.join(ov):22s} {est.elements:9.0f}/{m['elements']:<9d} "
              f"{est.unknowns:9.0f}/{m['unknowns']:<9d} {mem_one:8.2f}/{m['rss_gb']:<8.2f} "
              f"{mesh_s:7.2f}/{m['t_mesh']:<7.2f} {solve_s:8.2f}/{m['t_asm'] + m['t_eig']:<8.2f}")
    print("\nrefusal of the hostile cases (whole CLI process):")
    for args in (["geometry", "--set", "geometry.cells=1000"], ["geometry", "--set", "mesh.size_mm=0.06"],
                 ["modes", "--set", "mesh.size_mm=0.2"]):
        t = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "cavityrom.cli", *args, "--out", "/nonexistent/x"],
                           capture_output=True, text=True)
        print(f"  {' '.join(args):40s} exit {p.returncode} in {time.perf_counter() - t:.2f} s: "
              f"{p.stderr.strip()[:150]}...")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
