"""The bad-input corpus (tests/bad_inputs/cases.toml) through the real command line.

Oracle: the CLI contract of issue 11 for bad input: exit code 2, exactly one line on stderr that
names the key, option or file, no traceback, nothing on stdout, nothing written into ``--out``,
each case within 5 s of CPU time (2 s where the issue asks: cells = 1000, mesh.size_mm = 0.06
refused before meshing with the estimate in the message). The cases run in parallel subprocesses;
the CPU time is the child's own (os.wait4), so a loaded machine does not fail the test.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "bad_inputs"
CASES = tomllib.loads((HERE / "cases.toml").read_text(encoding="utf-8"))["case"]
MAX_SECONDS = 5.0
#: the classes of the issue's table that the corpus must cover
ISSUE_CLASSES = {"non-finite", "overflow", "size of work", "not UTF-8", "harmonics",
                 "simulation length", "output folder", "mesh file", "oversized ROM", "messages"}


def _digest_tree(folder: Path) -> str:
    """Hash of every file (name and bytes) under ``folder``: the corpus must stay unchanged."""
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file() and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(folder)).encode() + p.read_bytes())
    return h.hexdigest()


def _run(case: dict, tmp: Path) -> dict:
    out = tmp / case["name"]
    args = [a.replace("{dir}", str(HERE)).replace("{out}", str(out)) for a in case["args"]]
    if "--out" not in args:
        args += ["--out", str(out)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), OMP_NUM_THREADS="1",
               MPLBACKEND="Agg")
    logs = tmp.parent / f"{tmp.name}-logs"
    logs.mkdir(exist_ok=True)
    t = time.perf_counter()
    with open(logs / f"{case['name']}.out", "w+") as so, open(logs / f"{case['name']}.err", "w+") as se:
        proc = subprocess.Popen([sys.executable, "-m", "cavityrom.cli", *args], stdout=so,
                                stderr=se, text=True, env=env, cwd=tmp)
        _, status, usage = os.wait4(proc.pid, 0)  # the child's own CPU time: fair under load
        proc.returncode = os.waitstatus_to_exitcode(status)
        so.seek(0)
        se.seek(0)
        stdout, stderr = so.read(), se.read()
    return {"case": case, "out": out, "rc": proc.returncode, "stdout": stdout, "stderr": stderr,
            "seconds": time.perf_counter() - t, "cpu_seconds": usage.ru_utime + usage.ru_stime}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad_inputs")
    before = _digest_tree(HERE)
    with ThreadPoolExecutor(max_workers=max(2, min(4, os.cpu_count() or 2))) as pool:
        done = list(pool.map(lambda c: _run(c, tmp), CASES))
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
