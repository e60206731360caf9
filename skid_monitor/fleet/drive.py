"""One drive on a worker: read it (``io.drive.run_drive`` of ``fleet.sources.open_source``), write its cycles,
events and record.

:func:`run_drive` is the task the fleet schedules. It never raises for a drive's own fault: a drive
that cannot be read is recorded as ``failed`` with its one-line reason. The record is written
last, so a drive whose worker died before the end has no record and runs again.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import posixpath
import shutil
import tempfile
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any

from skid_monitor.core.result import CycleResult
from skid_monitor.errors import UserError
from skid_monitor.fleet.dataset import Dataset, cycles_schema, drives_schema, events_schema
from skid_monitor.fleet.manifest import Drive, drive_kind
from skid_monitor.io.events import Event
from skid_monitor.io.table import COLUMNS

__all__ = ["CHUNK", "FORMAT", "Job", "drive_id", "hash_input", "params_hash", "run_drive"]

CHUNK = 1 << 20  # bytes per read when hashing
FORMAT = "2"  # the dataset's layout: a change reruns every drive (2: phi_std, phi_source; events' reason)
MAX_DT = 1.0  # s: a gap between cycles longer than this adds no distance


@dataclass(frozen=True)
class Job:
    """What a worker needs for one drive (plain data: it is pickled to the worker)."""

    drive: Drive
    drive_id: str
    out: str  # the dataset's URL
    input_hash: str
    params_hash: str
    size_bytes: int
    previous: tuple[str, ...] = ()  # files of the drive's earlier record, removed when they change


def drive_id(url: str) -> str:
    """A drive's id: its file name (safe characters) and a hash of its full URL (stable across runs)."""
    from skid_monitor.fleet.dataset import safe_name

    name = posixpath.basename(url.rstrip("/"))
    stem = name.rsplit(".", 1)[0] if "." in name else name
    return f"{safe_name(stem)[:60]}-{hashlib.sha1(url.encode()).hexdigest()[:10]}"


def hash_input(url: str) -> tuple[str, int]:
    """(sha256 of the bytes, size in bytes) of a file, or of a folder's files (names and bytes, sorted);
    read in chunks, through fsspec."""
    import fsspec

    fs, path = fsspec.core.url_to_fs(url)
    h = hashlib.sha256()
    size = 0
    if fs.isdir(path):
        files = sorted(fs.find(path))
        for f in files:
            h.update(posixpath.relpath(f, path).encode() + b"\0")
    else:
        files = [path]
    for f in files:
        with fs.open(f, "rb") as stream:
            while chunk := stream.read(CHUNK):
                h.update(chunk)
                size += len(chunk)
    return h.hexdigest(), size


def _file_hash(path: str, cache: dict[str, str]) -> str:
    if path not in cache:
        try:
            cache[path] = hash_input(path)[0]
        except FileNotFoundError:
            cache[path] = "missing"
    return cache[path]


def params_hash(d: Drive, cache: dict[str, str] | None = None) -> str:
    """A hash of how the drive is read: the options, the bytes of its DBC, signal map and parameter
    file, the package version and the dataset format. ``cache``: file → hash, shared by the drives."""
    import json

    from skid_monitor import __version__

    cache = {} if cache is None else cache
    cfg: dict[str, Any] = {**d.config(), "version": __version__, "format": FORMAT}
    for key in ("dbc", "signals", "params"):
        if cfg[key]:
            cfg[key + "_hash"] = _file_hash(cfg[key], cache)
    return hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()


@contextmanager
def _local_copy(url: str) -> Iterator[tuple[str, bool]]:
    """(a local path of the drive, is a folder): the file itself, or a temporary copy of a remote one."""
    import fsspec

    fs, path = fsspec.core.url_to_fs(url)
    is_dir = fs.isdir(path)
    protocols = fs.protocol if isinstance(fs.protocol, tuple) else (fs.protocol,)
    if "file" in protocols:
        yield path, is_dir
        return
    tmp = tempfile.mkdtemp(prefix="skid-fleet-")
    try:
        local = os.path.join(tmp, posixpath.basename(path.rstrip("/")))
        fs.get(path, local, recursive=is_dir)
        yield local, is_dir
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


_SETUPS: dict[tuple[Any, ...], Any] = {}  # per worker process: a CAN setup is resolved once per configuration


def _can_setup(d: Drive) -> Any:
    """The drive's CanSetup (can.config.resolve), reused while its files are unchanged."""
    from skid_monitor.can.config import resolve

    files = tuple(os.stat(f).st_mtime_ns if f and os.path.exists(f) else 0 for f in (d.dbc, d.signals, d.params))
    key = (d.profile, d.dbc, d.signals, d.params, d.phi, files)
    if key not in _SETUPS:
        overrides = {"phi": d.phi} if d.phi is not None else {}
        _SETUPS[key] = resolve(d.profile, d.dbc, d.signals, d.params or None, overrides)
    return _SETUPS[key]


def _run(d: Drive, path: str, kind: str) -> tuple[list[CycleResult], list[Event], dict[str, int], int]:
    """The drive through ``io.drive.run_drive`` from ``fleet.sources.open_source``: a CAN log, a bag of
    input topics, or (with a CAN setup) a bag of CAN frames; (results, events, accounting, samples)."""
    from skid_monitor.core.params import defaults, validate
    from skid_monitor.fleet.sources import open_source
    from skid_monitor.io.drive import EventSink, ResultsSink, run_drive
    from skid_monitor.io.param_files import load_params_file

    params = None
    if kind == "bag":
        params = defaults()
        if d.params:
            params = load_params_file(d.params, base=params)
        if d.phi is not None:
            params = validate({"phi": d.phi}, params)
    with_can = kind == "can" or bool(d.profile or d.dbc)  # a bag of CAN frames is read as canlog reads it
    with open_source(path, params, (lambda: _can_setup(d)) if with_can else None) as source:
        kept, evts = ResultsSink(), EventSink()
        report = run_drive(source, [kept, evts], progress=False)
    if report.interrupted:
        raise KeyboardInterrupt
    return kept.results, evts.events, report.accounting, report.samples


def _distance_km(results: Sequence[CycleResult]) -> float:
    """km driven: V integrated over the cycles (gaps longer than MAX_DT and non-finite V add nothing)."""
    total = 0.0
    for a, b in itertools.pairwise(results):
        dt = b.t - a.t
        if 0.0 < dt <= MAX_DT and math.isfinite(a.v_x):
            total += abs(a.v_x) * dt
    return total / 1000.0


def _day(t: float) -> str:
    """The UTC date of an epoch time in s (a log stamped from 0 lands on 1970-01-01)."""
    return datetime.fromtimestamp(t, timezone.utc).strftime("%Y-%m-%d")


def _time(t: float) -> datetime | None:
    return datetime.fromtimestamp(t, timezone.utc) if math.isfinite(t) else None


def _event_rows(results: Sequence[CycleResult], evts: Sequence[Event], vehicle: str, day: str,
                drive: str) -> list[dict[str, Any]]:
    """One row per event, with the lowest φ of its cycles (σ and source of the first cycle that had it),
    the commonest status and the gate's reason (the k-th run of flagged cycles is the k-th event, as
    io.events builds them)."""
    runs: list[list[CycleResult]] = []
    prev = False
    for r in results:
        if r.skid_risk:
            if not prev:
                runs.append([])
            runs[-1].append(r)
        prev = r.skid_risk
    rows = []
    for e, cyc in zip(evts, runs, strict=True):
        low = min(cyc, key=lambda r: r.phi)
        rows.append({
            "vehicle": vehicle, "day": day, "drive": drive, "start": e.start, "end": e.end,
            "start_time": _time(e.start), "duration": e.duration, "peak_epsilon_z": e.peak_epsilon_z,
            "min_margin": e.min_margin, "phi": low.phi,
            "status": Counter(r.status for r in cyc).most_common(1)[0][0],
            "phi_std": low.phi_std, "phi_source": low.phi_source, "reason": e.reason,
        })
    return rows


def _cycles_table(results: Sequence[CycleResult], drive: str) -> Any:
    import pyarrow as pa

    cols: dict[str, list[Any]] = {name: [getattr(r, name) for r in results] for name in COLUMNS}
    cols["level"] = [r.level.name for r in results]
    cols["drive"] = [drive] * len(results)
    return pa.table(cols, schema=cycles_schema())


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    if isinstance(exc, UserError):
        return first or type(exc).__name__
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def run_drive(job: Job) -> dict[str, Any]:
    """Run one drive and write its files under ``job.out``; returns its drives-table row."""
    import pyarrow as pa

    from skid_monitor import __version__

    d = job.drive
    ds = Dataset(job.out)
    started = time.perf_counter()
    record: dict[str, Any] = {name: None for name in drives_schema().names}
    record.update(drive=job.drive_id, path=d.path, vehicle=d.vehicle or "unknown", input_hash=job.input_hash,
                  params_hash=job.params_hash, size_bytes=job.size_bytes, reason="", version=__version__,
                  status_counts={}, accounting={}, cycles=0, samples=0, events=0, skid_risk_cycles=0)
    written: list[str] = []
    names = [d.path]  # how messages may name the drive (its URL, its local copy)
    try:
        with _local_copy(d.path) as (path, is_dir):
            names.append(path)
            kind = record["kind"] = drive_kind(d.path, is_dir)
            results, evts, counts, n_samples = _run(d, path, kind)
        if not results:
            raise UserError("no monitor cycles: no input of it gave a monitor sample")
        day = _day(results[0].t)
        record.update(
            day=day, status="ok", cycles=len(results), samples=n_samples, events=len(evts),
            skid_risk_cycles=sum(r.skid_risk for r in results), distance_km=_distance_km(results),
            duration_s=results[-1].t - results[0].t, t_first=results[0].t, start_time=_time(results[0].t),
            status_counts=dict(Counter(r.status for r in results)), accounting=counts)
        cycles_rel = ds.cycles_file(record["vehicle"], day, job.drive_id)
        ds.write(cycles_rel, _cycles_table(results, job.drive_id))
        written.append(cycles_rel)
        rows = _event_rows(results, evts, record["vehicle"], day, job.drive_id)
        ds.write(ds.events_file(job.drive_id), pa.Table.from_pylist(rows, schema=events_schema()))
        written.append(ds.events_file(job.drive_id))
        record["cycles_file"] = cycles_rel
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # the drive's fault (or a bug): recorded with its reason, the fleet goes on
        reason = _one_line(exc)
        for name in names:  # the drives table names the drive in its own column
            reason = reason.removeprefix(f"{name}: ")
        record.update(status="failed", reason=reason)
        ds.remove(ds.events_file(job.drive_id))
    for old in job.previous:  # an earlier run's files that this one did not replace (vehicle/day moved)
        if old and old not in written and old != ds.events_file(job.drive_id):
            ds.remove(old)
    record["processing_s"] = time.perf_counter() - started
    ds.write(ds.record_file(job.drive_id), pa.Table.from_pylist([record], schema=drives_schema()))
    return record
