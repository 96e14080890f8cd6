"""The stage graph: every command runs it, the cache it shares, and a new stage in one line.

Oracles: the same stage computed by a single command and by ``cavityrom run`` gives the same
numbers (one way to run a stage); the cache's checksums and its atomic installs (a damaged or
half-written entry is never served); the registry as the one list of stages (a toy stage added
there alone appears in run, the report, --help, the sweep outputs, the checks and the budget).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from baseline import PROSE_KEYS, file_differences  # noqa: E402
from conftest import SMALL_RUN_OVERRIDES as SMALL  # noqa: E402

import cavityrom.registry as registry
from cavityrom import load_config
from cavityrom.cache import Cache
from cavityrom.cli import main
from cavityrom.errors import InputError
from cavityrom.geometry.budget import estimate_work
from cavityrom.pipeline import run_pipeline
from cavityrom.report import Section
from cavityrom.stage import Option, Output, Stage

SETS = [a for s in SMALL for a in ("--set", s)]


def _numbers(a, b, where="", rtol=1e-9, atol=1e-300):
    """Every number of ``a`` against ``b`` (nested JSON), relative ``rtol``.

    A ratio to its own maximum (``b_relative``, ``c_relative``) lives on the scale 1, so a
    round-off entry (1e-14: a node of the mode at the sensor) is compared at ``rtol`` of 1: the
    rom command and ``run`` solve in different processes, with other BLAS threads.
    """
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            if k not in ("config", "provenance", "created_utc", "timings_s", "elapsed_s") \
                    and k not in PROSE_KEYS:   # explanations may quote round-off (|c| = 3e-16)
                _numbers(a[k], b[k], f"{where}.{k}", rtol,
                         rtol if k.endswith("_relative") else atol)
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _numbers(x, y, f"{where}[{i}]", rtol, atol)
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=rtol, abs_tol=atol), (where, a, b)
    else:
        assert a == b, (where, a, b)


def _cli(*args, cache: Path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), CAVITYROM_CACHE=str(cache))
    return subprocess.Popen([sys.executable, "-m", "cavityrom.cli", *args], env=env,
                            stderr=subprocess.PIPE, text=True)


def test_rom_command_equals_run_and_control_reuses_it(small_run, tmp_path, caplog):
    """One way to run a stage: `cavityrom rom --bc mid-fixed` computes its upstream chain as
    `cavityrom run` does, so its rom.json equals run's rom/mid-fixed/rom.json by the baseline
    comparator (1e-6 relative, round-off zeros by their key's scale: the two solve in different
    processes, so only threaded round-off may differ), the detuning row and the loads included;
    `cavityrom control --bc mid-fixed` then reuses every upstream stage from the cache (the log
    says so) and reports the Hz figures of run's design.json."""
    _, run_out, _ = small_run
    a = tmp_path / "A"
    assert main(["rom", "--bc", "mid-fixed", *SETS, "--out", str(a), "--quiet"]) == 0
    mine = json.loads((a / "rom.json").read_text())
    assert mine["c_detuning_hz_per_unit"] is not None and mine["b_lorentz"] is not None
    assert file_differences(run_out / "rom" / "mid-fixed" / "rom.json", a / "rom.json") == []
    caplog.set_level("INFO", logger="cavityrom")
    c = tmp_path / "C"
    assert main(["control", "--bc", "mid-fixed", *SETS, "--out", str(c)]) == 0
    assert "reused from the cache" in caplog.text
    for name in ("geometry", "modes", "rf", "detuning", "rom"):
        assert f"stage {name}: unchanged" in caplog.text
    mine = json.loads((c / "design.json").read_text())
    theirs = json.loads((run_out / "control" / "design.json").read_text())
    assert mine.get("detuning_hz") is not None
    _numbers(mine["detuning_hz"], theirs["detuning_hz"], "detuning_hz", rtol=1e-9)


def test_python_and_cli_refuse_the_same_observer_poles(tmp_path):
    """Checks iterate the registry: `cr.run_pipeline` refuses one observer pole pair for a
    three-mode ROM with the CLI's InputError, before any folder is made."""
    cfg = load_config(overrides=[*SMALL, "control.observer_poles=[[-100, 1000]]"])
    with pytest.raises(InputError) as err:
        run_pipeline(cfg, tmp_path / "out")
    assert err.value.parameter == "control.observer_poles" and not (tmp_path / "out").exists()
    assert main(["run", *SETS, "--set", "control.observer_poles=[[-100, 1000]]",
                 "--out", str(tmp_path / "cli")]) == 2
    assert not (tmp_path / "cli").exists()


TUBE = ["--set", "geometry.cells=0", "--set", "mesh.size_mm=3.0", "--set", "modes.count=2",
        "--set", "modes.harmonics=[0]"]


def test_cache_survives_kill_and_concurrent_processes_and_recomputes_damage(tmp_path):
    """Oracles: atomic installs and checksums. A `cavityrom modes` killed (SIGKILL) while it
    writes its entry leaves no entry; two processes started together on one cache both succeed
    with one entry and the same files; a damaged entry is recomputed, not served."""
    cache = tmp_path / "cache"
    proc = _cli("modes", *TUBE, "--out", str(tmp_path / "killed"), "--quiet", cache=cache)
    deadline = time.time() + 120
    while time.time() < deadline and not list(cache.glob(".modes-*.new-*")):
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not list(cache.glob("modes-*"))          # nothing half-written under a final name
    procs = [_cli("modes", *TUBE, "--out", str(tmp_path / f"out{i}"), "--quiet", cache=cache)
             for i in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0], [p.stderr.read() for p in procs]
    entries = list(cache.glob("modes-*"))
    assert len(entries) == 1 and not list(cache.glob(".modes-*.new-*"))
    assert (tmp_path / "out0" / "modes.json").read_bytes() == (tmp_path / "out1" / "modes.json").read_bytes()
    # damage the entry: the next command recomputes it (and says why)
    (entries[0] / "modes.json").write_text("{}")
    proc = _cli("modes", *TUBE, "--out", str(tmp_path / "again"), cache=cache)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and "damaged" in err
    def modes(out):   # the recomputed entry: the same modes (its timings are its own)
        return json.loads((tmp_path / out / "modes.json").read_text())["modes"]

    _numbers(modes("again"), modes("out0"), rtol=1e-9)
    info = Cache(cache).info()
    assert info["stages"] == {"geometry": 1, "modes": 1}
    assert Cache(cache).clear() == 2 and Cache(cache).info()["entries"] == 0


def test_cache_command_and_no_cache(tmp_path, capsys):
    """`cavityrom cache info` reports what `--cache DIR` holds; `--no-cache` writes none."""
    cache = tmp_path / "cache"
    assert main(["geometry", *TUBE, "--out", str(tmp_path / "g"), "--cache", str(cache), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["cache", "info", "--cache", str(cache)]) == 0
    assert json.loads(capsys.readouterr().out)["stages"] == {"geometry": 1}
    assert main(["geometry", *TUBE, "--out", str(tmp_path / "h"), "--no-cache", "--quiet"]) == 0
    assert (tmp_path / "h" / "mesh.msh").is_file()
    assert main(["geometry", "--cache", str(tmp_path / "h" / "mesh.msh" / "x"), "--out",
                 str(tmp_path / "i")]) == 2


# ------------------------------------------------------------------------ a new stage, one line
TOY_CHECKS: list[dict] = []


def _toy_compute(inputs, part, options):
    return {"cells_times_factor": part.geometry.cells * options["factor"],
            "mass_kg": inputs["geometry"].mass_kg}


def _toy_save(artifact, folder, options):
    (folder / "toy.json").write_text(json.dumps(artifact))


def _toy_check(config, options):
    TOY_CHECKS.append(dict(options))
    if options.get("factor", 1) > 100:
        raise InputError("--factor", f"must be at most 100, got {options['factor']}")


def _toy_estimate(config, options):
    est = estimate_work(config, label="toy")
    return dataclasses.replace(est, time_s=1e9 if options["factor"] == 99 else 0.1)


TOY = Stage(name="toy", title="Toy", reads=("geometry.cells",), upstream=("geometry",),
            compute=_toy_compute, save=_toy_save,
            load=lambda folder, inputs: json.loads((folder / "toy.json").read_text()),
            report=lambda artifact, folder: [Section("Toy stage", f"toy says {artifact['cells_times_factor']}")],
            check=_toy_check, estimate=_toy_estimate, command="toy", help="a toy stage",
            options=(Option("factor", "multiplies the cells", type=int, default=3),),
            outputs=(Output("toy", {"toy": {}}, lambda a, c: {"toy_number": a["toy"]["cells_times_factor"]},
                            "the toy number"),))


def test_a_new_stage_costs_one_registry_line(small_run, tmp_path, monkeypatch, capsys):
    """Oracle: the registry as the one list of stages. A toy stage added to it, and nowhere else,
    runs in `cavityrom run` (the others reused), has its report section, its command in --help
    with its option, its sweep output, its check (run before any work) and its budget."""
    monkeypatch.setattr(registry, "STAGES", registry.STAGES + (TOY,))
    _, run_out, _ = small_run
    out = tmp_path / "out"
    shutil.copytree(run_out, out)
    cfg = load_config(overrides=SMALL)
    TOY_CHECKS.clear()
    result = run_pipeline(cfg, out)
    assert TOY_CHECKS == [{"factor": 3}]
    assert {r.name for r in result.records if not r.reused} == {"toy"}
    assert json.loads((out / "toy" / "toy.json").read_text())["cells_times_factor"] == 3
    assert "toy says 3" in (out / "report.md").read_text()
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "toy" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["toy", "--help"])
    assert "--factor" in capsys.readouterr().out
    assert main(["toy", *SETS, "--factor", "5", "--out", str(tmp_path / "t"), "--quiet"]) == 0
    assert json.loads((tmp_path / "t" / "toy.json").read_text())["cells_times_factor"] == 5
    assert main(["toy", *SETS, "--factor", "500", "--out", str(tmp_path / "u")]) == 2
    assert "--factor" in capsys.readouterr().err and not (tmp_path / "u").exists()
    assert main(["toy", *SETS, "--factor", "99", "--out", str(tmp_path / "v")]) == 2
    assert "time budget" in capsys.readouterr().err and not (tmp_path / "v").exists()
    from cavityrom.sweep.outputs import OUTPUTS, stages_needed
    from cavityrom.sweep.task import evaluate

    assert "toy" in OUTPUTS and stages_needed(["toy"]) == ("geometry", "toy")
    row = evaluate(cfg.to_dict(), ["toy"])
    assert row["outputs"] == {"toy_number": 3}
