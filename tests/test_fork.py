"""The executors (`cavityrom.executor`) and the pipeline that uses them.

Oracles: a child's return value and exception arrive as they were raised (type, parameter,
message); a child killed by a signal is reported with that signal; a serial executor starts no
child process (counted by an ``os.register_at_fork`` hook, and by ``multiprocessing``'s
``Process.start``); Dask gives the results of the serial executor; and a run that uses the second
core (files written by children, rf and table2 computed beside the main chain) writes the files
of a serial run: the same JSON and CSV files, every number in them equal above its float64 floor
(the baseline comparator, ``tests/baseline.py``: 1e-6 relative for results; timings and
provenance skipped), every string equal, the same figures.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing.process
import os
import signal
import subprocess
import sys
import threading

import pytest
from baseline import file_differences
from conftest import SMALL_RUN_OVERRIDES

from cavityrom import load_config
from cavityrom.cache import Cache
from cavityrom.errors import InputError
from cavityrom.executor import ProcessExecutor, SerialExecutor, can_fork, current, use
from cavityrom.graph import run_command
from cavityrom.pipeline import MARKER, run_pipeline

REDUCED = os.environ.get("CAVITYROM_REDUCED") == "1"

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="forking is used on Linux only")

#: os.fork calls of this process since it started (multiprocessing's fork context included)
_FORKS = [0]
os.register_at_fork(before=lambda: _FORKS.__setitem__(0, _FORKS[0] + 1))


@contextlib.contextmanager
def _no_child_process(monkeypatch):
    """Fail if the block forks or starts a process (of any start method) or a thread."""
    started, forks = [], _FORKS[0]
    with monkeypatch.context() as m:
        for cls, kind in ((multiprocessing.process.BaseProcess, "process"),
                          (threading.Thread, "thread")):
            m.setattr(cls, "start", lambda self, real=cls.start, kind=kind:
                      (started.append(f"{kind} {self.name}"), real(self))[1])
        yield
    assert _FORKS[0] == forks, f"{_FORKS[0] - forks} forks"
    assert started == []


def _bad():
    raise InputError("rf.mesh_size_mm", "must be > 0, got -1")


def _ran_afresh(request) -> bool:
    """Run this test in a fresh interpreter when this one may not fork (an earlier test left a
    thread behind, e.g. Dask's offload thread), so that the forking path is what it tests."""
    if can_fork():
        return False
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
                           f"{__file__}::{request.node.name}"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "1 passed" in proc.stdout
    return True


def test_child_result_and_exception_reach_the_parent(request):
    if _ran_afresh(request):
        return
    processes = ProcessExecutor(workers=2)
    assert processes.spawn(lambda: {"x": [1.5, 2]}, "job").join()["x"] == [1.5, 2]
    assert processes.spawn(lambda: os.getpid(), "job").join() != os.getpid()
    for run in (lambda: processes.spawn(_bad, "job").join(),
                lambda: processes.map([lambda: 1, _bad], "jobs")):
        with pytest.raises(InputError) as info:
            run()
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

    processes = ProcessExecutor(workers=2)
    task = processes.spawn(work, "stage rf", early=True)
    assert task.early_result() == {"artifact": [1.0, 2.0]}
    assert not (tmp_path / "files").exists()
    gate.write_text("")
    assert task.join() == "files written" and (tmp_path / "files").read_text() == "written"

    def fails(send):
        raise InputError("rf.mesh_size_mm", "must be > 0, got 0")

    with pytest.raises(InputError, match="rf.mesh_size_mm"):
        processes.spawn(fails, "stage rf", early=True).early_result()


def test_a_killed_child_is_reported_with_its_signal(request):
    if _ran_afresh(request):
        return
    task = ProcessExecutor(workers=2).spawn(lambda: os.kill(os.getpid(), signal.SIGKILL),
                                            "stage rf")
    with pytest.raises(RuntimeError, match="stage rf: its process ended with signal 9"):
        task.join()


def test_map_keeps_the_order_and_raises_after_every_job(tmp_path, request):
    if _ran_afresh(request):
        return
    def write(i):
        def job():
            (tmp_path / f"{i}.txt").write_text(str(os.getpid()))
            if i == 2:
                raise ValueError("job 2 failed")
            return i * i
        return job

    assert ProcessExecutor(workers=3).map([write(i) for i in (0, 1, 3)]) == [0, 1, 9]
    pids = [(tmp_path / f"{i}.txt").read_text() for i in (0, 1, 3)]
    assert pids[0] == str(os.getpid()) and len(set(pids)) == 3  # the first here, one child each
    # two processes: every second job in the child, the results still in the jobs' order
    assert ProcessExecutor(workers=2).map([write(i) for i in (6, 7, 8)]) == [36, 49, 64]
    pids = [(tmp_path / f"{i}.txt").read_text() for i in (6, 7, 8)]
    assert pids[0] == pids[2] == str(os.getpid()) != pids[1]
    with pytest.raises(ValueError, match="job 2 failed"):
        ProcessExecutor(workers=3).map([write(i) for i in (4, 2, 5)])
    assert all((tmp_path / f"{i}.txt").exists() for i in (4, 2, 5))   # the others still ran


@pytest.mark.parametrize("executor", [SerialExecutor(), ProcessExecutor(workers=1)],
                         ids=["serial", "one worker"])
def test_a_serial_executor_starts_no_child_process(executor, monkeypatch):
    """Oracle: the fork and process/thread counters; every job runs here, in order."""
    assert current() is not executor
    with _no_child_process(monkeypatch), use(executor):
        assert current() is executor and current().threads == 1
        assert current().map([lambda i=i: (i, os.getpid()) for i in range(3)]) == \
            [(i, os.getpid()) for i in range(3)]
        task = current().spawn(lambda send: (send("early"), os.getpid())[1], "job", early=True)
        assert task.early_result() == "early" and task.join() == os.getpid()
        with pytest.raises(InputError, match="rf.mesh_size_mm"):
            current().spawn(_bad, "job")
    assert current() is not executor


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


#: the reduced form of the serial-run test: the small cavity on coarser meshes and fewer modes,
#: through the stages whose work a run spreads over processes (rf beside the chain, the files and
#: figures of each stage in a child, the supports of the rom stage and the RF re-solves of the
#: detuning check in parallel); table2, control and llrf only add their files
TINY_RUN_OVERRIDES = SMALL_RUN_OVERRIDES + ["mesh.size_mm=4.0", "rf.mesh_size_mm=8.0",
                                            "rf.wall_mesh_size_mm=2.0", "modes.count=6"]
TINY_RUN_STAGES = ("geometry", "modes", "rf", "detuning", "rom")


@pytest.mark.slow
def test_serial_run_starts_no_child_and_writes_the_files_of_the_default_run(tmp_path, monkeypatch,
                                                                              request):
    """Oracle: ``background=False`` forks nothing and starts no process or thread (the counters
    of :func:`_no_child_process`), and writes the files of the default run (stages beside each
    other, supports, figures and RF re-solves in child processes). A serial run forks nothing,
    so unlike the tests of the forking path it needs no fresh interpreter. Reduced: both runs on
    :data:`TINY_RUN_OVERRIDES` through :data:`TINY_RUN_STAGES` (full: the serial run against the
    shared small run)."""
    from cavityrom.registry import STAGES

    stages = None
    if REDUCED:
        config = load_config(overrides=TINY_RUN_OVERRIDES)
        stages = [st for st in STAGES if st.name in TINY_RUN_STAGES]
        out = tmp_path / "default"
        result = run_pipeline(config, out, stages=stages, cache=False)
    else:
        config, out, result = request.getfixturevalue("small_run")
    serial = tmp_path / "serial"
    with _no_child_process(monkeypatch):
        run_pipeline(config, serial, background=False, cache=False, stages=stages)
    assert _run_differences(serial, out) == []
    assert {p.relative_to(serial).as_posix() for p in serial.rglob("*.png")} == \
        {p.relative_to(out).as_posix() for p in out.rglob("*.png")}
    assert [r.name for r in result.records] == [r.name for r in
                                                 run_pipeline(config, serial, stages=stages).records]


def test_a_serial_command_starts_no_child_process(tmp_path, monkeypatch):
    """Oracle: the counters of :func:`_no_child_process` around ``cavityrom modes`` of the small
    cavity with ``background=False`` (its upstream geometry, eigen solves, files and figures)."""
    config = load_config(overrides=SMALL_RUN_OVERRIDES)
    with _no_child_process(monkeypatch):
        run_command("modes", config, {}, tmp_path / "out", cache=Cache(tmp_path / "cache"),
                    background=False)
    assert (tmp_path / "out" / "modes.json").is_file()


def test_a_failed_stage_stops_the_side_stages_and_keeps_the_finished_ones(tmp_path, request):
    """Oracle: the markers. Stand-in stages (instant, except table2, a side stage that would
    take 60 s); rom fails: the run raises at once, the stages before rom are complete and
    marked, and table2 (stopped) and rom have no marker."""
    if _ran_afresh(request):
        return
    import dataclasses
    import time

    from cavityrom.registry import STAGES
    from cavityrom.report import Section
    from cavityrom.stage import Stage

    def make(real: Stage) -> Stage:
        def compute(inputs, part, options):
            if real.name == "table2":
                time.sleep(60)
            if real.name == "rom":
                raise RuntimeError("rom failed")
            return {"stage": real.name}

        def save(artifact, folder, options):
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


def test_dask_executor_gives_the_serial_results():
    """Oracle: the serial executor's results of the same jobs, and its InputError (with its
    parameter) for a failing job. Last in this file: Dask leaves threads behind, after which
    this process may not fork."""
    distributed = pytest.importorskip("distributed")
    from cavityrom.executor import DaskExecutor

    jobs = [lambda i=i: {"i": i, "square": i * i / 3} for i in range(5)]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        dask = DaskExecutor(client)
        assert dask.map(jobs, "squares") == SerialExecutor().map(jobs)
        assert dask.map(jobs, "squares", local=True) == SerialExecutor().map(jobs)
        with pytest.raises(InputError) as info:
            dask.map([jobs[0], _bad], "jobs")
        assert info.value.parameter == "rf.mesh_size_mm"
