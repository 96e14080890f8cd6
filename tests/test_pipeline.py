"""``cavityrom run``: the whole job, its report, stage reuse, interruption and bad input.

The pipeline runs once (module fixture) on a small one-cell cavity at a coarse mesh; the default
nine-cell run is what the README's first command does (timed in ``bench/bench_run.py``).
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cavityrom import load_config, pipeline, stages
from cavityrom.cli import main
from cavityrom.pipeline import STAGES, run_pipeline, stage_digest
from cavityrom.report import Report

SMALL = ["geometry.cells=1", "mesh.size_mm=2.8"]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    cfg = load_config(overrides=SMALL)
    result = run_pipeline(cfg, out)
    return cfg, out, result


def _png_ok(data: bytes) -> bool:
    return data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 2000


def test_every_report_figure_exists_and_is_a_png(small_run):
    """Oracle: the HTML's embedded images decode to non-empty PNGs, one per link in report.md."""
    _, out, result = small_run
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) >= 15  # profile, spectra, shapes, Table 2, lines, 3 x ROM Bode, control ...
    for link in links:
        assert _png_ok((out / link).read_bytes()), link
    embedded = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(embedded) == len(links)
    assert all(_png_ok(base64.b64decode(e)) for e in embedded)
    for title in ("Geometry and mesh", "Mode spectra", "Table 2", "Reduced-order model, mid-fixed",
                  "Controller, closed loop and spillover", "Model assumptions"):
        assert title in html
    assert [r.name for r in result.records] == list(STAGES)


def test_rerun_reuses_every_stage(small_run, tmp_path):
    """Oracle: stage markers -- a rerun with the same config recomputes nothing, rewrites nothing."""
    cfg, out, _ = small_run
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    stage_files = [p for p in copy.rglob("*") if p.is_file() and p.parent != copy]
    stamp = {p: p.stat().st_mtime_ns for p in stage_files}
    again = run_pipeline(cfg, copy)
    assert all(r.reused for r in again.records)
    assert {p: p.stat().st_mtime_ns for p in stage_files} == stamp
    assert again.artifacts["rom"].design["mid-fixed"].n_modes == \
        small_run[2].artifacts["rom"].design["mid-fixed"].n_modes  # loaded from the files


@pytest.fixture
def fake_stages(monkeypatch):
    """Instant stand-in stages that count their calls (the marker protocol, without the physics)."""
    calls = []

    def make(name):
        def compute(folder, config, upstream):
            calls.append(name)
            (folder / f"{name}.txt").write_text(f"{name} of {config.digest()}")
            return name

        def load(folder, config, upstream):
            return (folder / f"{name}.txt").read_text()

        return compute, load

    for name in STAGES:
        monkeypatch.setitem(stages.STAGE_FUNCTIONS, name, make(name))
    monkeypatch.setattr(stages, "build_report", lambda *a: Report("t", []))
    return calls


def test_force_and_changed_sections_recompute_just_what_they_must(fake_stages, tmp_path):
    """Oracle: DESIGN.md's data flow -- a change recomputes its stage and the stages after it."""
    out = tmp_path / "out"
    base = load_config()
    run_pipeline(base, out)
    assert fake_stages == list(STAGES)
    fake_stages.clear()
    run_pipeline(base, out)
    assert fake_stages == []
    run_pipeline(load_config(overrides=["rom.damping_ratio=0.02"]), out)
    assert fake_stages == ["rom", "control"]
    fake_stages.clear()
    run_pipeline(load_config(overrides=["rom.damping_ratio=0.02"]), out, force=True)
    assert fake_stages == list(STAGES)


def test_recomputed_stage_drops_files_of_the_earlier_config(fake_stages, tmp_path):
    """Oracle: a stage folder holds only what the run that marked it wrote (no stale figures)."""
    out = tmp_path / "out"
    run_pipeline(load_config(), out)
    stale = out / "control" / "old_figure.png"
    stale.write_bytes(b"from another config")
    run_pipeline(load_config(overrides=["control.gamma=5.0"]), out)
    assert not stale.exists()
    marker = json.loads((out / "control" / "stage.json").read_text())
    assert marker["files"] == ["control.txt"]


def test_stage_hash_follows_the_data_flow():
    """Oracle: DESIGN.md's data flow -- a stage depends on its own and all upstream sections."""
    base = load_config()
    thick = load_config(overrides=["geometry.wall_thickness_mm=3.0"])
    gain = load_config(overrides=["control.gamma=100.0"])
    zeta = load_config(overrides=["rom.damping_ratio=0.02"])
    for stage in STAGES:
        assert stage_digest(base, stage) != stage_digest(thick, stage)  # geometry feeds all
    assert [stage_digest(base, s) == stage_digest(gain, s) for s in STAGES] == [True] * 4 + [False]
    assert [stage_digest(base, s) == stage_digest(zeta, s) for s in STAGES] == [True] * 3 + [False] * 2


def test_failed_stage_leaves_nothing_a_rerun_would_trust(fake_stages, tmp_path, monkeypatch):
    """Oracle: marker protocol -- a stage that dies mid-way has no marker and is recomputed."""
    out = tmp_path / "out"
    cfg = load_config()
    run_pipeline(cfg, out)
    compute, load = stages.STAGE_FUNCTIONS["rom"]

    def dying(folder, config, upstream):
        (folder / "rom.txt").write_text("half")
        raise KeyboardInterrupt  # as if killed half-way through

    monkeypatch.setitem(stages.STAGE_FUNCTIONS, "rom", (dying, load))
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(load_config(overrides=["rom.modes=2"]), out)
    assert not (out / "rom" / "stage.json").exists()
    monkeypatch.setitem(stages.STAGE_FUNCTIONS, "rom", (compute, load))
    fake_stages.clear()
    run_pipeline(cfg, out)  # even the old config: the rom marker is gone, rom is recomputed
    assert fake_stages == ["rom"]  # control's marker (same config, deterministic rom) still holds


def test_killed_run_leaves_only_trusted_stages(tmp_path):
    """Oracle: a real SIGKILL during the modes stage; finished stages keep valid markers, the
    interrupted one has none, and no temporary file stands under a final name."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cavityrom.cli", "run", "--out", str(out), "--quiet"]
    for item in SMALL:
        cmd += ["--set", item]
    proc = subprocess.Popen(cmd)
    deadline = time.time() + 120
    while not (out / "geometry" / "stage.json").exists() and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    cfg = load_config(overrides=SMALL)
    assert pipeline._marker_ok(out / "geometry", stage_digest(cfg, "geometry"))
    assert not pipeline._marker_ok(out / "modes", stage_digest(cfg, "modes"))
    json.loads((out / "geometry" / "geometry.json").read_text())  # complete, parseable
    assert {p.name for p in (out / "geometry").iterdir() if not p.name.startswith(".")} >= \
        {"geometry.json", "mesh.msh", "profile.png", "stage.json"}


def test_bad_config_stops_before_any_work(tmp_path, capsys):
    """A bad key or an infeasible geometry: exit 2, one line naming the key, nothing written."""
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--set", "geometry.cels=3"]) == 2
    assert main(["run", "--out", str(out), "--set", "geometry.mid_cell.a=40"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("cavityrom run: error: geometry.cels:")
    assert err[-1].startswith("cavityrom run: error: geometry.mid_cell.a:")
    assert not out.exists()


def test_pipeline_module_documents_every_stage():
    assert set(stages.STAGE_FUNCTIONS) == set(STAGES) == set(pipeline.STAGES)
