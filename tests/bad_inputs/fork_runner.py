"""Run many command lines of the real CLI from one interpreter: import once, fork per case.

Usage (by tests/test_bad_inputs.py): ``python fork_runner.py JOBS.json RESULTS.json``, where
JOBS.json is a list of ``{"name", "args", "cwd", "stdout", "stderr"}``. Each case runs in a
child forked from a process that has already imported every command's module, so a case costs
only its own work; the child's exit code and its own CPU time (``os.wait4``: user + system time
of the child alone, so imports and other cases do not count) go into RESULTS.json. At most two
children run at once (the machine's cores).
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import time


def _child(job: dict) -> None:
    out = os.open(job["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    err = os.open(job["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(out, 1)
    os.dup2(err, 2)
    sys.stdout = os.fdopen(1, "w", buffering=1)
    sys.stderr = os.fdopen(2, "w", buffering=1)
    os.chdir(job["cwd"])
    code = 1
    try:
        from cavityrom.cli import main

        code = main(job["args"])
    except SystemExit as exc:  # argparse
        code = exc.code if isinstance(exc.code, int) else 2
    except BaseException:  # noqa: BLE001 - reported as the CLI would: a traceback on stderr
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def main(jobs_path: str, results_path: str, parallel: int = 2) -> None:
    from cavityrom.cli import COMMANDS

    for module, _ in COMMANDS.values():   # every command's imports, once, before the forks
        importlib.import_module(module)
    for module in ("cavityrom.registry", "cavityrom.graph"):   # the stage commands' too
        importlib.import_module(module)
    jobs = json.loads(open(jobs_path, encoding="utf-8").read())
    results, running, pending = {}, {}, list(jobs)
    while pending or running:
        while pending and len(running) < parallel:
            job = pending.pop(0)
            pid = os.fork()
            if pid == 0:
                _child(job)
            running[pid] = (job, time.perf_counter())
        pid, status, usage = os.wait4(-1, 0)
        job, start = running.pop(pid)
        results[job["name"]] = {"rc": os.waitstatus_to_exitcode(status),
                                "cpu_seconds": usage.ru_utime + usage.ru_stime,
                                "seconds": time.perf_counter() - start}
    with open(results_path, "w", encoding="utf-8") as fh:
        json.dump(results, fh)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
