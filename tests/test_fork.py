"""Work in forked child processes (`cavityrom._fork`) and the pipeline that uses them.

Oracles: the child's return value and exception arrive as they were raised (type, parameter,
message); a child killed by a signal is reported with that signal; and a run that uses the second
core (files written by children, rf and table2 computed beside the main chain) writes the files
of a run that does one stage after the other: the same JSON and CSV files, every number in them
equal above its float64 floor (the baseline comparator, ``tests/baseline.py``: 1e-6 relative
for results; timings and provenance skipped), every string equal, the same figures.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from baseline import file_differences
from cavityrom._fork import ForkedTask, can_fork, in_parallel
from cavityrom.errors import InputError
from cavityrom.pipeline import MARKER, run_pipeline

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="forking is used on Linux only")


def _ran_afresh(request) -> bool:
    """Run this test in a fresh interpreter when this one may not fork (an earlier test left a
    thread behind, e.g. Dask's offload thread), so that the forking path is what it tests."""
    if can_fork():
        return False
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           f"{__file__}::{request.node.name}"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "1 passed" in proc.stdout
    return True


def test_child_result_and_exception_reach_the_parent(request):
    if _ran_afresh(request):
        return
    assert ForkedTask(lambda: {"pid": os.getpid(), "x": [1.5, 2]}, "job").join()["x"] == [1.5, 2]
    assert ForkedTask(lambda: os.getpid(), "job").join() != os.getpid()

    def bad():
        raise InputError("rf.mesh_size_mm", "must be > 0, got -1")

    with pytest.raises(InputError) as info:
        ForkedTask(bad, "job").join()
    assert info.value.parameter == "rf.mesh_size_mm"
    assert str(info.value) == "rf.mesh_size_mm: must be > 0, got -1"


def test_early_result_arrives_before_the_child_ends(tmp_path, request):
    """Oracle: the child writes a file only after handing its first result over; the parent
    holds that result while the file does not exist yet, then join gives the final one."""
    if _ran_afresh(request):
        return
    import time

    gate = tmp_path / "go"

    def work(send):
        send({"artifact": [1.0, 2.0]})
        while not gate.exists():   # the parent has the early result before this ends
            time.sleep(0.01)
        (tmp_path / "files").write_text("written")
        return "files written"

    task = ForkedTask(work, "stage rf", early=True)
    assert task.early_result() == {"artifact": [1.0, 2.0]}
    assert not (tmp_path / "files").exists()
    gate.write_text("")
    assert task.join() == "files written" and (tmp_path / "files").read_text() == "written"

    def fails(send):
        raise InputError("rf.mesh_size_mm", "must be > 0, got 0")

    with pytest.raises(InputError, match="rf.mesh_size_mm"):
        ForkedTask(fails, "stage rf", early=True).early_result()


def test_a_killed_child_is_reported_with_its_signal(request):
    if _ran_afresh(request):
        return
    task = ForkedTask(lambda: os.kill(os.getpid(), signal.SIGKILL), "stage rf")
    with pytest.raises(RuntimeError, match="stage rf: its process ended with signal 9"):
        task.join()


def test_in_parallel_keeps_the_order_and_raises_after_every_job(tmp_path, request):
    if _ran_afresh(request):
        return
    def write(i):
        def job():
            (tmp_path / f"{i}.txt").write_text(str(os.getpid()))
            if i == 2:
                raise ValueError("job 2 failed")
            return i * i
        return job

    assert in_parallel([write(i) for i in (0, 1, 3)], processes=3) == [0, 1, 9]
    pids = [(tmp_path / f"{i}.txt").read_text() for i in (0, 1, 3)]
    assert pids[0] == str(os.getpid()) and len(set(pids)) == 3  # the first here, one child each
    # two processes: every second job in the child, the results still in the jobs' order
    assert in_parallel([write(i) for i in (6, 7, 8)], processes=2) == [36, 49, 64]
    pids = [(tmp_path / f"{i}.txt").read_text() for i in (6, 7, 8)]
    assert pids[0] == pids[2] == str(os.getpid()) != pids[1]
    with pytest.raises(ValueError, match="job 2 failed"):
        in_parallel([write(i) for i in (4, 2, 5)], processes=3)
    assert all((tmp_path / f"{i}.txt").exists() for i in (4, 2, 5))   # the others still ran


def _run_differences(old, new):
    """Every difference between the JSON and CSV files of two run folders (stage markers, which
    hold file checksums, left out): a file or a key in one only, or a number or string the
    comparator of tests/baseline.py does not accept."""
    def files(folder):
        return {p.relative_to(folder).as_posix(): p for p in folder.rglob("*")
                if p.suffix in (".json", ".csv") and p.name != MARKER}

    a, b = files(old), files(new)
    out = [f"{rel}: in one run only" for rel in sorted(a.keys() ^ b.keys())]
    for rel in sorted(a.keys() & b.keys()):
        out += file_differences(a[rel], b[rel], rel)
        out += [line.replace(": missing", ": in the second run only")
                for line in file_differences(b[rel], a[rel], rel) if line.endswith(": missing")]
    return out


@pytest.mark.slow
def test_background_run_writes_the_files_of_a_one_after_the_other_run(small_run, tmp_path,
                                                                       monkeypatch, request):
    """Oracle: the same stages run one after the other in this process, forking switched off
    everywhere (the pipeline's children, and the supports, figures and RF re-solves of a stage
    that ``in_parallel`` spreads over processes)."""
    if _ran_afresh(request):
        return
    config, out, result = small_run
    serial = tmp_path / "serial"
    with monkeypatch.context() as m:
        m.setattr("cavityrom._fork.can_fork", lambda: False)
        m.setattr("cavityrom.pipeline.can_fork", lambda: False)
        run_pipeline(config, serial, background=False)
    assert _run_differences(serial, out) == []
    assert {p.relative_to(serial).as_posix() for p in serial.rglob("*.png")} == \
        {p.relative_to(out).as_posix() for p in out.rglob("*.png")}
    assert [r.name for r in result.records] == [r.name for r in
                                                 run_pipeline(config, serial).records]


def test_a_failed_stage_stops_the_side_stages_and_keeps_the_finished_ones(tmp_path, request):
    """Oracle: the markers. Stand-in stages (instant, except table2, a side stage that would
    take 60 s); rom fails: the run raises at once, the stages before rom are complete and
    marked, and table2 (stopped) and rom have no marker."""
    if _ran_afresh(request):
        return
    import dataclasses
    import time

    from cavityrom import load_config
    from cavityrom.registry import STAGES
    from cavityrom.report import Section
    from cavityrom.stage import Stage

    def make(real: Stage) -> Stage:
        def compute(inputs, part):
            if real.name == "table2":
                time.sleep(60)
            if real.name == "rom":
                raise RuntimeError("rom failed")
            return {"stage": real.name}

        def save(artifact, folder):
            (folder / "out.json").write_text(json.dumps(artifact))

        return dataclasses.replace(
            real, compute=compute, save=save, check=None,
            load=lambda folder, inputs: json.loads((folder / "out.json").read_text()),
            report=lambda artifact, folder: [Section(real.title, "")])

    out = tmp_path / "out"
    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match="rom failed"):
        run_pipeline(load_config(), out, stages=tuple(make(st) for st in STAGES))
    assert time.perf_counter() - t0 < 30
    for name in ("geometry", "modes", "rf", "detuning"):
        assert json.loads((out / name / MARKER).read_text())["stage"] == name
    assert not (out / "table2" / MARKER).exists() and not (out / "rom" / MARKER).exists()
    assert [st.name for st in STAGES if st.beside] == ["table2", "rf"]
