"""The results folder of a sweep: one JSON file per finished sample, merged into ``sweep.csv``.

``DIR/samples/<hash>.json`` holds one sample's varied values, outputs and provenance, written
atomically when the sample finishes; its name is the sample's content hash
(:func:`cavityrom.sweep.points.point_hash`), so a rerun finds the samples already done, a sample
finished twice (a task rerun after a worker died) is one file, and a refined spec reuses the points
it shares with an earlier one. ``DIR/sweep.csv`` is merged from the files of the current spec's
points only: one row per point in spec order, the varied keys first, then the output columns.
Floats are written with ``repr`` (round-trip exact); an empty cell is a missing value.
A temporary file of :func:`cavityrom._io.atomic_path` (``.<hash>.*.tmp.json``) is a sample being
written, or the remains of a run killed while writing one; :meth:`ResultsStore.discard_partial`
removes the remains.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._io import partial_files, write_json, write_text
from .points import SamplePoint

__all__ = ["ResultsStore", "SAMPLE_SCHEMA", "csv_rows"]

SAMPLE_SCHEMA = "cavityrom.sweep-sample/1"


class ResultsStore:
    """Sample files under ``out/samples`` and the merged ``out/sweep.csv``."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.samples = self.out / "samples"

    def path(self, point: SamplePoint) -> Path:
        return self.samples / f"{point.hash}.json"

    def finished(self) -> list[Path]:
        """The files of finished samples (any spec), sorted; partial writes are not among them."""
        partial = set(partial_files(self.samples, ".json"))
        return sorted(p for p in self.samples.glob("*.json") if p not in partial) \
            if self.samples.is_dir() else []

    def discard_partial(self) -> int:
        """Remove what a killed run left half-written; returns how many files. Call it only under
        :func:`~cavityrom.outdir.output_lock`, which guarantees no live writer."""
        partial = partial_files(self.samples, ".json")
        for path in partial:
            path.unlink(missing_ok=True)
        return len(partial)

    def load(self, point: SamplePoint) -> dict[str, Any] | None:
        """The record of ``point`` if it is done (a damaged file counts as not done)."""
        path = self.path(point)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(data, dict) or data.get("schema") != SAMPLE_SCHEMA \
                or data.get("hash") != point.hash or not isinstance(data.get("outputs"), dict):
            return None
        return data

    def write(self, point: SamplePoint, row: dict[str, Any]) -> dict[str, Any]:
        """Write the record of a finished sample atomically; returns it."""
        record = {"schema": SAMPLE_SCHEMA, "hash": point.hash, "index": point.index,
                  "values": point.values, "outputs": row["outputs"], "error": row.get("error"),
                  "code": row["code"], "elapsed_s": row["elapsed_s"],
                  "mesh_reused": row["mesh_reused"], "worker": row["worker"],
                  "method": row.get("method", "full"),
                  "error_estimate": row.get("error_estimate"),
                  "config": point.config.to_dict()}
        write_json(self.path(point), record)
        return record

    def merge(self, points: Sequence[SamplePoint], keys: Sequence[str],
              records: dict[str, dict[str, Any]]) -> Path:
        """Write ``sweep.csv`` from the records of ``points`` that are done (spec order)."""
        header, rows = csv_rows(points, keys, records)
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)
        return write_text(self.out / "sweep.csv", buf.getvalue())


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return json.dumps(value)
    return str(value)


def csv_rows(points: Sequence[SamplePoint], keys: Sequence[str],
             records: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of ``sweep.csv``: ``sample``, the varied keys, the output columns (in
    order of first appearance), ``method`` (full or reduced) and ``rb_error_estimate`` (the
    largest relative frequency error estimate of a reduced row), ``error``, ``hash``."""
    columns: dict[str, None] = {}
    done = [p for p in points if p.hash in records]
    for p in done:
        columns.update(dict.fromkeys(records[p.hash]["outputs"]))
    header = ["sample", *keys, *columns, "method", "rb_error_estimate", "error", "hash"]
    rows = [[str(p.index), *(_cell(p.values[k]) for k in keys),
             *(_cell(records[p.hash]["outputs"].get(c)) for c in columns),
             _cell(records[p.hash].get("method", "full")),
             _cell(records[p.hash].get("error_estimate")),
             _cell(records[p.hash].get("error")), p.hash] for p in done]
    return header, rows
