"""CAN log throughput, side by side in one run: a 60 s simulated drive (Toyota profile frames plus
2 500 frames/s of other traffic) written in every python-can format, then

- ``python-can LogReader``: the bare read loop over the file (the floor for any python-can user),
- ``LogReader + cantools``: that loop with ``decode_message`` on every frame (the naive decoder),
- ``canlog pipeline``: ours, read + decode + monitor + events, and with the CSV and summaries written;
  the CAN stage (read + decode into samples) is also timed alone, the rest is the monitor;
- the fast paths against their references, each in the CAN stage: the format's reader against
  python-can's (where the registry has another: ``.log``, ``.asc``, ``.csv``), and the DBC shift/mask
  extraction against cantools' ``Message.decode`` on every mapped frame (``Decoder(fast=False)``).

Run alone: ``python -m benchmarks.can [--quick] [log asc blf trc csv mf4]``.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

from benchmarks import BenchRow, best_of, machine, print_rows

AREA = "can"
TRAFFIC_HZ = 2500.0




def _frames(duration: float):
    from skid_monitor.sim import simulator as sim
    from skid_monitor.sim.can_drive import simulated_drive

    scenario = dataclasses.replace(sim.standard_steady_bend(), duration=duration)
    setup, _, frames = simulated_drive("toyota", seed=1, traffic_hz=TRAFFIC_HZ, scenario=scenario)
    return setup, frames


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
            path = Path(tmp) / f"drive.{fmt}"
            with can.Logger(str(path)) as w:
                for m in frames:
                    w.on_message_received(m)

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
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(machine())
    formats = tuple(a.lstrip(".") for a in argv if not a.startswith("-"))
    print_rows(run(quick="--quick" in argv, formats=formats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
