"""A fleet run: plan (hash every input, skip what is done), schedule the rest on Dask, sum up.

The plan runs in the calling process and starts no cluster: a re-run of an unchanged fleet hashes
the inputs, finds every drive's record with the same input and parameters hashes and its files
present, and writes nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from skid_monitor.errors import UserError
from skid_monitor.fleet.dataset import Dataset, drives_schema
from skid_monitor.fleet.drive import Job, drive_id, hash_input, params_hash, run_drive
from skid_monitor.fleet.manifest import Drive

__all__ = ["FleetRun", "build_fleet", "plan"]


@dataclass
class FleetRun:
    """What a fleet run did: the jobs it ran, the drives it skipped, every drive's record."""

    out: str
    ran: list[str] = field(default_factory=list)  # drive ids
    skipped: list[str] = field(default_factory=list)
    records: dict[str, dict[str, Any]] = field(default_factory=dict)  # drive id → drives-table row
    dashboard: str = ""

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.records.values() if r["status"] != "ok"]

    def lines(self) -> list[str]:
        recs = self.records.values()
        ok = [r for r in recs if r["status"] == "ok"]
        km = sum(r["distance_km"] or 0.0 for r in ok)
        out = [f"fleet {self.out}: {len(self.records)} drives: ran {len(self.ran)}, skipped {len(self.skipped)} "
               f"(unchanged), {len(ok)} ok, {len(self.failed)} failed",
               f"  {sum(r['cycles'] or 0 for r in ok)} cycles, {km:.1f} km, "
               f"{sum(r['events'] or 0 for r in ok)} skid-risk events, "
               f"{len({r['vehicle'] for r in ok})} vehicle(s)"]
        for r in self.failed:
            reason = r["reason"] if r["reason"].startswith(r["path"]) else f"{r['path']}: {r['reason']}"
            out.append(f"  failed: {reason}")
        return out


def plan(drives: Sequence[Drive], out: str, *, retry_failed: bool = False) -> tuple[list[Job], FleetRun]:
    """The jobs to run (changed, new, or without their files) and the run with the skipped ones."""
    ds = Dataset(out)
    ids = [drive_id(d.path) for d in drives]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise UserError(f"the same drive is listed twice: {', '.join(sorted(dup))}")
    old = ds.read_records(set(ids))
    present = ds.files("cycles") | ds.files("events")
    cache: dict[str, str] = {}
    run = FleetRun(out)
    jobs: list[Job] = []
    for d, i in zip(drives, ids, strict=True):
        h, size = hash_input(d.path)
        p = params_hash(d, cache)
        rec = old.get(i)
        key = (h, p, d.vehicle or "unknown")
        if rec is not None and (rec["input_hash"], rec["params_hash"], rec["vehicle"]) == key:
            done = rec["status"] == "ok" and rec["cycles_file"] in present and ds.events_file(i) in present
            if done or (rec["status"] != "ok" and not retry_failed):
                run.skipped.append(i)
                run.records[i] = rec
                continue
        previous = (rec["cycles_file"] or "",) if rec is not None else ()
        jobs.append(Job(d, i, out, h, size_bytes=size, params_hash=p, previous=previous))
    return jobs, run


def _check_configs(jobs: Sequence[Job]) -> list[str]:
    """Resolve each distinct CAN configuration once before any work: a mistake in the options is one
    line now, not a failure per drive. Returns the warnings."""
    from skid_monitor.fleet.drive import _can_setup

    warnings: list[str] = []
    seen: set[tuple[Any, ...]] = set()
    for j in jobs:
        d = j.drive
        key = (d.profile, d.dbc, d.signals, d.params, d.phi)
        if key in seen or not (d.profile or d.dbc or d.signals or d.path.lower().endswith(
                (".asc", ".blf", ".log", ".trc", ".csv", ".mf4"))):
            continue
        seen.add(key)
        setup = _can_setup(d)
        warnings += [w for w in setup.warnings if w not in warnings]
    return warnings


def _lost(job: Job, exc: BaseException) -> dict[str, Any]:
    """The record of a drive whose task did not come back (its worker died every time it ran it)."""
    import pyarrow as pa

    rec: dict[str, Any] = {name: None for name in drives_schema().names}
    rec.update(drive=job.drive_id, path=job.drive.path, vehicle=job.drive.vehicle, input_hash=job.input_hash,
               params_hash=job.params_hash, size_bytes=job.size_bytes, status="failed",
               reason=f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": "),
               status_counts={}, accounting={}, cycles=0, samples=0, events=0, skid_risk_cycles=0)
    ds = Dataset(job.out)
    ds.write(ds.record_file(job.drive_id), pa.Table.from_pylist([rec], schema=drives_schema()))
    return rec


def build_fleet(drives: Sequence[Drive], out: str, *, workers: int | None = None, scheduler: str | None = None,
                client: Any = None, dashboard: str | None = ":8787", retry_failed: bool = False,
                progress: bool | None = None, task: Callable[[Job], dict[str, Any]] = run_drive,
                log: Callable[[str], None] | None = None) -> FleetRun:
    """Run ``drives`` into the dataset at ``out``; ``workers`` 1 (and no scheduler or client) runs
    them in this process, else on Dask (``client``, the cluster at ``scheduler``, or an embedded
    LocalCluster of ``workers`` processes; one drive to run needs none). ``progress`` None: a bar on a
    terminal only."""
    from skid_monitor.parallel import dask_client, default_workers, has_dashboard, run_parallel

    say = log or (lambda s: print(s, file=sys.stderr))
    jobs, run = plan(drives, out, retry_failed=retry_failed)
    if not jobs:
        return run
    for w in _check_configs(jobs):
        say(f"warning: {w}")
    in_process = client is None and scheduler is None and min(workers or default_workers(), len(jobs)) == 1
    if out.startswith("memory://") and not in_process:
        raise UserError("memory:// is this process's memory, which worker processes do not share: "
                        "use it with --workers 1 only")
    bar = None
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), unit="drive", desc="fleet", file=sys.stderr)

    def tick(_: object) -> None:
        if bar is not None:
            bar.update(1)

    try:
        if in_process:
            results = run_parallel(task, jobs, 1, progress=tick, catch=(Exception,))
        elif client is not None:
            results = run_parallel(task, jobs, client=client, progress=tick, catch=(Exception,))
        else:
            n = min(workers or 0, len(jobs)) or None
            with dask_client(n, scheduler, dashboard) as c:
                run.dashboard = str(c.dashboard_link) if scheduler or has_dashboard(dashboard) else ""
                say(f"dask: {len(c.scheduler_info()['workers'])} worker(s) at {c.scheduler.address}" +
                    (f", dashboard {run.dashboard}" if run.dashboard else
                     ", no dashboard (pip install bokeh for Dask's dashboard)"))
                results = run_parallel(task, jobs, client=c, progress=tick, catch=(Exception,))
    finally:
        if bar is not None:
            bar.close()
    for job, res in zip(jobs, results, strict=True):
        rec = _lost(job, res) if isinstance(res, BaseException) else res
        run.ran.append(job.drive_id)
        run.records[job.drive_id] = rec
    return run

