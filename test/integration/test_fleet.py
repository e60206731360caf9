"""``skid-monitor fleet``: drives into a Parquet dataset, a corrupt one recorded, a re-run that writes
nothing, a killed worker that loses nothing, DuckDB over the output."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import can
import pytest
from interface_doc import param_table

FLEET = "the optional extra 'fleet' is not installed (pip install '.[fleet]')"
duckdb = pytest.importorskip("duckdb", reason=FLEET)
distributed = pytest.importorskip("distributed", reason=FLEET)

from skid_monitor.cli import main  # noqa: E402
from skid_monitor.fleet.build import build_fleet  # noqa: E402
from skid_monitor.fleet.drive import Job, run_drive  # noqa: E402
from skid_monitor.fleet.manifest import Drive, expand  # noqa: E402
from skid_monitor.sim.can_drive import simulated_drive  # noqa: E402

SAMPLE_BAG = Path(__file__).resolve().parents[2] / "skid_monitor" / "data" / "sample_drive.mcap"
PHI = {"icy": 0.3, "wet": 0.5, "dry": 0.9}  # the road of each vehicle's drives


def _write_log(path: Path, frames: list) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with can.Logger(str(path)) as w:
        for m in frames:
            w.on_message_received(m)


@pytest.fixture(scope="module")
def frames():
    return simulated_drive("bmw_e9x", seed=3)[2]  # a power oversteer: one skid-risk event per drive


@pytest.fixture(scope="module")
def fleet_dir(tmp_path_factory, frames) -> Path:
    """Six CAN drives of three vehicles, a bag, a corrupt log, and the manifest listing them."""
    d = tmp_path_factory.mktemp("fleet")
    rows = ["path,vehicle,phi"]
    for i, vehicle in enumerate([*PHI, *PHI]):
        _write_log(d / "logs" / f"{vehicle}_{i}.log", frames)
        rows.append(f"logs/{vehicle}_{i}.log,{vehicle},{PHI[vehicle]}")
    (d / "logs" / "broken.blf").write_bytes(b"LOGG" + os.urandom(3000))
    rows.append("logs/broken.blf,dry,")
    shutil.copy(SAMPLE_BAG, d / "sample_drive.mcap")
    rows.append("sample_drive.mcap,bagcar,")
    (d / "fleet.csv").write_text("\n".join(rows) + "\n")
    return d


@pytest.fixture(scope="module")
def dataset(fleet_dir) -> Path:
    out = fleet_dir / "out"
    rc = main(["fleet", "--manifest", str(fleet_dir / "fleet.csv"), "--profile", "bmw_e9x", "--out", str(out),
               "--workers", "1", "--report"])
    assert rc == 1  # one drive failed
    return out


def _sql(q: str) -> list[tuple]:
    return duckdb.sql(q).fetchall()


def test_corrupt_drive_is_recorded_with_its_reason_and_the_others_complete(dataset, capsys):
    drives = {r[0]: r[1:] for r in _sql(f"SELECT path, status, reason, cycles, events, vehicle, kind, "
                                        f"distance_km FROM '{dataset}/drives/*.parquet'")}
    assert len(drives) == 8
    broken = next(v for p, v in drives.items() if p.endswith("broken.blf"))
    assert broken[0] == "failed" and broken[1] and "\n" not in broken[1] and broken[2] == 0
    ok = {p: v for p, v in drives.items() if not p.endswith("broken.blf")}
    assert all(v[0] == "ok" and v[1] == "" and v[2] > 0 and v[3] >= 1 and v[6] > 0 for v in ok.values())
    assert {v[4]: v[5] for v in ok.values()} == {"icy": "can", "wet": "can", "dry": "can", "bagcar": "bag"}
    # every cycle and event of a drive is in the dataset once, partitioned by vehicle and day
    per_drive = dict(_sql(f"SELECT path, count(*) FROM read_parquet('{dataset}/cycles/**/*.parquet', "
                          f"hive_partitioning = true) c JOIN '{dataset}/drives/*.parquet' d USING (drive) "
                          "GROUP BY path"))
    assert per_drive == {p: v[2] for p, v in ok.items()}
    days = _sql(f"SELECT DISTINCT vehicle, CAST(day AS VARCHAR) FROM read_parquet('{dataset}/cycles/**/*.parquet', "
                "hive_partitioning = true) ORDER BY 1")
    # the UTC date of the first cycle: the simulated logs are stamped from 1.7e9 s, the bag from 1767225600 s
    assert days == [("bagcar", "2026-01-01"), ("dry", "2023-11-14"), ("icy", "2023-11-14"), ("wet", "2023-11-14")]
    n_events = _sql(f"SELECT count(*) FROM '{dataset}/events/*.parquet'")[0][0]
    assert n_events == sum(v[3] for v in ok.values()) >= 6
    report = (dataset / "report" / "report.md").read_text()
    assert "| icy | 2 | 0 |" in report and "broken.blf" in report
    assert (dataset / "report" / "margin.png").read_bytes()[:4] == b"\x89PNG"


def test_duckdb_finds_the_vehicles_with_events_on_roads_below_mu_0_4(dataset):
    """icy's two drives on φ 0.3, and the bundled bag, whose skid is on its low-grip patch (road_friction
    topic, μ 0.16 there); not wet (0.5) nor dry (0.9)."""
    rows = _sql(f"SELECT vehicle, count(*) FROM '{dataset}/events/*.parquet' WHERE phi < 0.4 GROUP BY vehicle")
    assert dict(rows) == {"icy": 2, "bagcar": 1}
    rows = _sql(f"SELECT DISTINCT vehicle FROM '{dataset}/events/*.parquet' WHERE phi < 0.6 ORDER BY 1")
    assert [r[0] for r in rows] == ["bagcar", "icy", "wet"]


def test_cycles_and_events_carry_the_phi_in_use_its_sigma_and_source_and_the_events_reason(dataset):
    """Every cycle's φ, σ and source (INTERFACE.md, the result table): on the CAN drives (no road_friction)
    the manifest's φ with σ = estimator.friction_prior_std·φ (``prior``) unless learned from the sliding
    axle; on the bag told by its road_friction topic (σ 0). An event row has the σ and source of its
    lowest φ (the first cycle with it) and the reason of its first cycle."""
    share = float(param_table()["estimator.friction_prior_std"].default)
    cycles = f"read_parquet('{dataset}/cycles/**/*.parquet', hive_partitioning = true)"
    rows = _sql(f"SELECT vehicle, drive, t, phi, phi_std, phi_source, reason, skid_risk FROM {cycles} "
                "ORDER BY drive, t")
    sources: dict[str, set[str]] = {}
    for vehicle, _, _, phi, std, source, _, _ in rows:
        sources.setdefault(vehicle, set()).add(source)
        if source == "prior":
            assert vehicle in PHI and (phi, std) == (PHI[vehicle], share * PHI[vehicle]), (vehicle, phi, std)
        elif source == "told":
            assert std == 0.0 and vehicle == "bagcar", (vehicle, phi, std)
        else:
            assert source == "learned" and (math.isnan(std) or std > 0.0), (vehicle, phi, std, source)
    assert all("prior" in sources[v] and "told" not in sources[v] for v in PHI), sources
    assert "told" in sources["bagcar"] and "prior" not in sources["bagcar"], sources
    events = _sql(f"SELECT drive, start, \"end\", phi, phi_std, phi_source, reason FROM '{dataset}/events/*.parquet'")
    assert len(events) >= 6
    for drive, start, end, phi, std, source, reason in events:
        flagged = [r for r in rows if r[1] == drive and start <= r[2] <= end]
        assert flagged and all(r[7] for r in flagged) and flagged[0][2] == start
        low = min(flagged, key=lambda r: r[3])
        assert (phi, source) == (low[3], low[5]) and (std == low[4] or (math.isnan(std) and math.isnan(low[4])))
        assert reason == flagged[0][6] and reason, (drive, reason)


def _listing(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*") if p.is_file()}


def test_rerun_of_an_unchanged_fleet_does_no_work_and_writes_nothing(dataset, fleet_dir, frames):
    """The plan hashes the inputs and finds every drive done: no drive is decoded or monitored and no
    cluster starts (what makes the re-run quick; its time is a benchmark's, not a test's)."""
    before = _listing(dataset)
    args = ["fleet", "--manifest", str(fleet_dir / "fleet.csv"), "--profile", "bmw_e9x", "--out", str(dataset)]
    code = ("import sys; from skid_monitor.cli import main; rc = main(sys.argv[1:]); "
            "print(rc, *(m in sys.modules for m in ('distributed', 'dask', 'skid_monitor.core.monitor', "
            "'skid_monitor.can.decoder', 'skid_monitor.bag.reader')))")
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    assert "ran 0, skipped 8" in proc.stdout, proc.stdout + proc.stderr
    # exit 1: the broken drive's failure stands (recorded, not retried); nothing of the pipeline imported
    assert proc.stdout.splitlines()[-1] == "1 False False False False False", proc.stdout + proc.stderr
    assert "dask:" not in proc.stderr
    assert _listing(dataset) == before
    cmd = [sys.executable, "-m", "skid_monitor", *args]
    # a drive whose bytes change (same size, same name) runs again, and only it
    log = fleet_dir / "logs" / "wet_1.log"
    text = log.read_text()
    log.write_text(text.replace("can0", "can1", 1))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert "ran 1, skipped 7" in proc.stdout, proc.stdout + proc.stderr
    changed = {k for k, v in _listing(dataset).items() if before.get(k) != v}
    assert {Path(k).parts[0] for k in changed} == {"cycles", "events", "drives"} and len(changed) == 3


def _kill_own_worker_once(job: Job, marker: str) -> dict:
    """The fleet's task, except that the first time it runs a drive it kills its worker process."""
    if job.drive.path.endswith("_1.log") and not os.path.exists(marker):
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return run_drive(job)


def test_a_killed_worker_loses_nothing_and_every_drive_is_there_once(tmp_path, frames):
    import functools

    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the task is this module's function
    for i in range(4):
        _write_log(tmp_path / "in" / f"car{i % 2}" / f"d_{i}.log", frames)
    drives = expand([str(tmp_path / "in" / "*" / "*.log")], Drive("", profile="bmw_e9x"))
    marker = tmp_path / "killed"
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        run = build_fleet(drives, str(out), client=client, progress=False,
                          task=functools.partial(_kill_own_worker_once, marker=str(marker)))
    assert marker.exists()  # a worker did die mid-run
    assert sorted(run.ran) == sorted(run.records) and len(run.records) == 4
    assert all(r["status"] == "ok" for r in run.records.values()), [r["reason"] for r in run.records.values()]
    ids = sorted(run.records)
    assert sorted(r[0] for r in _sql(f"SELECT drive FROM '{out}/drives/*.parquet'")) == ids
    assert sorted(r[0] for r in _sql(f"SELECT DISTINCT drive FROM '{out}/events/*.parquet'")) == ids
    cycles = _sql(f"SELECT drive, count(*) FROM read_parquet('{out}/cycles/**/*.parquet') GROUP BY drive")
    assert sorted(cycles) == sorted((i, run.records[i]["cycles"]) for i in ids)
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_memory_urls_in_and_out_and_one_line_errors(frames, tmp_path, capsys):
    import fsspec

    fs = fsspec.filesystem("memory")
    local = tmp_path / "x.log"
    _write_log(local, frames)
    fs.pipe("memory://fleet-in/carA/x.log", local.read_bytes())
    fs.pipe("memory://fleet-in/m.yaml", b"drives: [{path: carA/x.log, phi: 0.3}]\n")
    rc = main(["fleet", "--manifest", "memory://fleet-in/m.yaml", "--profile", "bmw_e9x",
               "--out", "memory://fleet-out", "--workers", "1"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "1 ok, 0 failed" in out.out and "1 vehicle(s)" in out.out
    assert fs.glob("memory://fleet-out/cycles/vehicle=carA/day=2023-11-14/*.parquet")
    fs.pipe("memory://fleet-in/carB/y.log", local.read_bytes())
    assert main(["fleet", "memory://fleet-in/*/*.log", "--profile", "bmw_e9x", "--out", "memory://o2",
                 "--workers", "2"]) == 2  # worker processes would write into their own memory
    assert "memory://" in capsys.readouterr().err
    assert main(["fleet", str(tmp_path / "nothing*.log"), "--out", str(tmp_path / "o")]) == 2
    assert "no file matches" in capsys.readouterr().err
    assert main(["fleet", str(local), "--profile", "no_such", "--out", str(tmp_path / "o"), "--workers", "1"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_one_job_runs_in_this_process_without_importing_dask(fleet_dir, tmp_path):
    """canlog (--jobs 1) and fleet --workers 1 start fast: no Dask, no cluster."""
    log = fleet_dir / "logs" / "icy_0.log"
    code = ("import sys; from skid_monitor.cli import main; "
            f"a = main(['canlog', {str(log)!r}, '--profile', 'bmw_e9x', '--out', {str(tmp_path / 'c')!r}]); "
            f"b = main(['fleet', {str(log)!r}, {str(log).replace('icy_0', 'wet_1')!r}, '--profile', 'bmw_e9x', "
            f"'--out', {str(tmp_path / 'f')!r}, '--workers', '1']); "
            "print(a, b, 'dask' in sys.modules, 'distributed' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.splitlines()[-1] == "0 0 False False", proc.stdout + proc.stderr
