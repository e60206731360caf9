"""The fleet's output dataset under one fsspec URL: its layout, its tables, atomic writes.

::

    <out>/cycles/vehicle=<id>/day=<YYYY-MM-DD>/<drive>.parquet   one row per monitor cycle
    <out>/events/<drive>.parquet                                   one row per skid-risk event
    <out>/drives/<drive>.parquet                                   one row per drive (written last)
    <out>/report/                                                  report.md + PNGs (--report)

One file per drive and table, named by the drive's id, so a re-run replaces a drive's files and
never duplicates them. Every file is written whole and then renamed into place (an object store
publishes an object whole), so a worker killed mid-drive leaves no half file under a table's name.
"""

from __future__ import annotations

import contextlib
import os
import posixpath
import re
import uuid
from typing import Any

import fsspec
import pyarrow as pa
import pyarrow.parquet as pq

from skid_monitor.io.table import COLUMNS

__all__ = ["CYCLES", "DRIVES", "EVENTS", "Dataset", "cycles_schema", "drives_schema", "events_schema",
           "safe_name"]

CYCLES, EVENTS, DRIVES = "cycles", "events", "drives"
_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-]")

_COUNTS = pa.map_(pa.string(), pa.int64())


def safe_name(text: str) -> str:
    """``text`` as a file or partition name: characters other than A-Z a-z 0-9 _ . - become _."""
    return _UNSAFE.sub("_", text) or "_"


CYCLE_FLAGS = frozenset({"skid_risk", "raw_risk"})  # result-table columns stored as booleans
CYCLE_TEXTS = frozenset({"status", "level", "message", "reason", "phi_source"})  # ... as strings; others: floats


def cycles_schema() -> pa.Schema:
    """The per-cycle table: the drive's id, then the result table's columns (``io.table.COLUMNS``)."""
    def kind(column: str) -> pa.DataType:
        return pa.bool_() if column in CYCLE_FLAGS else pa.string() if column in CYCLE_TEXTS else pa.float64()

    return pa.schema([("drive", pa.string())] + [(c, kind(c)) for c in COLUMNS])


def events_schema() -> pa.Schema:
    """The events table: one row per skid-risk event (io.events), with the lowest φ in use (its σ and
    source), the commonest status and the gate's reason (new columns are appended)."""
    f64 = pa.float64()
    return pa.schema([
        ("vehicle", pa.string()), ("day", pa.string()), ("drive", pa.string()),
        ("start", f64), ("end", f64), ("start_time", pa.timestamp("ms", tz="UTC")), ("duration", f64),
        ("peak_epsilon_z", f64), ("min_margin", f64), ("phi", f64), ("status", pa.string()),
        ("phi_std", f64), ("phi_source", pa.string()), ("reason", pa.string()),
    ])


def drives_schema() -> pa.Schema:
    """The drives table: one row per drive, what it was, what it gave, or why it failed."""
    f64, i64, s = pa.float64(), pa.int64(), pa.string()
    return pa.schema([
        ("drive", s), ("path", s), ("kind", s), ("vehicle", s), ("day", s), ("input_hash", s), ("params_hash", s),
        ("size_bytes", i64), ("status", s), ("reason", s), ("cycles", i64), ("samples", i64), ("events", i64),
        ("skid_risk_cycles", i64), ("distance_km", f64), ("duration_s", f64), ("t_first", f64),
        ("start_time", pa.timestamp("ms", tz="UTC")), ("status_counts", _COUNTS), ("accounting", _COUNTS),
        ("cycles_file", s), ("processing_s", f64), ("version", s),
    ])


class Dataset:
    """The dataset at ``url`` (any fsspec URL: a local path, memory://, s3:// with s3fs, ...)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.fs, self.root = fsspec.core.url_to_fs(url)
        self.root = self.root.rstrip("/") or "/"
        self.local = "file" in (self.fs.protocol if isinstance(self.fs.protocol, tuple) else (self.fs.protocol,))

    def path(self, *parts: str) -> str:
        """The filesystem path of ``parts`` under the root."""
        return posixpath.join(self.root, *parts)

    def cycles_file(self, vehicle: str, day: str, drive: str) -> str:
        """The relative path of a drive's cycles file (hive partitions vehicle=…/day=…)."""
        return posixpath.join(CYCLES, f"vehicle={safe_name(vehicle)}", f"day={day}", f"{drive}.parquet")

    def record_file(self, drive: str) -> str:
        return posixpath.join(DRIVES, f"{drive}.parquet")

    def events_file(self, drive: str) -> str:
        return posixpath.join(EVENTS, f"{drive}.parquet")

    def write(self, rel: str, table: pa.Table) -> None:
        """Write ``table`` as Parquet to ``rel``: whole, then renamed into place."""
        target = self.path(rel)
        folder = posixpath.dirname(target)
        self.fs.makedirs(folder, exist_ok=True)
        if not self.local:  # an object store (and memory://) publishes a file whole on close
            with self.fs.open(target, "wb") as f:
                pq.write_table(table, f)
            return
        name = posixpath.basename(target)
        tmp = posixpath.join(folder, f"_{name}.{uuid.uuid4().hex}.tmp")  # no reader globs *.tmp or _*
        try:
            pq.write_table(table, tmp)
            os.replace(tmp, target)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)

    def remove(self, rel: str) -> None:
        """Delete ``rel`` if it is there."""
        with contextlib.suppress(FileNotFoundError):
            self.fs.rm_file(self.path(rel))

    def files(self, table: str) -> set[str]:
        """The relative paths of the Parquet files of ``table`` (one listing)."""
        base = self.path(table)
        try:
            found = self.fs.find(base)
        except FileNotFoundError:
            return set()
        root = self.root.rstrip("/") + "/"
        out = set()
        for p in found:
            p = "/" + p.lstrip("/") if self.root.startswith("/") and not p.startswith("/") else p
            if p.endswith(".parquet") and not posixpath.basename(p).startswith("_"):
                out.add(p[len(root):] if p.startswith(root) else p)
        return out

    def read_records(self, drives: set[str] | None = None) -> dict[str, dict[str, Any]]:
        """The drives table's rows by drive id (of ``drives`` only, when given)."""
        files = self.files(DRIVES)
        if drives is not None:
            files = {f for f in files if posixpath.basename(f)[: -len(".parquet")] in drives}
        table = self._read(sorted(files), drives_schema())
        return {row["drive"]: row for row in table.to_pylist()}

    def read_table(self, table: str, columns: list[str] | None = None) -> pa.Table:
        """All files of ``table`` as one Arrow table (empty with its schema when there are none)."""
        schema = {CYCLES: cycles_schema(), EVENTS: events_schema(), DRIVES: drives_schema()}[table]
        return self._read(sorted(self.files(table)), schema, columns)

    def _read(self, files: list[str], schema: pa.Schema, columns: list[str] | None = None) -> pa.Table:
        """The Parquet files ``files`` (relative) as one table of ``schema`` (one scan, several threads)."""
        import pyarrow.dataset as pds

        if not files:
            return pa.schema([schema.field(c) for c in columns]).empty_table() if columns else schema.empty_table()
        return pds.dataset([self.path(f) for f in files], format="parquet", filesystem=self.fs,
                           schema=schema).to_table(columns=columns)
