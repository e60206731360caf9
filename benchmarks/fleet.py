"""Fleet scale, side by side in one run (issue 15): the per-drive fixed cost and the fleet.

1. **One 60 s CAN log as a command**: ``skid-monitor canlog`` (the whole process: start-up, imports,
   DBC, read, monitor, CSV and summaries; no PNG, as by default) against a process that only reads
   the same log with python-can's ``can.LogReader``. Both are run ``repeat`` times, alternating,
   after one warm-up each (the warm-up also fills the DBC cache, in a private cache directory);
   best and median are reported, hyperfine-like. Target: canlog ≤ 1.5× LogReader. Also shown: the
   same command with a cold DBC cache (``SKID_MONITOR_CACHE=off``: cantools imported and the DBC
   parsed) and with ``--plot``.
2. **Fleet throughput**: ``skid-monitor fleet`` over ``FLEET_DRIVES`` small CAN logs with 1 worker
   (in this process, no Dask) and with 2 workers (an embedded LocalCluster), each into a fresh
   output. Throughput: drives per second between the 10 % and the 90 % of the drives done (from
   the times their records were written), and of the whole command (which includes starting the
   cluster). Target: 2 workers ≥ 1.8× 1 worker. Also shown, since a shared machine gives the workers
   less than their cores: the CPU seconds per drive of all the command's processes (what Dask's
   scheduling costs on top of the drive's own work), the cores the run got in its middle half,
   the machine's load average at the start and the end, and a control: how much faster two
   CPU-bound pure-Python processes finish the same loop than one, just before and after the fleet
   runs (2 on two idle cores; the most any 2-worker run could reach at that moment).
3. **1,000 small drives, memory**: the same command over ``MEMORY_DRIVES`` shorter logs on 2
   workers, the RSS of the scheduler's process (the command: scheduler, client, nannies) and of
   each worker process sampled every ``SAMPLE_S`` s from /proc: peak, and the median of the second
   and of the last quarter of the run (the first is the warm-up; flat memory: last ≈ second).

The drives are cut from one simulated 60 s drive (Toyota profile frames plus other traffic,
``benchmarks.can``'s log) at different offsets and restamped an hour apart, one folder per
vehicle, written as candump ``.log`` (so each drive's bytes differ).

Run alone: ``python -m benchmarks.fleet [--quick] [--drives N] [--memory-drives N] [--repeat N]``
(``--quick``: small sizes, about a minute). Parts 2 and 3 need ``skid-monitor fleet`` (and
Dask); without it they are skipped with a note.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks import BenchRow, machine, print_rows

AREA = "fleet"
TRAFFIC_HZ = 2500.0  # other frames per second in the 60 s log (as benchmarks.can)
FLEET_DRIVES = 200
FLEET_DRIVE_S = 10.0
MEMORY_DRIVES = 1000
MEMORY_DRIVE_S = 3.0
VEHICLES = 8
SAMPLE_S = 0.2
ROOT = Path(__file__).resolve().parents[1]

LOGREADER = """\
import sys
import can
n = 0
with can.LogReader(sys.argv[1]) as reader:
    for _msg in reader:
        n += 1
print(n)
"""


def fleet_available() -> bool:
    """``skid-monitor fleet`` exists in this checkout."""
    return (ROOT / "skid_monitor" / "cli" / "fleet.py").is_file()


# ------------------------------------------------------------------------------------------ drives


@dataclasses.dataclass
class BaseDrive:
    """A simulated drive as candump lines: (time from the start in s, 'can0 ID#DATA') per frame."""

    frames: list[tuple[float, str]]
    params: dict[str, Any]
    span: float


def base_drive(duration: float = 60.0, traffic_hz: float = TRAFFIC_HZ) -> BaseDrive:
    """The simulated steady bend of ``benchmarks.can`` (Toyota frames + other traffic) as lines."""
    from skid_monitor.sim import simulator as sim
    from skid_monitor.sim.can_drive import simulated_drive

    scenario = dataclasses.replace(sim.standard_steady_bend(), duration=duration)
    _setup, run, frames = simulated_drive("toyota", seed=1, traffic_hz=traffic_hz, scenario=scenario)
    t0 = frames[0].timestamp
    lines = []
    for m in frames:
        fid = f"{m.arbitration_id:08X}" if m.is_extended_id else f"{m.arbitration_id:03X}"
        lines.append((m.timestamp - t0, f"can0 {fid}#{bytes(m.data).hex().upper()}"))
    return BaseDrive(lines, run.params(), frames[-1].timestamp - t0)


def write_log(path: Path, base: BaseDrive, start: float, duration: float, t0: float) -> int:
    """The frames of ``base`` in [start, start + duration) as a candump log stamped from ``t0``."""
    out = [f"({t0 + t - start:.6f}) {rest}\n" for t, rest in base.frames if start <= t < start + duration]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(out), encoding="ascii")
    return len(out)


def write_params(path: Path, params: dict[str, Any]) -> Path:
    """A ROS 2 parameter file with the simulated car's parameters (drive rear: the whole model runs)."""
    import yaml

    path.write_text(yaml.safe_dump({"skid_monitor": {"ros__parameters": params}}), encoding="utf-8")
    return path


def write_fleet(root: Path, base: BaseDrive, n: int, duration: float) -> list[Path]:
    """``n`` drives of ``duration`` s: vehicle folders veh0…, drives cut at different offsets of
    the base drive and stamped an hour apart (so they span several days)."""
    room = max(base.span - duration, 0.0)
    paths = []
    for i in range(n):
        start = (i * 7.31) % room if room > 0 else 0.0
        path = root / f"veh{i % VEHICLES}" / f"drive{i:04d}.log"
        write_log(path, base, start, duration, 1_700_000_000.0 + 3600.0 * i)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------------------- processes


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, SKID_MONITOR_CACHE=cache, PYTHONPATH=str(ROOT))
    env.pop("PYTHONPROFILEIMPORTTIME", None)
    return env


def time_process(cmd: Sequence[str], env: dict[str, str]) -> float:
    """Wall-clock seconds of one run of ``cmd`` (its output discarded; a failure raises)."""
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=False)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    return dt


def compare_processes(cmds: dict[str, tuple[list[str], dict[str, str]]], repeat: int) -> dict[str, list[float]]:
    """Each command once to warm up, then ``repeat`` rounds in which each runs once (alternating,
    so that a burst of load on the machine hits all alike); the times per command."""
    for cmd, env in cmds.values():
        time_process(cmd, env)
    times: dict[str, list[float]] = {name: [] for name in cmds}
    for _ in range(repeat):
        for name, (cmd, env) in cmds.items():
            times[name].append(time_process(cmd, env))
    return times


def command_rows(tmp: Path, base: BaseDrive, repeat: int) -> list[BenchRow]:
    """Part 1: the canlog command against the LogReader process on the 60 s log."""
    log = tmp / "drive60.log"
    n = write_log(log, base, 0.0, base.span + 1.0, 1_700_000_000.0)
    params = write_params(tmp / "car.yaml", base.params)
    cache = str(tmp / "cache")
    py = sys.executable
    canlog = [py, "-m", "skid_monitor", "canlog", str(log), "--profile", "toyota", "--params", str(params),
              "--out", str(tmp / "out")]
    cmds = {
        "logreader": ([py, "-c", LOGREADER, str(log)], _env(cache)),
        "canlog": (canlog, _env(cache)),
        "canlog_cold": (canlog, _env("off")),
        "canlog_plot": ([*canlog, "--plot"], _env(cache)),
    }
    times = compare_processes(cmds, repeat)
    lr = times["logreader"]
    name = f"{base.span:.0f} s candump .log ({n} frames)"
    rows = []
    for stat, fn in (("best", min), ("median", statistics.median)):
        base_v = fn(lr)
        rows.append(BenchRow(AREA, f"{name}: canlog command, {stat} of {repeat}", fn(times["canlog"]), "s",
                             f"python-can LogReader process, {stat}", base_v, "≤ 1.5× LogReader"))
    rows.append(BenchRow(AREA, f"{name}: canlog, cold DBC cache (SKID_MONITOR_CACHE=off), median",
                         statistics.median(times["canlog_cold"]), "s", "python-can LogReader process, median",
                         statistics.median(lr)))
    rows.append(BenchRow(AREA, f"{name}: canlog --plot (PNG drawn), median", statistics.median(times["canlog_plot"]),
                         "s", "python-can LogReader process, median", statistics.median(lr)))
    return rows


# ------------------------------------------------------------------------------------------- fleet


def _rss_kb(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def _children(pid: int) -> list[int]:
    """All descendants of ``pid`` (from /proc/<pid>/task/*/children)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for t in tasks:
            try:
                with open(f"/proc/{p}/task/{t}/children", encoding="ascii") as f:
                    kids = [int(x) for x in f.read().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


_TICK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of ``pid`` so far (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK
    except (OSError, IndexError, ValueError):
        return 0.0


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@dataclasses.dataclass
class FleetRun:
    """One ``skid-monitor fleet`` run: wall time, RSS samples (kB) of the command's process (the
    scheduler's) and of each worker process, the CPU seconds of all of them so far, with the
    sampling times, and the CPU seconds of the whole process tree at its end."""

    seconds: float
    scheduler: list[tuple[float, int]]
    workers: dict[int, list[tuple[float, int]]]
    stdout: str
    cpu: list[tuple[float, float]] = dataclasses.field(default_factory=list)
    cpu_total: float = float("nan")

    def cores(self) -> float:
        """CPU cores the command's processes got on average over the middle half of the run (on a
        machine shared with other work, fewer than the workers could use)."""
        if len(self.cpu) < 8:
            return float("nan")
        q = len(self.cpu) // 4
        (t0, c0), (t1, c1) = self.cpu[q], self.cpu[-q]
        return (c1 - c0) / (t1 - t0) if t1 > t0 else float("nan")


def run_fleet(args: list[str], env: dict[str, str]) -> FleetRun:
    """``python -m skid_monitor fleet ARGS`` with its memory sampled every SAMPLE_S s."""
    cmd = [sys.executable, "-m", "skid_monitor", "fleet", *args]
    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sched: list[tuple[float, int]] = []
    workers: dict[int, list[tuple[float, int]]] = {}
    cpu: list[tuple[float, float]] = []
    done = threading.Event()
    out: dict[str, str] = {}

    def drain() -> None:
        out["stdout"], out["stderr"] = proc.communicate()
        done.set()

    threading.Thread(target=drain, daemon=True).start()
    while not done.wait(SAMPLE_S):
        now = time.perf_counter() - t0
        sched.append((now, _rss_kb(proc.pid)))
        kids = _children(proc.pid)
        cpu.append((now, _cpu_s(proc.pid) + sum(_cpu_s(k) for k in kids)))
        for kid in kids:
            line = _cmdline(kid)
            if "resource_tracker" in line or "semaphore_tracker" in line:
                continue
            rss = _rss_kb(kid)
            if rss:
                workers.setdefault(kid, []).append((now, rss))
    seconds = time.perf_counter() - t0
    after = os.times()
    if proc.returncode != 0:
        raise RuntimeError(f"skid-monitor fleet failed ({proc.returncode}): {out.get('stderr', '').strip()[-600:]}")
    total = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return FleetRun(seconds, sched, workers, out.get("stdout", ""), cpu, total)


def quartiles(samples: list[tuple[float, int]]) -> tuple[float, float, float]:
    """(peak, median of the second quarter, median of the last quarter) of the samples, in MB. The
    first quarter is the warm-up (the process starting, importing, its first drives)."""
    if len(samples) < 4:
        return (float("nan"),) * 3
    values = [kb / 1024 for _t, kb in samples]
    q = len(values) // 4
    return max(values), statistics.median(values[q:2 * q]), statistics.median(values[-q:])


def steady_rate(out: Path) -> float:
    """Drives per second while the fleet is running: from the times the drives' records were
    written (each drive's last file), between the 10 % and the 90 % of them (start-up and tail out)."""
    times = sorted(p.stat().st_mtime for p in (out / "drives").glob("*.parquet"))
    if len(times) < 10:
        return float("nan")
    lo, hi = len(times) // 10, len(times) - 1 - len(times) // 10
    return (hi - lo) / (times[hi] - times[lo]) if times[hi] > times[lo] else float("nan")


SPIN = "x = 0\nfor i in range(8_000_000):\n    x += i * i\n"  # a CPU-bound pure-Python loop, about 0.7 s


def parallel_capacity() -> float:
    """How much faster two CPU-bound processes get through the same work as one, on this machine now:
    2 × t(one process) / t(two at once). 2 on two idle cores; less when other work holds a core."""
    def wall(n: int) -> float:
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(n)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t0

    one = min(wall(1) for _ in range(2))
    two = min(wall(2) for _ in range(2))
    return 2 * one / two


def fleet_rows(tmp: Path, base: BaseDrive, n_drives: int, n_memory: int) -> list[BenchRow]:
    """Parts 2 and 3."""
    params = write_params(tmp / "car.yaml", base.params)
    env = _env(str(tmp / "cache"))
    common = ["--profile", "toyota", "--params", str(params)]
    drives = tmp / "fleet"
    write_fleet(drives, base, n_drives, FLEET_DRIVE_S)
    glob = str(drives / "*" / "*.log")
    runs, steady = {}, {}
    capacity = [parallel_capacity()]
    for workers in (1, 2):
        out = tmp / f"fleet_out{workers}"
        runs[workers] = run_fleet([glob, *common, "--workers", str(workers), "--out", str(out)], env)
        steady[workers] = steady_rate(out)
    # the same drives on a one-worker Dask cluster like the fleet's own (``--scheduler``): Dask's cost per drive
    from skid_monitor.parallel import dask_client

    with dask_client(1) as one:
        out = tmp / "fleet_out_dask1"
        run_fleet([glob, *common, "--scheduler", one.scheduler.address, "--out", str(out)], env)
        steady["dask1"] = steady_rate(out)
    capacity.append(parallel_capacity())
    rate1, rate2 = (n_drives / runs[w].seconds for w in (1, 2))
    name = f"fleet, {n_drives} drives of {FLEET_DRIVE_S:g} s"
    rows = [
        BenchRow(AREA, f"{name}, 1 worker (in process): throughput", steady[1], "drives/s"),
        BenchRow(AREA, f"{name}, 2 workers (Dask): throughput", steady[2], "drives/s", "1 worker", steady[1],
                 "≥ 1.8× 1 worker"),
        BenchRow(AREA, f"{name}, 1 worker on a Dask cluster (--scheduler): throughput", steady["dask1"], "drives/s",
                 "1 worker in process", steady[1]),
        BenchRow(AREA, f"{name}, 2 workers vs 1 worker, both on Dask: throughput", steady[2], "drives/s",
                 "1 Dask worker", steady["dask1"]),
        BenchRow(AREA, f"{name}, 2 workers: whole command incl. cluster start", rate2, "drives/s",
                 "1 worker", rate1),
        BenchRow(AREA, f"{name}, 2 workers: whole command", runs[2].seconds, "s", "1 worker", runs[1].seconds),
        BenchRow(AREA, f"{name}, 2 workers: CPU per drive, all processes", runs[2].cpu_total / n_drives, "s",
                 "1 worker", runs[1].cpu_total / n_drives),
        BenchRow(AREA, f"{name}, 2 workers: CPU cores the run got (middle half)", runs[2].cores(), "cores",
                 "1 worker", runs[1].cores()),
        BenchRow(AREA, "control: 2 CPU-bound processes vs 1 (pure Python), before the fleet runs", capacity[0], "×",
                 target="2 on 2 idle cores"),
        BenchRow(AREA, "control: 2 CPU-bound processes vs 1 (pure Python), after them", capacity[1], "×",
                 target="2 on 2 idle cores"),
    ]
    mem = tmp / "memory"
    write_fleet(mem, base, n_memory, MEMORY_DRIVE_S)
    run = run_fleet([str(mem / "*" / "*.log"), *common, "--workers", "2", "--out", str(tmp / "memory_out")], env)
    peak, first, last = quartiles(run.scheduler)
    name = f"fleet, {n_memory} drives of {MEMORY_DRIVE_S:g} s, 2 workers"
    rows += [
        BenchRow(AREA, f"{name}: whole command", run.seconds, "s"),
        BenchRow(AREA, f"{name}: scheduler process peak RSS", peak, "MB"),
        BenchRow(AREA, f"{name}: scheduler RSS, last quarter median", last, "MB", "second quarter median", first,
                 "≈ 1 (flat)"),
    ]
    # the worker processes: the long-lived ones (a short-lived helper process is not a worker)
    long_lived = {pid: s for pid, s in run.workers.items() if len(s) >= max(4, len(run.scheduler) // 2)}
    for k, (_pid, samples) in enumerate(sorted(long_lived.items())):
        peak, first, last = quartiles(samples)
        rows += [
            BenchRow(AREA, f"{name}: worker {k + 1} peak RSS", peak, "MB"),
            BenchRow(AREA, f"{name}: worker {k + 1} RSS, last quarter median", last, "MB", "second quarter median",
                     first, "≈ 1 (flat)"),
        ]
    return rows


# --------------------------------------------------------------------------------------------- run


def run(quick: bool = False, drives: int | None = None, memory_drives: int | None = None,
        repeat: int | None = None) -> list[BenchRow]:
    """All three parts (2 and 3 only where ``skid-monitor fleet`` exists)."""
    repeat = repeat or (2 if quick else 5)
    duration = 20.0 if quick else 60.0
    base = base_drive(duration, traffic_hz=TRAFFIC_HZ)
    tmp = Path(tempfile.mkdtemp(prefix="skid_fleet_bench_"))
    try:
        load0 = os.getloadavg()[0]
        rows = command_rows(tmp, base, repeat)
        if fleet_available():
            rows += fleet_rows(tmp, base, drives or (12 if quick else FLEET_DRIVES),
                               memory_drives or (24 if quick else MEMORY_DRIVES))
        else:
            print("fleet: parts 2 and 3 skipped (no skid_monitor/cli/fleet.py in this checkout)", file=sys.stderr)
        rows.append(BenchRow(AREA, "machine load average (1 min) at the start", load0, "runnable"))
        rows.append(BenchRow(AREA, "machine load average (1 min) at the end", os.getloadavg()[0], "runnable"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rows


def _int_option(argv: list[str], name: str) -> int | None:
    if name in argv:
        return int(argv[argv.index(name) + 1])
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(machine())
    print(f"date: {time.strftime('%Y-%m-%d %H:%M:%S %Z')}")
    print_rows(run(quick="--quick" in argv, drives=_int_option(argv, "--drives"),
                   memory_drives=_int_option(argv, "--memory-drives"), repeat=_int_option(argv, "--repeat")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
