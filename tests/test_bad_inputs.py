"""The bad-input corpus (tests/bad_inputs/cases.toml) through the real command line.

Oracle: the CLI contract of issue 11 for bad input: exit code 2, exactly one line on stderr that
names the key, option or file, no traceback, nothing on stdout, nothing written into ``--out``,
each case within 5 s of CPU time (2 s where the issue asks: cells = 1000, mesh.size_mm = 0.06
refused before meshing with the estimate in the message). The cases run in parallel subprocesses;
the CPU time is the child's own (os.wait4), so a loaded machine does not fail the test.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "bad_inputs"
CASES = tomllib.loads((HERE / "cases.toml").read_text(encoding="utf-8"))["case"]
MAX_SECONDS = 5.0
#: the classes of the issue's table that the corpus must cover
ISSUE_CLASSES = {"non-finite", "overflow", "size of work", "not UTF-8", "harmonics",
                 "simulation length", "output folder", "mesh file", "oversized ROM", "messages",
                 # issue 20: items 9 and 10
                 "unwritable output", "resources", "upstream folder", "options without effect",
                 "values without meaning"}


def _digest_tree(folder: Path) -> str:
    """Hash of every file (name and bytes) under ``folder``: the corpus must stay unchanged."""
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file() and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(folder)).encode() + p.read_bytes())
    return h.hexdigest()


def _args(case: dict, out: Path) -> list[str]:
    args = [a.replace("{dir}", str(HERE)).replace("{out}", str(out)) for a in case["args"]]
    return args if "--out" in args else [*args, "--out", str(out)]


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), OMP_NUM_THREADS="1",
                MPLBACKEND="Agg")


def _run(case: dict, tmp: Path) -> dict:
    """One case as its own ``python -m cavityrom.cli`` process (the real entry point)."""
    out = tmp / case["name"]
    logs = tmp.parent / f"{tmp.name}-logs"
    logs.mkdir(exist_ok=True)
    t = time.perf_counter()
    with open(logs / f"{case['name']}.out", "w+") as so, open(logs / f"{case['name']}.err", "w+") as se:
        proc = subprocess.Popen([sys.executable, "-m", "cavityrom.cli", *_args(case, out)],
                                stdout=so, stderr=se, text=True, env=_env(), cwd=tmp)
        _, status, usage = os.wait4(proc.pid, 0)  # the child's own CPU time: fair under load
        so.seek(0)
        se.seek(0)
        stdout, stderr = so.read(), se.read()
    return {"case": case, "out": out, "rc": os.waitstatus_to_exitcode(status), "stdout": stdout,
            "stderr": stderr, "seconds": time.perf_counter() - t,
            "cpu_seconds": usage.ru_utime + usage.ru_stime}


def _run_forked(cases: list[dict], tmp: Path) -> list[dict]:
    """Every case through ``cli.main`` in a child forked from one interpreter that imported
    the commands once (``bad_inputs/fork_runner.py``): the same contract at a fraction of the
    cost; the CPU time is the child's own, i.e. the work done before the refusal."""
    logs = tmp.parent / f"{tmp.name}-logs"
    logs.mkdir(exist_ok=True)
    jobs = [{"name": c["name"], "args": _args(c, tmp / c["name"]), "cwd": str(tmp),
             "stdout": str(logs / f"{c['name']}.out"), "stderr": str(logs / f"{c['name']}.err")}
            for c in cases]
    (logs / "jobs.json").write_text(json.dumps(jobs), encoding="utf-8")
    subprocess.run([sys.executable, str(HERE / "fork_runner.py"), str(logs / "jobs.json"),
                    str(logs / "results.json")], env=_env(), check=True, timeout=600)
    results = json.loads((logs / "results.json").read_text(encoding="utf-8"))
    return [{"case": c, "out": tmp / c["name"], **results[c["name"]],
             "stdout": (logs / f"{c['name']}.out").read_text(),
             "stderr": (logs / f"{c['name']}.err").read_text()} for c in cases]


#: cases also run through the real ``python -m cavityrom.cli`` entry point, one per command
ENTRY_POINT_CASES = sorted({c["args"][0]: c["name"] for c in CASES}.values())


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad_inputs")
    before = _digest_tree(HERE)
    done = _run_forked(CASES, tmp)
    assert _digest_tree(HERE) == before, "a case wrote into tests/bad_inputs/"
    assert sorted(p.name for p in tmp.iterdir()) == [], "a case wrote its --out folder"
    return {r["case"]["name"]: r for r in done}


def test_corpus_covers_the_issue_table():
    classes = {c["class"] for c in CASES}
    assert len(CASES) >= 40
    assert ISSUE_CLASSES <= classes, ISSUE_CLASSES - classes
    assert len({c["name"] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("name", [c["name"] for c in CASES])
def test_case_is_refused_in_one_line(results, name):
    r = results[name]
    case = r["case"]
    lines = r["stderr"].splitlines()
    assert r["rc"] == 2, f"exit {r['rc']}: {r['stderr'][-2000:]}"
    assert len(lines) == 1, r["stderr"]
    assert "Traceback" not in r["stderr"] and r["stdout"] == ""
    line = lines[0]
    assert line.startswith(f"cavityrom {case['args'][0]}: error: ")
    assert case["names"] in line, line
    assert "np.float64" not in line and "np.int64" not in line
    assert case.get("contains", "") in line
    assert not r["out"].exists()
    # CPU time of the process (wall time depends on what else the machine runs), and a hang guard
    assert r["cpu_seconds"] < case.get("max_seconds", MAX_SECONDS), f"{r['cpu_seconds']:.2f} s"
    assert r["seconds"] < 60


@pytest.mark.parametrize("name", ENTRY_POINT_CASES)
def test_real_entry_point_refuses_like_the_forked_run(results, tmp_path, name):
    """Cross-check of the two ways of running: the real ``python -m cavityrom.cli`` process
    gives the same exit code and the same line (output folders and numbers aside) as the forked
    ``cli.main``, one case per command."""
    case = next(c for c in CASES if c["name"] == name)
    real, forked = _run(case, tmp_path), results[name]
    assert real["rc"] == forked["rc"] == 2
    assert real["stdout"] == "" and not real["out"].exists()
    def line(r):  # the folders differ, and so may the memory available at the moment
        return re.sub(r"\d+(\.\d+)?", "#", r["stderr"].replace(str(r["out"].parent), "{tmp}"))
    assert line(real) == line(forked)
