"""Offline bag replay speed, side by side with rosbags alone reading the same messages.

Drive: the bundled sample drive (28 s; wheel speeds 50 Hz, imu and steering 100 Hz, road friction
10 Hz; zstd mcap), monitor at 100 Hz. Each figure is the best of ``repeat`` runs in this process:
- baseline: ``AnyReader.messages()`` + ``deserialize`` of every input message (rosbags alone);
- reader: the same bag → monitor samples (skid_monitor.bag.reader: read, decode, convert), with
  the direct CDR decoder (skid_monitor.io.cdr) and, for comparison, with rosbags' deserializer;
- monitor: ``run_offline`` on the samples already in memory (the pipeline, no I/O);
- plumbing: the same with the mathematics taken out (:class:`PlumbingMonitor`): the Python floor
  of the monitor stage, and from it the per-cycle budget the filter, eq. (23) and the gate would
  have for a 200× replay, next to what they take now;
- CSV + events, output bag: each alone on the monitor's results already in memory, in the batches
  of ``io.batches.WRITE_BATCH`` cycles the drive pipeline hands its sinks (``write_batch``); the
  output bag also cycle by cycle (``OutputBag.write``, its fast per-cycle path) and with every
  message through rosbags' ``Writer.write``, the reference of both;
- replay: ``replay_bag`` end to end (reader + monitor + CSV + output bag, no plot), and the same
  without the output bag (``--no-bag``).
``python -m benchmarks.replay [--quick]`` (without ``--quick`` also the rows of ``--long``)

``python -m benchmarks.replay --long [N] [--base-dir DIR]``: whole processes on a long drive, the
bundled drive ``N`` times in a row (default 20, 9.3 min; :func:`long_drive`): ``skid-monitor
replay`` (CSV + output bag, no plot) and ``--no-bag``, beside a process that only reads and
deserializes the same bag with rosbags (of 3 alternating runs each, the least wall-clock time and
the least CPU time); with ``--base-dir`` also the replay of another checkout (e.g. ``git archive``
of main), alternating with this one's.
"""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import BenchRow, best_of, machine, print_rows

DATA = Path(__file__).resolve().parents[1] / "skid_monitor" / "data"
TARGET_SPEED = 200.0  # × real time, the replay target


def plumbing_monitor(params):
    """A Monitor with its mathematics taken out (the floor under the monitor stage).

    Every sample still goes through the buffer, the time ordering, the handler dispatch and the
    counts, and every cycle still returns one CycleResult built as ``Monitor._evaluate`` builds it
    (positional fields and the extras dict); but a handler accepts its sample without the
    estimator, and the evaluation does no filter, eq. (23), V_Xstab, gate or status work.
    """
    from skid_monitor.core.monitor import Monitor
    from skid_monitor.core.result import CycleResult, Level, Status

    class PlumbingMonitor(Monitor):
        def __init__(self, p) -> None:
            super().__init__(p)
            self._handlers = dict.fromkeys(self._handlers, _accept)

        def _evaluate(self, t: float) -> CycleResult:
            return CycleResult(
                t, 10.0, 0.1, 0.0, 0.01, 0.01, 0.0, 0.8, 0.0, 20.0, False, False, Status.OK, Level.OK, "", (),
                True, 0.1, 0.01, 0.001, 0.001,
                {"v_y": 0.0, "gyro_bias": 0.0, "accel_scale": 0.0, "steering": 0.0, "gate_sliding": 0.0,
                 "v_circ": 10.0},
            )

    return PlumbingMonitor(params)


def _accept(_sample) -> str:
    return ""


def run(quick: bool = False) -> list[BenchRow]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from skid_monitor.bag.reader import BagInput
    from skid_monitor.bag.replay import replay_bag
    from skid_monitor.bag.writer import OutputBag
    from skid_monitor.core.monitor import run_offline
    from skid_monitor.io.batches import WRITE_BATCH, batched
    from skid_monitor.io.events import EventTracker
    from skid_monitor.io.param_files import load_params_file
    from skid_monitor.io.table import TableWriter

    bag = DATA / "sample_drive.mcap"
    params = load_params_file(DATA / "sample_drive.yaml")
    repeat = 1 if quick else 5
    typestore = get_typestore(Stores.ROS2_KILTED)

    def baseline() -> int:
        n = 0
        with AnyReader([bag], default_typestore=typestore) as reader:
            for conn, _, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
                n += 1
        return n

    def reader() -> list:
        with BagInput(bag, params) as source:
            return list(source.samples())

    def reader_rosbags() -> list:
        with BagInput(bag, params, fast=False) as source:
            return list(source.samples())

    samples = reader()
    with AnyReader([bag]) as r:
        drive_s = r.duration * 1e-9
        n_msgs = r.message_count

    def monitor() -> int:
        return sum(1 for _ in run_offline(samples, params))

    def plumbing() -> int:
        return sum(1 for _ in run_offline(samples, monitor=plumbing_monitor(params)))

    results = list(run_offline(samples, params))
    batches = list(batched(results, WRITE_BATCH))  # as run_drive hands them to its sinks
    tmp = tempfile.TemporaryDirectory()

    def csv_events() -> None:
        with open(Path(tmp.name) / "result.csv", "w", newline="", encoding="utf-8") as f:
            w = TableWriter(f)
            tracker = EventTracker()
            for b in batches:
                w.write_batch(b)
                tracker.add_batch(b)

    def output_bag() -> None:
        with OutputBag(Path(tmp.name) / "output_bag") as out:
            for b in batches:
                out.write_batch(b)

    def output_bag_cycles() -> None:  # OutputBag.write, cycle by cycle
        with OutputBag(Path(tmp.name) / "output_bag_c") as out:
            for r in results:
                out.write(r)

    def output_bag_rosbags() -> None:  # the reference: every message through rosbags' Writer.write
        with OutputBag(Path(tmp.name) / "output_bag_rb", fast=False) as out:
            for r in results:
                out.write(r)

    def replay() -> None:
        replay_bag(bag, Path(tmp.name) / "out", params, plot=False, progress=False)

    def replay_no_bag() -> None:  # `skid-monitor replay --no-bag --no-plot`
        replay_bag(bag, Path(tmp.name) / "out_nb", params, write_bag=False, plot=False, progress=False)

    baseline()  # warm-up: typestores, imports
    t_base = best_of(baseline, repeat)
    t_read = best_of(reader, repeat)
    t_read_rb = best_of(reader_rosbags, repeat)
    t_mon = best_of(monitor, repeat)
    t_plumb = best_of(plumbing, repeat)
    t_csv = best_of(csv_events, repeat)
    t_out = best_of(output_bag, repeat)
    t_out_c = best_of(output_bag_cycles, repeat)
    t_out_rb = best_of(output_bag_rosbags, repeat)
    t_rep = best_of(replay, repeat)
    t_rep_nb = best_of(replay_no_bag, repeat)
    tmp.cleanup()
    base = "rosbags read+deserialize"
    n = len(results)
    # what a 200x replay leaves the filter + model + gate per cycle, the other stages as measured here
    budget = (drive_s / TARGET_SPEED - t_read - t_csv - t_out - t_plumb) / n
    budget_2x = (2.0 * t_base - t_read - t_csv - t_out - t_plumb) / n  # ... and a replay ≤ 2× rosbags
    return [
        BenchRow("replay", f"rosbags read+deserialize, {n_msgs} msgs", t_base * 1e3, "ms"),
        BenchRow("replay", "bag → samples (reader)", t_read * 1e3, "ms", base, t_base * 1e3, "≤ 2× baseline"),
        BenchRow("replay", "bag → samples, rosbags deserializer (no io.cdr)", t_read_rb * 1e3, "ms", base,
                 t_base * 1e3),
        BenchRow("replay", "monitor alone (run_offline, samples in memory)", t_mon * 1e3, "ms"),
        BenchRow("replay", "monitor plumbing alone (no filter, no model: PlumbingMonitor)", t_plumb * 1e3, "ms"),
        BenchRow("replay", "filter + eq. (23) + gate per cycle (monitor − plumbing)", (t_mon - t_plumb) / n * 1e6,
                 "µs", f"budget at {TARGET_SPEED:.0f}× (drive/{TARGET_SPEED:.0f} − reader − CSV − bag − plumbing)",
                 budget * 1e6),
        BenchRow("replay", "filter + eq. (23) + gate per cycle (monitor − plumbing)", (t_mon - t_plumb) / n * 1e6,
                 "µs", "budget at ≤ 2× rosbags (2 × rosbags − reader − CSV − bag − plumbing)", budget_2x * 1e6),
        BenchRow("replay", f"CSV + events alone ({n} cycles in memory)", t_csv * 1e3, "ms"),
        BenchRow("replay", "output bag alone (cycles in memory, open to close)", t_out * 1e3, "ms",
                 "every message through rosbags' Writer.write", t_out_rb * 1e3),
        BenchRow("replay", "output bag alone, cycle by cycle (OutputBag.write)", t_out_c * 1e3, "ms",
                 "every message through rosbags' Writer.write", t_out_rb * 1e3),
        BenchRow("replay", "replay end to end (CSV + output bag)", t_rep * 1e3, "ms", base, t_base * 1e3,
                 "≤ 2× baseline"),
        BenchRow("replay", f"replay speed ({drive_s:.0f} s drive)", drive_s / t_rep, "× real time",
                 target="≥ 200×"),
        BenchRow("replay", "replay without output bag (--no-bag)", t_rep_nb * 1e3, "ms", base, t_base * 1e3),
        BenchRow("replay", "replay speed without output bag", drive_s / t_rep_nb, "× real time"),
        BenchRow("replay", "reader speed", drive_s / t_read, "× real time", target="≥ 200×"),
        BenchRow("replay", "rosbags alone speed", drive_s / t_base, "× real time"),
    ] + ([] if quick else run_long())  # the figure: a long drive as whole processes


def long_drive(path: Path, times: int = 20) -> float:
    """The bundled drive ``times`` times in a row as one mcap bag (zstd chunks, as the bundled one)
    at ``path``: each copy's record times and header stamps shifted by the drive's span + 10 ms.
    Returns the drive's span, s."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    with AnyReader([DATA / "sample_drive.mcap"], default_typestore=ts) as reader:
        msgs = [(c, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
        shift = reader.duration + 10_000_000
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        out: dict[str, object] = {}
        for c, _, _ in msgs:
            if c.topic not in out:
                out[c.topic] = writer.add_connection(c.topic, c.msgtype, typestore=ts)
        for k in range(times):
            for c, t, msg in msgs:
                header = getattr(msg, "header", None)
                if header is not None and (header.stamp.sec or header.stamp.nanosec):
                    ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec + k * shift
                    header.stamp.sec, header.stamp.nanosec = divmod(ns, 1_000_000_000)
                writer.write(out[c.topic], t + k * shift, ts.serialize_cdr(msg, c.msgtype))
                if header is not None and (header.stamp.sec or header.stamp.nanosec):
                    ns -= k * shift
                    header.stamp.sec, header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return (times * shift - 10_000_000) * 1e-9


_READ_ONLY = """
import sys
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
with AnyReader([__import__("pathlib").Path(sys.argv[1])], default_typestore=get_typestore(Stores.ROS2_KILTED)) as r:
    for conn, _, raw in r.messages():
        r.deserialize(raw, conn.msgtype)
"""


def _process(argv: list[str], tree: Path) -> tuple[float, float]:
    """Wall-clock time of one run of the process ``argv`` with ``tree`` first on the path, and its
    CPU time (user + system), s."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, env=env, stdout=subprocess.DEVNULL, cwd=tree)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def run_long(times: int = 20, repeat: int = 3, base_dir: Path | None = None) -> list[BenchRow]:
    """Whole processes on the bundled drive ``times`` times in a row (see the module docstring); with
    ``base_dir`` (a checkout of another revision) its replay too, the trees' runs alternating."""
    here = Path(__file__).resolve().parents[1]
    trees = {"": here} if base_dir is None else {"": here, "base ": base_dir.resolve()}
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "long_drive"
        span = long_drive(bag, times)
        py = sys.executable
        params = str(DATA / "sample_drive.yaml")
        replay = [py, "-m", "skid_monitor.cli", "replay", str(bag), "--params", params, "--no-plot"]
        probes = {"rosbags": ([py, "-c", _READ_ONLY, str(bag)], here)}
        for label, tree in trees.items():
            probes[f"{label}replay"] = ([*replay, "--out", str(Path(tmp) / f"{label}out")], tree)
            probes[f"{label}no-bag"] = ([*replay, "--no-bag", "--out", str(Path(tmp) / f"{label}out_nb")], tree)
        best: dict[str, tuple[float, float]] = {}  # probe → (least wall-clock s, least CPU s) of its runs
        for _ in range(repeat):  # the probes alternate: a change of load falls on all of them
            for key, (argv, tree) in probes.items():
                wall, cpu = _process(argv, tree)
                old = best.get(key, (math.inf, math.inf))
                best[key] = (min(old[0], wall), min(old[1], cpu))
    what = f"{span / 60:.1f} min drive ({times}× the bundled one), whole process"
    base, base_cpu = best["rosbags"]
    rb = "rosbags read+deserialize process"
    rows = [BenchRow("replay", f"{what}: rosbags read+deserialize", base * 1e3, "ms",
                     target=f"CPU {base_cpu * 1e3:.0f} ms")]
    for label, tree in trees.items():
        name = f"{what}: {label}skid-monitor replay" + (f" ({tree})" if label else "")
        full, full_cpu = best[f"{label}replay"]
        nobag, nobag_cpu = best[f"{label}no-bag"]
        rows += [
            BenchRow("replay", f"{name} (CSV + output bag)", full * 1e3, "ms", rb, base * 1e3,
                     f"≤ 2× baseline; CPU {full_cpu * 1e3:.0f} ms"),
            BenchRow("replay", f"{name} speed", span / full, "× real time", target="≥ 200×"),
            BenchRow("replay", f"{name} --no-bag", nobag * 1e3, "ms", rb, base * 1e3, f"CPU {nobag_cpu * 1e3:.0f} ms"),
        ]
    return rows


if __name__ == "__main__":
    print(machine())
    args = sys.argv[1:]
    if "--long" in args:
        rest = [a for a in args if a.isdigit()]
        base_dir = Path(args[args.index("--base-dir") + 1]) if "--base-dir" in args else None
        print_rows(run_long(int(rest[0]) if rest else 20, base_dir=base_dir))
    else:
        print_rows(run(quick="--quick" in args))
