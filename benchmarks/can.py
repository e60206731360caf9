"""CAN log throughput, side by side in one run: a 60 s simulated drive (Toyota profile frames plus
2 500 frames/s of other traffic) written in every python-can format, then

- ``python-can LogReader``: the bare read loop over the file (the floor for any python-can user),
- ``LogReader + cantools``: that loop with ``decode_message`` on every frame (the naive decoder),
- ``canlog pipeline``: ours, read + decode + monitor + events, and with the CSV and summaries written;
  the CAN stage (read + decode into samples) is also timed alone, the rest is the monitor;
- the fast paths against their references, each in the CAN stage: the format's reader against
  python-can's (where the registry has another: ``.log``, ``.asc``, ``.csv``), and the DBC shift/mask
  extraction against cantools' ``Message.decode`` on every mapped frame (``Decoder(fast=False)``).

Run alone: ``python -m benchmarks.can [--quick] [log asc blf trc csv mf4]`` (without ``--quick``, with ``.log``,
also the rows of ``--process``).

``python -m benchmarks.can --process [--base-dir DIR] [FORMAT...]``: whole processes on the same
60 s log (default ``.log``): ``skid-monitor canlog LOG --profile toyota --out DIR`` (with its CSV
and summaries) beside a process that only reads the log with python-can's ``LogReader``; with
``--base-dir`` also the canlog of another checkout; of 3 alternating runs, the least wall-clock and
the least CPU time.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path
from typing import Any

from benchmarks import BenchRow, best_of, machine, print_rows

AREA = "can"
TRAFFIC_HZ = 2500.0




def _frames(duration: float):
    from skid_monitor.sim import simulator as sim
    from skid_monitor.sim.can_drive import simulated_drive

    scenario = dataclasses.replace(sim.standard_steady_bend(), duration=duration)
    setup, _, frames = simulated_drive("toyota", seed=1, traffic_hz=TRAFFIC_HZ, scenario=scenario)
    return setup, frames


def _write_log(path: Path, frames: list[Any]) -> Path:
    """The frames written to ``path`` by python-can's Logger (the format from the suffix)."""
    import can

    with can.Logger(str(path)) as w:
        for m in frames:
            w.on_message_received(m)
    return path


def run(quick: bool = False, formats: tuple[str, ...] = ()) -> list[BenchRow]:
    import can

    from skid_monitor.can.logs import READERS, read_samples
    from skid_monitor.can.offline import process_log, write_outputs

    duration = 10.0 if quick else 60.0
    repeat = 1 if quick else 3
    setup, frames = _frames(duration)
    span = frames[-1].timestamp - frames[0].timestamp
    db = setup.db
    rows: list[BenchRow] = []
    wanted = list(formats) or ["log", "asc", "blf", "trc", "csv", "mf4"]
    formats = [f for f in wanted if f != "mf4"]
    try:
        import asammdf  # noqa: F401

        formats += ["mf4"] if "mf4" in wanted else []
    except ImportError:
        pass
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in formats:
            path = _write_log(Path(tmp) / f"drive.{fmt}", frames)

            def bare(path=path):
                with can.LogReader(str(path)) as r:
                    for _m in r:
                        pass

            def naive(path=path):
                with can.LogReader(str(path)) as r:
                    for m in r:
                        try:
                            db.decode_message(m.arbitration_id, m.data)
                        except (KeyError, ValueError):
                            pass
                        except Exception:  # cantools: payload too short etc.
                            pass

            def ours(path=path):
                process_log(path, setup)

            def can_stage(path=path):
                for _s in read_samples(path, setup.decoder()):
                    pass

            def can_stage_python_can(path=path):
                for _s in read_samples(path, setup.decoder(), fast=False):
                    pass

            def can_stage_cantools(path=path):
                for _s in read_samples(path, setup.decoder(fast=False)):
                    pass

            def ours_files(path=path, fmt=fmt):
                write_outputs(process_log(path, setup), Path(tmp) / "out", f"o_{fmt}", setup, plot=False)

            t_bare = best_of(bare, repeat)
            t_naive = best_of(naive, repeat)
            t_ours = best_of(ours, repeat)
            t_can = best_of(can_stage, repeat)
            t_files = best_of(ours_files, repeat)
            has_reference = READERS[f".{fmt}"].reference is not None
            t_can_pc = best_of(can_stage_python_can, repeat) if has_reference else None
            t_can_ct = best_of(can_stage_cantools, repeat)
            n = len(frames)
            name = f".{fmt} {n} frames, {span:.0f} s"
            rows.append(BenchRow(AREA, f"{name}: canlog pipeline", t_ours, "s", "python-can LogReader bare loop",
                                 t_bare, "≤ 1.5× bare LogReader"))
            rows.append(BenchRow(AREA, f"{name}: canlog pipeline", t_ours, "s", "LogReader + cantools decode",
                                 t_naive, "< 1 (faster than the naive decode)"))
            rows.append(BenchRow(AREA, f"{name}: CAN stage only (read + decode)", t_can, "s",
                                 "python-can LogReader bare loop", t_bare, "≤ 1.5× bare LogReader"))
            if t_can_pc is not None:
                rows.append(BenchRow(AREA, f"{name}: CAN stage only (read + decode)", t_can, "s",
                                     f"python-can's reader (fast=False, {READERS[f'.{fmt}'].__name__} vs its "
                                     "reference)", t_can_pc, "< 1 (the fast reader earns its place)"))
            rows.append(BenchRow(AREA, f"{name}: CAN stage only (read + decode)", t_can, "s",
                                 "cantools Message.decode on every mapped frame (Decoder fast=False)", t_can_ct,
                                 "< 1 (the bit extraction earns its place)"))
            rows.append(BenchRow(AREA, f"{name}: monitor stage (pipeline − CAN stage)", t_ours - t_can, "s"))
            rows.append(BenchRow(AREA, f"{name}: pipeline + CSV/summaries", t_files, "s",
                                 "python-can LogReader bare loop", t_bare))
            rows.append(BenchRow(AREA, f"{name}: real-time factor (CSV incl.)", span / t_files, "× real time",
                                 target="≥ 100×"))
    if not quick and (not formats or "log" in formats):
        rows += run_process(("log",))  # canlog as a whole command beside a bare python-can read
    return rows


_BARE_READ = """
import sys, can
with can.LogReader(sys.argv[1]) as r:
    for _m in r:
        pass
"""


def run_process(formats: tuple[str, ...] = ("log",), base_dir: Path | None = None,
                repeat: int = 3) -> list[BenchRow]:
    """Whole processes (see the module docstring): canlog as a command against a bare python-can read."""
    import math

    from benchmarks.replay import _process

    here = Path(__file__).resolve().parents[1]
    trees = {"": here} if base_dir is None else {"": here, "base ": base_dir.resolve()}
    _, frames = _frames(60.0)
    span = frames[-1].timestamp - frames[0].timestamp
    rows: list[BenchRow] = []
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in formats:
            path = _write_log(Path(tmp) / f"drive.{fmt}", frames)
            probes = {"bare": ([py, "-c", _BARE_READ, str(path)], here)}
            for label, tree in trees.items():
                probes[label + "canlog"] = ([py, "-m", "skid_monitor.cli", "canlog", str(path), "--profile", "toyota",
                                             "--out", str(Path(tmp) / f"{label}out")], tree)
            best: dict[str, tuple[float, float]] = {}  # probe → (least wall-clock s, least CPU s)
            for _ in range(repeat):
                for key, (argv, tree) in probes.items():
                    wall, cpu = _process(argv, tree)
                    old = best.get(key, (math.inf, math.inf))
                    best[key] = (min(old[0], wall), min(old[1], cpu))
            bare, bare_cpu = best["bare"]
            name = f".{fmt} {len(frames)} frames, {span:.0f} s, whole process"
            rows.append(BenchRow(AREA, f"{name}: python-can LogReader bare read", bare, "s",
                                 target=f"CPU {bare_cpu:.2f} s"))
            for label, tree in trees.items():
                t, cpu = best[label + "canlog"]
                rows.append(BenchRow(AREA, f"{name}: {label}skid-monitor canlog" + (f" ({tree})" if label else ""),
                                     t, "s", "python-can bare read process", bare, f"≤ 1.0×; CPU {cpu:.2f} s"))
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(machine())
    base_dir = Path(argv[argv.index("--base-dir") + 1]) if "--base-dir" in argv else None
    formats = tuple(a.lstrip(".") for a in argv if not a.startswith("-") and (base_dir is None or a != str(base_dir)))
    if "--process" in argv:
        print_rows(run_process(formats or ("log",), base_dir))
    else:
        print_rows(run(quick="--quick" in argv, formats=formats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
