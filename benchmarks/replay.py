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
- CSV + events, output bag: each alone on the monitor's results already in memory (the output bag
  also with every message through rosbags' ``Writer.write``, the reference of its fast path);
- replay: ``replay_bag`` end to end (reader + monitor + CSV + output bag, no plot), and the same
  without the output bag (``--no-bag``).
``python -m benchmarks.replay [--quick]``
"""

from __future__ import annotations

import sys
import tempfile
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
    tmp = tempfile.TemporaryDirectory()

    def csv_events() -> None:
        with open(Path(tmp.name) / "result.csv", "w", newline="", encoding="utf-8") as f:
            w = TableWriter(f)
            tracker = EventTracker()
            for r in results:
                w.write(r)
                tracker.add(r)

    def output_bag() -> None:
        with OutputBag(Path(tmp.name) / "output_bag") as out:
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
        BenchRow("replay", "replay end to end (CSV + output bag)", t_rep * 1e3, "ms", base, t_base * 1e3,
                 "≤ 2× baseline"),
        BenchRow("replay", f"replay speed ({drive_s:.0f} s drive)", drive_s / t_rep, "× real time",
                 target="≥ 200×"),
        BenchRow("replay", "replay without output bag (--no-bag)", t_rep_nb * 1e3, "ms", base, t_base * 1e3),
        BenchRow("replay", "replay speed without output bag", drive_s / t_rep_nb, "× real time"),
        BenchRow("replay", "reader speed", drive_s / t_read, "× real time", target="≥ 200×"),
        BenchRow("replay", "rosbags alone speed", drive_s / t_base, "× real time"),
    ]


if __name__ == "__main__":
    print(machine())
    print_rows(run(quick="--quick" in sys.argv[1:]))
