"""``cavityrom run``: the stage protocol, reuse, checksums, locking, interruption, bad input.

The pipeline runs once (session fixture ``small_run``) on a small one-cell cavity at a coarse mesh; the default
nine-cell run is what the README's first command does (timed in ``bench/bench_run.py``, compared
with the stored pre-redesign numbers in ``test_baseline.py``).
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
from conftest import SMALL_RUN_OVERRIDES as SMALL  # noqa: E402

from cavityrom import graph, load_config
from cavityrom.cli import main
from cavityrom.pipeline import MARKER, digests, run_pipeline
from cavityrom.registry import STAGES
from cavityrom.report import Section
from cavityrom.stage import Stage


def _cli(out: Path, *sets: str) -> list[str]:
    cmd = [sys.executable, "-m", "cavityrom.cli", "run", "--out", str(out)]
    for item in (*SMALL, *sets):
        cmd += ["--set", item]
    return cmd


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
    assert [r.name for r in result.records] == [st.name for st in STAGES]


def test_rerun_reuses_every_stage_and_gives_the_same_report(small_run, tmp_path):
    """Oracle: stage markers -- a rerun with the same config recomputes nothing, rewrites nothing,
    and the report built from the loaded artifacts equals the one built from the computed ones
    (up to the timing table)."""
    cfg, out, _ = small_run
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    stage_files = [p for p in copy.rglob("*") if p.is_file() and p.parent != copy]
    stamp = {p: p.stat().st_mtime_ns for p in stage_files}
    again = run_pipeline(cfg, copy)
    assert all(r.reused for r in again.records)
    assert {p: p.stat().st_mtime_ns for p in stage_files} == stamp
    assert again.artifacts["rom"].design.n_modes == small_run[2].artifacts["rom"].design.n_modes

    def body(path: Path) -> str:
        text = path.read_text()
        return text[:text.index("## Stages and timings")].replace(str(copy), str(out))

    def drop_timings(text: str) -> str:  # the stage timing lines of the modes and table2 summaries
        return re.sub(r"\| [a-z ,]+ \| \d+\.\d\d \|\n|- [a-z ]+: \d+\.\d s\n", "", text)

    assert drop_timings(body(copy / "report.md")) == drop_timings(body(out / "report.md"))


def test_every_stage_folder_holds_its_marker_with_checksums(small_run):
    """Oracle: SHA-256 of each file equals the marker's record; the marker names every file."""
    import hashlib

    _, out, result = small_run
    for rec in result.records:
        marker = json.loads((out / rec.name / MARKER).read_text())
        assert marker["digest"] == rec.digest
        files = {p.relative_to(out / rec.name).as_posix() for p in (out / rec.name).rglob("*")
                 if p.is_file() and p.name != MARKER}
        assert set(marker["files"]) == files
        for name, checksum in marker["files"].items():
            assert hashlib.sha256((out / rec.name / name).read_bytes()).hexdigest() == checksum


def _fake_stages(calls: list[str], fail: set[str] | None = None) -> tuple[Stage, ...]:
    """Instant stand-ins for the registered stages (same names, reads and upstream)."""
    def make(real: Stage) -> Stage:
        def compute(inputs, part, options):
            calls.append(real.name)
            if fail and real.name in fail:
                raise KeyboardInterrupt  # as if killed half-way through
            return {"of": part.to_dict(), "inputs": sorted(inputs)}

        def save(artifact, folder, options):
            (folder / f"{real.name}.json").write_text(json.dumps(artifact))

        def load(folder, inputs):
            return json.loads((folder / f"{real.name}.json").read_text())

        return Stage(real.name, real.title, real.reads, real.upstream, compute, save, load,
                     lambda artifact, folder: [Section(real.title, json.dumps(artifact))],
                     optional_upstream=real.optional_upstream)

    return tuple(make(st) for st in STAGES)


def test_a_change_recomputes_the_stages_that_read_it_and_their_downstream(tmp_path):
    """Oracle: the declared reads and upstream of the registry (the data flow of docs/design.md)."""
    out, calls = tmp_path / "out", []
    fake = _fake_stages(calls)
    run_pipeline(load_config(), out, stages=fake)
    assert calls == [st.name for st in STAGES]
    calls.clear()
    run_pipeline(load_config(), out, stages=fake)
    assert calls == []
    run_pipeline(load_config(overrides=["rom.damping_ratio=0.02"]), out, stages=fake)
    assert calls == ["rom", "control", "llrf"]
    calls.clear()
    run_pipeline(load_config(overrides=["material.density_kg_m3=9000"]), out, stages=fake)
    assert calls == [st.name for st in STAGES]  # the mass is geometry's: everything downstream
    calls.clear()
    run_pipeline(load_config(overrides=["material.density_kg_m3=9000", "rf.end_closure=magnetic"]),
                 out, stages=fake)
    assert calls[0] == "rf" and "modes" not in calls and "table2" not in calls
    calls.clear()
    run_pipeline(load_config(overrides=["material.density_kg_m3=9000"]), out, stages=fake, force=True)
    assert calls == [st.name for st in STAGES]


def test_stage_receives_only_what_it_declared(tmp_path):
    """Oracle: each stand-in records the config part and the inputs it was handed."""
    out, calls = tmp_path / "out", []
    run_pipeline(load_config(), out, stages=_fake_stages(calls))
    for st in STAGES:
        got = json.loads((out / st.name / f"{st.name}.json").read_text())
        assert got["inputs"] == sorted(st.upstream + st.optional_upstream)
        assert {f"{s}.{k}" if len(st.reads) and f"{s}" not in st.reads else s
                for s, keys in got["of"].items() for k in keys} <= set(st.reads) | set(got["of"])


def test_failed_recompute_keeps_the_old_files(tmp_path):
    """Oracle: temp-folder swap -- a stage that dies mid-way leaves the previous folder, with its
    marker and files, exactly as it was; the rerun of the old config reuses it."""
    out, calls = tmp_path / "out", []
    run_pipeline(load_config(), out, stages=_fake_stages(calls))
    before = {p: p.read_bytes() for p in (out / "rom").iterdir()}
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(load_config(overrides=["rom.modes=2"]), out,
                     stages=_fake_stages(calls, fail={"rom"}))
    assert {p: p.read_bytes() for p in (out / "rom").iterdir()} == before
    calls.clear()
    run_pipeline(load_config(), out, stages=_fake_stages(calls))
    assert calls == []
    assert not list(out.glob(".rom.*"))  # the killed run's temporary folder was removed


def test_recomputed_stage_drops_files_of_the_earlier_config(tmp_path):
    """Oracle: a stage folder holds only what the run that marked it wrote (no stale figures)."""
    out, calls = tmp_path / "out", []
    run_pipeline(load_config(), out, stages=_fake_stages(calls))
    (out / "control" / "old_figure.png").write_bytes(b"from another config")
    run_pipeline(load_config(overrides=["control.gamma=5.0"]), out, stages=_fake_stages(calls))
    assert not (out / "control" / "old_figure.png").exists()
    assert set(json.loads((out / "control" / MARKER).read_text())["files"]) == {"control.json"}


def test_truncated_file_is_detected_and_its_stage_recomputed(small_run, tmp_path):
    """Oracle: the marker's checksums; a real `cavityrom run` process after truncating a file of
    the finished rom stage recomputes rom (saying why), reuses the rest, and gives the same ROM."""
    _, out, _ = small_run
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    target = copy / "rom" / "mid-fixed" / "rom.json"
    good = target.read_text()
    target.write_text(good[: len(good) // 2])
    proc = subprocess.run(_cli(copy), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "stage rom: computing (file mid-fixed/rom.json is damaged" in proc.stderr
    for name in ("geometry", "modes", "table2", "control"):
        assert f"stage {name}: unchanged" in proc.stderr
    assert json.loads(target.read_text())["frequencies_hz"] == json.loads(good)["frequencies_hz"]


def test_two_runs_on_one_folder_never_mix(tmp_path):
    """Oracle: the folder lock -- two real processes started together on one --out with different
    configs: one finishes, the other refuses at once (exit 2, one line) and writes nothing; every
    section of the report is the finisher's."""
    out = tmp_path / "out"
    # a light run (coarse RF mesh, short simulations): the lock is what is tested
    light = ("modes.count=4", "rf.mesh_size_mm=8.0", "rf.wall_mesh_size_mm=2.0",
             "control.duration_s=0.5", "llrf.duration_ms=5")
    procs = {t: subprocess.Popen(_cli(out, f"geometry.wall_thickness_mm={t}", *light),
                                 stderr=subprocess.PIPE, text=True) for t in ("2.8", "3.0")}
    results = {t: (p.wait(timeout=300), p.stderr.read()) for t, p in procs.items()}
    codes = sorted(code for code, _ in results.values())
    assert codes == [0, 2], results
    winner = next(t for t, (code, _) in results.items() if code == 0)
    loser_err = next(err for code, err in results.values() if code == 2)
    assert loser_err.strip().count("\n") == 0 and "is in use by another cavityrom run" in loser_err
    report = (out / "report.md").read_text()
    assert f"wall thickness {float(winner):g} mm" in report
    for rec in ("geometry", "modes", "rom"):
        assert json.loads((out / rec / MARKER).read_text())["digest"] == \
            digests(load_config(overrides=[*SMALL, f"geometry.wall_thickness_mm={winner}",
                                           *light]), STAGES)[rec]


def test_killed_run_leaves_only_trusted_stages(tmp_path):
    """Oracle: a real SIGKILL during the modes stage; finished stages keep valid markers, the
    interrupted one has none, and no temporary file stands under a final name."""
    out = tmp_path / "out"
    proc = subprocess.Popen(_cli(out) + ["--quiet"])
    deadline = time.time() + 120
    while not (out / "geometry" / MARKER).exists() and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    want = digests(load_config(overrides=SMALL), STAGES)
    assert graph.marker_problem(out / "geometry", want["geometry"]) is None
    assert graph.marker_problem(out / "modes", want["modes"]) is not None
    json.loads((out / "geometry" / "geometry.json").read_text())  # complete, parseable
    assert {p.name for p in (out / "geometry").iterdir()} >= \
        {"geometry.json", "mesh.msh", "profile.png", MARKER}


def test_bad_config_stops_before_any_work(tmp_path, capsys):
    """A bad key or an infeasible geometry: exit 2, one line naming the key, nothing written."""
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--set", "geometry.cels=3"]) == 2
    assert main(["run", "--out", str(out), "--set", "geometry.mid_cell.a=40"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("cavityrom run: error: geometry.cels:")
    assert err[-1].startswith("cavityrom run: error: geometry.mid_cell.a:")
    assert not out.exists()
