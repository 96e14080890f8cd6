""":func:`run_sweep`: validate every point, skip the done ones, run the rest on Dask, summarise.

Order of work: the spec and every point's config are checked (:func:`~cavityrom.sweep.points.prepare`)
and the cluster is reached before anything is written; then, under a lock on ``out``, the done
samples are found (``DIR/samples/<hash>.json``), the others run as Dask tasks whose rows are
written as they finish and merged into ``DIR/sweep.csv`` every few seconds and at the end; last
come ``summary.md``/``summary.json`` and the figures.

Example (a script; it starts a two-worker LocalCluster of spawned processes, hence the guard)::

    from cavityrom import load_config
    from cavityrom.sweep import SweepSpec, parse_vary, run_sweep
    if __name__ == "__main__":
        spec = SweepSpec(axes=(parse_vary("geometry.wall_thickness_mm=2.6:3.0:5"),))
        result = run_sweep(spec, load_config(), "out/sweep", workers=2)
        result.column("f_longitudinal_free-free_hz")
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import write_json, write_text
from ..config import Config
from ..errors import InputError
from ..outdir import check_out_dir, output_lock
from ..stage import source_digest
from .points import SamplePoint, prepare
from .spec import SweepSpec
from .store import ResultsStore
from .summary import SweepSummary, analyse, summary_markdown

__all__ = ["SweepResult", "run_sweep", "MERGE_EVERY_S"]

logger = logging.getLogger(__name__)

#: seconds between merges of sweep.csv while samples stream in
MERGE_EVERY_S = 3.0


@dataclass
class SweepResult:
    """A finished sweep: the points, their records (hash -> record), what ran, the summary."""

    spec: SweepSpec
    points: list[SamplePoint]
    records: dict[str, dict[str, Any]]
    skipped: int
    computed: int
    summary: SweepSummary
    out: Path

    def column(self, name: str) -> list[Any]:
        """One column (a varied key or an output) over the points, in spec order."""
        if name in self.spec.keys:
            return [p.values[name] for p in self.points]
        return [self.records[p.hash]["outputs"].get(name) for p in self.points]


def run_sweep(spec: SweepSpec, base: Config, out: str | Path, workers: int | None = None,
              scheduler: str | None = None, retries: int = 2, figures: bool = True,
              method: str = "full", rb_tolerance: float | None = None,
              model: Any = None) -> SweepResult:
    """Run the sweep ``spec`` over the config ``base`` into ``out``.

    Parameters
    ----------
    spec : SweepSpec
        Its ``outputs`` name the outputs (empty: the default set).
    base : Config
        The config whose keys the spec varies.
    out : str or Path
        Results folder (``sweep.csv``, ``summary.md``, figures, ``samples/``).
    workers : int, optional
        LocalCluster workers (default: the core count); ignored with ``scheduler``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler.
    retries : int
        Reruns of a task that raised (a dead worker's tasks are rerun by the scheduler anyway).
    figures : bool
        Write the figures.
    method : {"full", "reduced"}
        ``full``: every sample a full FE solve on its own Gmsh mesh. ``reduced``: every sample
        from one certified reduced-basis model of the spec's box
        (:mod:`cavityrom.sweep.reduced`), each row with its method and error estimate.
    rb_tolerance : float, optional
        Relative frequency error of the reduced method (default
        :data:`cavityrom.rb.DEFAULT_TOLERANCE`).
    model : ReducedModel, optional
        A reduced model already built for this box (:func:`cavityrom.sweep.reduced_model`).

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        A bad spec or point, an unreachable scheduler, ``out`` in use (nothing written then).
    """
    from .outputs import check_outputs
    from .task import evaluate

    out = check_out_dir(out)
    outputs = check_outputs(spec.outputs)
    spec = SweepSpec(spec.axes, spec.distributions, spec.samples, spec.seed, spec.latin_hypercube,
                     outputs)
    from .engine import check_scheduler_address, check_workers

    workers = check_workers(workers)
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise InputError("--retries", f"must be an integer >= 0, got {retries!r}")
    from .reduced import check_method, check_reduced_spec

    method = check_method(method)
    how: dict[str, Any] = {"method": method}
    if method == "reduced":
        from ..rb import DEFAULT_TOLERANCE, check_tolerance

        how["tolerance"] = check_tolerance(DEFAULT_TOLERANCE if rb_tolerance is None
                                           else rb_tolerance)
        check_reduced_spec(spec, base)
    elif rb_tolerance is not None:
        raise InputError("--rb-tolerance", "applies to --method reduced only")
    points = prepare(spec, base, outputs, how)
    logger.info("sweep: %s; outputs %s; every point checked", spec.describe(), ", ".join(outputs))
    if scheduler is not None:
        from .engine import check_scheduler

        check_scheduler(scheduler)  # fail before the lock file is written
    store = ResultsStore(out)
    with output_lock(out):
        if (partial := store.discard_partial()):
            logger.info("sweep: removed %d half-written sample file(s) of a killed run", partial)
        records = {p.hash: r for p in points if (r := store.load(p)) is not None}
        todo = [p for p in points if p.hash not in records]
        write_json(out / "sweep.json", {"schema": "cavityrom.sweep/1", "spec": spec.to_dict(),
                                        "code": source_digest(), "base_config": base.to_dict(),
                                        "points": [{"index": p.index, "values": p.values,
                                                    "hash": p.hash} for p in points]})
        logger.info("sweep: %d of %d samples already done (skipped), %d to run",
                    len(records), len(points), len(todo))
        if todo:
            if method == "reduced":
                from .reduced import evaluate_reduced, reduced_model

                if model is None:
                    logger.info("sweep: building the reduced model of the box (tolerance %.1e)",
                                how["tolerance"])
                    model = reduced_model(spec, base, how["tolerance"])
                _run(todo, points, spec, store, records, workers, scheduler, retries,
                     evaluate_reduced, shared=model)
            else:
                _run(todo, points, spec, store, records, workers, scheduler, retries, evaluate)
        store.merge(points, spec.keys, records)
        summary = analyse(spec, points, records)
        figs = []
        if figures:
            from .figures import write_figures

            figs = write_figures(summary, out)
        write_json(out / "summary.json", summary.to_dict())
        write_text(out / "summary.md", summary_markdown(summary, figs))
    logger.info("sweep: %d samples computed, %d skipped; results in %s", len(todo), len(records) - len(todo),
                out / "sweep.csv")
    return SweepResult(spec, points, records, len(points) - len(todo), len(todo), summary, out)


def _run(todo, points, spec, store, records, workers, scheduler, retries, evaluate,
         shared: Any = None) -> None:
    """Run the samples ``todo`` as Dask tasks of ``evaluate``; ``shared`` (a reduced model) is
    scattered to every worker once and passed to each task as its first argument."""
    from .engine import connect, run_tasks

    by_hash = {p.hash: p for p in todo}
    code = source_digest()
    last = [time.perf_counter()]

    def on_result(key: str, row: dict[str, Any]) -> None:
        if row["code"] != code:
            raise InputError("--scheduler", f"worker {row['worker']} runs other cavityrom code "
                                            f"(source {row['code']}, here {code}); start the "
                                            "workers from the same installation")
        if row.get("error"):
            logger.warning("sweep: %s failed: %s", by_hash[key].describe(), row["error"])
        records[key] = store.write(by_hash[key], row)
        if time.perf_counter() - last[0] > MERGE_EVERY_S:
            store.merge(points, spec.keys, records)
            last[0] = time.perf_counter()

    with connect(workers, scheduler) as client:
        head: tuple = ()
        if shared is not None:
            head = (client.scatter(shared, broadcast=True, hash=False),)
        tasks = [(p.hash, (*head, p.config.to_dict(), list(spec.outputs))) for p in todo]
        run_tasks(client, evaluate, tasks, on_result, retries=retries,
                  skipped=len(points) - len(todo))
