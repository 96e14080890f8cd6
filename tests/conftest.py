"""Shared test setup.

Slow verification cases (``@pytest.mark.slow``) run in a reduced form by default, which is what
CI runs; ``CAVITYROM_FULL=1 python -m pytest`` runs them at full size.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# the two xdist workers share the cores already: BLAS/OpenMP threads on top only oversubscribe
# them (set before numpy is first imported, here through matplotlib)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

if os.environ.get("CAVITYROM_FULL") == "1":
    os.environ.pop("CAVITYROM_REDUCED", None)
else:
    os.environ.setdefault("CAVITYROM_REDUCED", "1")


import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

# notebooks/gallery.py: the one way the notebook tests and the docs' gallery execute a notebook
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "notebooks"))

# the shared stage cache (cavityrom.cache) of the whole session lives in a temporary folder, never
# in the user's cache folder; each test gets a cache of its own (below), so that a test that
# expects a stage to compute does not find it computed by another test
os.environ["CAVITYROM_CACHE"] = tempfile.mkdtemp(prefix="cavityrom-test-cache-")


@pytest.fixture(autouse=True)
def _own_stage_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("CAVITYROM_CACHE", str(tmp_path_factory.mktemp("cache")))

#: the small cavity of the pipeline tests: one cell on a coarse mesh
SMALL_RUN_OVERRIDES = ["geometry.cells=1", "mesh.size_mm=2.8", "llrf.duration_ms=50"]


@pytest.fixture(scope="session")
def small_run(tmp_path_factory):
    """One `cavityrom run` of the small cavity, shared by the pipeline, protocol and baseline tests
    (each test that changes it works on a copy). With two pytest-xdist workers it is computed
    once: the first worker runs it under a file lock in their common folder, the other then
    reruns it there, which reuses every stage (the stage markers)."""
    import fcntl

    from cavityrom import load_config
    from cavityrom.pipeline import run_pipeline

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent   # the folder of this session's workers
    folder = root / "small_run"
    folder.mkdir(exist_ok=True)
    out = folder / "out"
    cfg = load_config(overrides=SMALL_RUN_OVERRIDES)
    with open(folder / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return cfg, out, run_pipeline(cfg, out)


# ------------------------------------------------------------------ the verification table
#: where a session writes the verification rows its passing tests recorded (unset: nowhere);
#: docs/verification.md renders docs/_data/verification_tests.json, which `.ci/run` refreshes
VERIFICATION_ENV = "CAVITYROM_VERIFICATION_OUT"
_VERIFICATION_ROWS: list[dict] = []


@pytest.fixture
def verification(record_property):
    """Record one row of the documentation's verification table from the test that asserts it.

    ``verification(what, oracle, measured, asserted)``: the quantity checked, its oracle (the
    analytic solution, peer or published value), the value this run measured (a number, or a
    short text) and the bound the test asserts. Only a passing test's rows reach the table;
    they travel with the test report, so they reach the controller from pytest-xdist workers.
    """
    def record(what: str, oracle: str, measured, asserted: str) -> None:
        if not isinstance(measured, str):
            measured = float(measured)
        record_property("verification", {"what": what, "oracle": oracle, "measured": measured,
                                         "asserted": asserted})
    return record


def pytest_runtest_logreport(report):
    if report.when == "call" and report.passed:
        for key, row in report.user_properties:
            if key == "verification":
                _VERIFICATION_ROWS.append({**row, "test": report.nodeid})


def pytest_sessionfinish(session):
    out = os.environ.get(VERIFICATION_ENV)
    if not out or hasattr(session.config, "workerinput") or not _VERIFICATION_ROWS:
        return
    import json

    path = Path(out)
    ran = {row["test"] for row in _VERIFICATION_ROWS}
    kept = []
    if path.exists():   # a partial run (-k, one file) replaces only the rows of the tests it ran
        kept = [row for row in json.loads(path.read_text(encoding="utf-8"))["rows"] if row["test"] not in ran]
    rows = sorted(kept + _VERIFICATION_ROWS, key=lambda r: (r["test"], r["what"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"rows": rows}, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
