"""``skid-monitor fleet`` options and tables as INTERFACE.md documents them: ``--vehicle`` and its
defaults, ``--retry-failed``, ``--scheduler`` (an existing Dask cluster), and the columns of the
``drives`` and ``events`` tables (names parsed from the page), whose values agree with the cycles."""

from __future__ import annotations

import datetime as dt
import os
from pathlib import Path

import can
import distributed
import distributed.diagnostics.plugin
import duckdb
import pytest
from interface_doc import fleet_columns

from skid_monitor.cli import main
from skid_monitor.sim.can_drive import simulated_drive


def _write_log(path: Path, frames: list) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with can.Logger(str(path)) as w:
        for m in frames:
            w.on_message_received(m)
    return path


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    """Two CAN drives in folders carA/ and carB/ (a power oversteer each: one skid-risk event), and a
    corrupt log."""
    d = tmp_path_factory.mktemp("fleet_in")
    frames = simulated_drive("bmw_e9x", seed=3)[2]
    out = {"a": _write_log(d / "carA" / "a.log", frames), "b": _write_log(d / "carB" / "b.log", frames)}
    (d / "broken.blf").write_bytes(b"LOGG" + os.urandom(3000))
    out["broken"] = d / "broken.blf"
    return out


def _sql(q: str) -> list[tuple]:
    return duckdb.sql(q).fetchall()


def _vehicles(out: Path) -> dict[str, str]:
    return {Path(p).name: v for p, v in _sql(f"SELECT path, vehicle FROM '{out}/drives/*.parquet'")}


def test_vehicle_defaults_to_the_folder_and_option_and_manifest_override_it(logs, tmp_path, capsys):
    a, b = str(logs["a"]), str(logs["b"])
    assert main(["fleet", a, b, "--profile", "bmw_e9x", "--out", str(tmp_path / "o1"), "--workers", "1"]) == 0
    assert _vehicles(tmp_path / "o1") == {"a.log": "carA", "b.log": "carB"}  # the drive's parent folder
    assert main(["fleet", a, b, "--profile", "bmw_e9x", "--out", str(tmp_path / "o2"), "--workers", "1",
                 "--vehicle", "van 7"]) == 0
    assert _vehicles(tmp_path / "o2") == {"a.log": "van 7", "b.log": "van 7"}
    # the folder name is made safe (characters other than A–Z a–z 0–9 _ . - become _)
    assert [p.name for p in (tmp_path / "o2" / "cycles").iterdir()] == ["vehicle=van_7"]
    manifest = tmp_path / "m.yaml"
    manifest.write_text(f"drives:\n  - {{path: {a}, vehicle: own}}\n  - {{path: {b}}}\n")
    assert main(["fleet", "--manifest", str(manifest), "--profile", "bmw_e9x", "--out", str(tmp_path / "o3"),
                 "--workers", "1", "--vehicle", "van 7"]) == 0
    assert _vehicles(tmp_path / "o3") == {"a.log": "own", "b.log": "van 7"}  # the drive's own wins
    # a drive in no folder: unknown
    import fsspec

    fsspec.filesystem("memory").pipe("memory://solo.log", logs["a"].read_bytes())
    assert main(["fleet", "memory://solo.log", "--profile", "bmw_e9x", "--out", "memory://fleet-opts",
                 "--workers", "1"]) == 0
    assert "1 vehicle(s)" in capsys.readouterr().out
    assert fsspec.filesystem("memory").glob("memory://fleet-opts/cycles/vehicle=unknown/*/*.parquet")


def test_retry_failed_runs_an_unchanged_failed_drive_again(logs, tmp_path, capsys):
    out = tmp_path / "o"
    args = ["fleet", str(logs["a"]), str(logs["broken"]), "--profile", "bmw_e9x", "--out", str(out), "--workers", "1"]
    assert main(args) == 1
    assert "ran 2, skipped 0" in capsys.readouterr().out
    records = {p.name: p.stat().st_mtime_ns for p in (out / "drives").iterdir()}
    assert main(args) == 1  # unchanged: the failure is recorded, not retried
    assert "ran 0, skipped 2 (unchanged), 1 ok, 1 failed" in capsys.readouterr().out
    assert main([*args, "--retry-failed"]) == 1  # the failed one runs again (and fails again), the other not
    text = capsys.readouterr().out
    assert "ran 1, skipped 1 (unchanged), 1 ok, 1 failed" in text and "failed: " in text
    changed = {n for n, t in records.items() if (out / "drives" / n).stat().st_mtime_ns != t}
    assert changed == {n for n in records if n.startswith("broken")}, changed
    assert _sql(f"SELECT status FROM '{out}/drives/*.parquet' WHERE path LIKE '%broken.blf'") == [("failed",)]


def test_scheduler_runs_the_drives_on_an_existing_cluster(logs, tmp_path, capsys):
    out = tmp_path / "o"
    drives = [str(logs["a"]), str(logs["b"])]
    assert main(["fleet", *drives, "--out", str(out), "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "skid-monitor fleet: error: --workers is for the embedded cluster; an existing one (--scheduler) has its own"]
    finished: list[str] = []

    class Finished(distributed.diagnostics.plugin.SchedulerPlugin):
        """The keys of the tasks that finished on this cluster's scheduler."""

        def transition(self, key, start, finish, *args, **kwargs):
            if finish == "memory":
                finished.append(str(key))

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        cluster.scheduler.add_plugin(Finished())
        assert main(["fleet", *drives, "--profile", "bmw_e9x", "--out", str(out),
                     "--scheduler", cluster.scheduler_address]) == 0
        err = capsys.readouterr().err
    # the run used that cluster: its address and its one worker, and its scheduler ran both drives
    assert f"dask: 1 worker(s) at {cluster.scheduler_address}" in err, err
    assert sorted(k.split("-")[0] for k in finished) == ["run_drive", "run_drive"], finished
    assert _sql(f"SELECT count(*), min(status) FROM '{out}/drives/*.parquet'") == [(2, "ok")]


def test_drives_and_events_tables_have_the_documented_columns_and_agree_with_the_cycles(logs, tmp_path):
    out = tmp_path / "o"
    assert main(["fleet", str(logs["a"]), str(logs["b"]), str(logs["broken"]), "--profile", "bmw_e9x",
                 "--out", str(out), "--workers", "1"]) == 1
    for table in ("drives", "events"):
        got = [c[0] for c in duckdb.sql(f"DESCRIBE SELECT * FROM '{out}/{table}/*.parquet'").fetchall()]
        assert got == fleet_columns(table), (table, got)
    cycles = f"read_parquet('{out}/cycles/**/*.parquet', hive_partitioning = true)"
    per_drive = {d: (n, k, t0) for d, n, k, t0 in _sql(
        f"SELECT drive, count(*), sum(CAST(skid_risk AS INTEGER)), min(t) FROM {cycles} GROUP BY drive")}
    events = _sql(f"SELECT drive, vehicle, start, \"end\", duration, start_time, phi, status "
                  f"FROM '{out}/events/*.parquet'")
    drives = _sql(f"SELECT drive, path, kind, vehicle, status, reason, cycles, events, skid_risk_cycles, t_first, "
                  f"start_time, day FROM '{out}/drives/*.parquet'")
    assert len(drives) == 3
    for drive, path, kind, vehicle, status, reason, n_cycles, n_events, risk, t_first, start_time, day in drives:
        if path.endswith("broken.blf"):
            assert (kind, status, n_cycles, n_events) == ("can", "failed", 0, 0) and reason and "\n" not in reason
            continue
        assert (kind, status, reason) == ("can", "ok", "")
        assert vehicle == Path(path).parent.name
        assert (n_cycles, risk, t_first) == per_drive[drive]
        mine = [e for e in events if e[0] == drive]
        assert n_events == len(mine) == 1
        first = dt.datetime.fromtimestamp(t_first, dt.timezone.utc)
        assert day == first.date().isoformat() and abs(start_time.timestamp() - t_first) < 1e-3
        for _, ev_vehicle, start, end, duration, ev_start_time, phi, ev_status in mine:
            assert ev_vehicle == vehicle and t_first <= start < end and duration == pytest.approx(end - start)
            assert abs(ev_start_time.timestamp() - start) < 1e-3 and 0 < phi <= 2 and ev_status
