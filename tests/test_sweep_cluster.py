"""``cavityrom sweep`` on real Dask clusters: rows equal single runs, a real scheduler gives the
same table as a LocalCluster, a killed worker loses and duplicates no row, a killed sweep resumes.

Every case runs the same 3 x 2 grid (wall thickness x Young's modulus) of a one-cell cavity on a
coarse mesh (CAVITYROM_FULL=1: a 4 x 3 grid). Oracles: single ``cavityrom modes --set ...`` runs
at every point (1e-9 relative), f proportional to sqrt(E) at a fixed mesh (K scales with E, M does
not), and the undisturbed LocalCluster table itself (byte-identical CSV). Every subprocess wait
is bounded and every process started here is killed at the end.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cavityrom
from cavityrom.cli import main
from cavityrom.sweep.store import ResultsStore

REDUCED = os.environ.get("CAVITYROM_REDUCED") == "1"
SMALL = ["geometry.cells=1", "mesh.size_mm=2.8", "modes.count=3"]
GRID = (["geometry.wall_thickness_mm=2.6:3.0:3", "material.youngs_modulus_gpa=100,110"] if REDUCED
        else ["geometry.wall_thickness_mm=2.5:3.1:4", "material.youngs_modulus_gpa=95,105,115"])
N_POINTS = 6 if REDUCED else 12
SRC = str(Path(cavityrom.__file__).resolve().parents[1])
DASK = str(Path(sys.executable).parent / "dask")


def _args(out: Path, *extra: str) -> list[str]:
    args = ["sweep", "--out", str(out), "--no-figures", *extra]
    for s in SMALL:
        args += ["--set", s]
    for v in GRID:
        args += ["--vary", v]
    return args


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _rows(out: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))


def _wait(predicate, timeout: float, what: str, proc: subprocess.Popen | None = None) -> None:
    t = time.monotonic()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: process ended early with code {proc.returncode}")
        if time.monotonic() - t > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the process and its children (its own session)
        except ProcessLookupError:
            pass
    proc.wait(timeout=30)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The undisturbed LocalCluster sweep (two workers): the reference table."""
    out = tmp_path_factory.mktemp("sweep") / "local"
    assert main(_args(out, "--workers", "2", "--quiet")) == 0
    return out


def test_rows_equal_single_modes_runs(local_run, tmp_path):
    """Oracle: `cavityrom modes --set ...` at every grid point (modes.json, full precision), 1e-9
    relative; and f(E2)/f(E1) = sqrt(E2/E1) for every column at every wall (same mesh, K ~ E)."""
    rows = _rows(local_run)
    assert [int(r["sample"]) for r in rows] == list(range(N_POINTS))
    cols = [c for c in rows[0] if c.startswith("f_")]
    assert len(cols) == 12  # 4 supports x (longitudinal, torsional, bending)
    compared = 0
    for r in rows:
        out = tmp_path / f"single{r['sample']}"
        sets = [x for s in SMALL + [f"geometry.wall_thickness_mm={r['geometry.wall_thickness_mm']}",
                                    f"material.youngs_modulus_gpa={r['material.youngs_modulus_gpa']}"]
                for x in ("--set", s)]
        assert main(["modes", *sets, "--no-figures", "--quiet", "--out", str(out)]) == 0
        modes = json.loads((out / "modes.json").read_text())["modes"]
        for c in cols:
            _, fam, bc, _ = c.split("_")
            f = [m["frequency_hz"] for m in modes if m["bc"] == bc and m["family"] == fam]
            if r[c] == "":
                assert not f, c
                continue
            assert float(r[c]) == pytest.approx(min(f), rel=1e-9), (r["sample"], c)
            compared += 1
    assert compared >= N_POINTS * 11
    by = {(r["geometry.wall_thickness_mm"], float(r["material.youngs_modulus_gpa"])): r for r in rows}
    e = sorted({k[1] for k in by})
    for t in {k[0] for k in by}:
        lo, hi = by[(t, e[0])], by[(t, e[-1])]
        assert lo["mass_kg"] == hi["mass_kg"]  # the mass does not depend on E
        for c in cols:
            if lo[c] and hi[c]:
                assert float(hi[c]) / float(lo[c]) == pytest.approx((e[-1] / e[0]) ** 0.5, rel=1e-8)


@pytest.fixture(scope="module")
def cluster():
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1 (torn down at the end)."""
    from distributed import Client

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []

    def start(*cmd: str) -> subprocess.Popen:
        p = subprocess.Popen([DASK, *cmd], env=_env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
        procs.append(p)
        return p

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        workers = [start("worker", address, "--nthreads", "1", "--nworkers", "1", "--host",
                         "127.0.0.1", "--no-dashboard", "--death-timeout", "180")
                   for _ in range(2)]
        _wait(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 120, "the scheduler")
        # a fresh environment compiles distributed's modules on the first import, and the other
        # test worker loads the machine: the scheduler may accept before it answers, so ask again
        deadline = time.monotonic() + 180
        while True:
            try:
                with Client(address, timeout="30s") as client:
                    client.wait_for_workers(2, timeout=120)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
        yield address, workers
    finally:
        for p in procs:
            _kill(p)


@pytest.mark.slow
def test_real_cluster_gives_the_same_table(local_run, cluster, tmp_path):
    """Oracle: the LocalCluster table, byte for byte (same hashes, same repr floats)."""
    address, _ = cluster
    out = tmp_path / "remote"
    assert main(_args(out, "--scheduler", address, "--quiet")) == 0
    assert (out / "sweep.csv").read_text() == (local_run / "sweep.csv").read_text()
    workers = {json.loads(p.read_text())["worker"] for p in ResultsStore(out).finished()}
    assert len(workers) == 2  # both workers of the cluster did samples


@pytest.mark.slow
def test_worker_killed_mid_sweep_loses_and_duplicates_no_row(local_run, cluster, tmp_path):
    """One `dask worker` gets SIGKILL while the sweep runs: the sweep completes on the other worker
    with every row exactly once and equal to the undisturbed run (oracle: its table)."""
    address, workers = cluster
    out = tmp_path / "killed-worker"
    sweep = subprocess.Popen([sys.executable, "-m", "cavityrom.cli", *_args(out, "--scheduler", address)],
                             env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             start_new_session=True)
    try:
        _wait(lambda: any(ResultsStore(out).finished()), 120, "a first sample", sweep)
        os.killpg(workers[0].pid, signal.SIGKILL)
        done_at_kill = len(ResultsStore(out).finished())
        assert done_at_kill < N_POINTS  # the kill happened mid-sweep
        _, err = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, err.decode()[-2000:]
    finally:
        _kill(sweep)
    assert workers[0].wait(timeout=30) is not None
    rows = _rows(out)
    assert sorted(int(r["sample"]) for r in rows) == list(range(N_POINTS))  # each exactly once
    assert len(ResultsStore(out).finished()) == N_POINTS
    assert (out / "sweep.csv").read_text() == (local_run / "sweep.csv").read_text()


@pytest.mark.slow
def test_killed_sweep_resumes_with_only_the_missing_samples(local_run, tmp_path, caplog):
    """The whole sweep (with its LocalCluster) killed, then rerun: the samples done before the kill
    are not recomputed (their files untouched), the log says how many were skipped, a torn write is
    neither counted nor left behind, and the table equals the undisturbed run."""
    out = tmp_path / "resumed"
    sweep = subprocess.Popen([sys.executable, "-m", "cavityrom.cli", *_args(out, "--workers", "2")],
                             env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    samples = out / "samples"
    try:
        _wait(lambda: any(ResultsStore(out).finished()), 120, "a first sample", sweep)
    finally:
        _kill(sweep)
    before = {p.name: p.stat().st_mtime_ns for p in ResultsStore(out).finished()}
    k = len(before)
    assert 0 < k < N_POINTS
    (samples / f".{'0' * 64}.x1y2.tmp.json").write_text('{"schema": "cavityrom.sw')  # a torn write
    with caplog.at_level(logging.INFO, logger="cavityrom"):
        assert main(_args(out, "--workers", "2")) == 0
    assert f"{k} of {N_POINTS} samples already done (skipped), {N_POINTS - k} to run" in caplog.text
    assert f"{N_POINTS - k} samples computed, {k} skipped" in caplog.text
    assert {n: (samples / n).stat().st_mtime_ns for n in before} == before
    assert len(ResultsStore(out).finished()) == N_POINTS
    assert not list(samples.glob(".*"))  # the torn write (and any the kill left) is gone
    assert (out / "sweep.csv").read_text() == (local_run / "sweep.csv").read_text()
