"""Offline replay of a bag through the node's pipeline (``io.drive.run_drive``): CSV, output bag, timeline,
events, report; the output bag's sink."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from skid_monitor.bag.reader import BagInput
from skid_monitor.core.params import Value, validate
from skid_monitor.core.result import CycleResult
from skid_monitor.errors import make_output_dir
from skid_monitor.io.drive import EventSink, ResultsSink, Sink, TableSink, TimelineSink, run_drive
from skid_monitor.io.events import Episode, Event, format_events


@dataclass(slots=True)
class ReplayReport:
    """What a replay did; :meth:`lines` is the printed summary."""

    bag: Path
    cycles: int = 0
    t_first: float = math.nan  # s, bag time of the first cycle
    t_last: float = math.nan
    t0: float = 0.0  # s, bag start (record time of the first message)
    events: list[Event] = field(default_factory=list)
    understeer: list[Episode] = field(default_factory=list)  # status understeer spans (not skid risk)
    input_lines: list[str] = field(default_factory=list)
    monitor_counts: dict[str, dict[str, int]] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    interrupted: bool = False
    wall_s: float = 0.0
    results: list[CycleResult] = field(default_factory=list)

    def lines(self) -> list[str]:
        span = self.t_last - self.t_first if self.cycles else 0.0
        out = [f"replay {self.bag}: {self.cycles} cycles over {span:.2f} s of bag time "
               f"in {self.wall_s:.2f} s" + (" (interrupted)" if self.interrupted else "")]
        out.append(f"skid-risk events (times from the bag start, t0 = {self.t0:.3f} s bag time):")
        shifted = [replace(e, start=e.start - self.t0, end=e.end - self.t0) for e in self.events]
        us = [replace(e, start=e.start - self.t0, end=e.end - self.t0) for e in self.understeer]
        out.extend("  " + s for s in format_events(shifted, us))
        out.append("inputs:")
        out.extend(self.input_lines)
        if self.monitor_counts:
            out.append("monitor:")
            for ch, c in sorted(self.monitor_counts.items()):
                out.append(f"  {ch}: " + ", ".join(f"{k} {v}" for k, v in c.items()))
        out.extend(self.notes)
        for what, path in self.files.items():
            out.append(f"wrote {what}: {path}")
        return out


class OutputBagSink:
    """The output bag (``bag.writer.OutputBag``, mcap) of the cycles, closed, valid, however the drive
    ends; ``lazy``: opened at the first cycle (a drive without cycles writes none)."""

    def __init__(self, path: str | Path, params: Mapping[str, Value], *, lazy: bool = False) -> None:
        self.path = Path(path)
        self.params = validate(params)
        self._bag: Any = None
        self.files: dict[str, Path] = {}
        self.notes: list[str] = []
        if not lazy:
            self._open()

    def _open(self) -> None:
        from skid_monitor.bag.writer import OutputBag

        self._bag = OutputBag.from_params(self.path, self.params)

    def write(self, r: CycleResult) -> None:
        if self._bag is None:
            self._open()
        self._bag.write(r)

    def write_batch(self, results: list[CycleResult]) -> None:
        if self._bag is None:
            self._open()
        self._bag.write_batch(results)

    def close(self, interrupted: bool) -> None:
        if self._bag is not None:
            self._bag.close()
            self.files["output bag"] = self._bag.path


def replay_bag(bag: str | Path, out_dir: str | Path, params: Mapping[str, Value],
               topic_map: Mapping[str, str] | None = None, *, write_bag: bool = True, plot: bool = True,
               progress: bool | None = None, keep_results: bool = False,
               on_result: Callable[[CycleResult], None] | None = None) -> ReplayReport:
    """Run ``bag`` through ``run_offline`` with ``params``; write result.csv, output bag, timeline.png
    (``io.drive.run_drive`` of a ``BagInput`` into the sinks of those files).

    Ctrl-C stops the replay; what was written stays valid (CSV flushed, bag closed) and the report
    says ``interrupted``. ``progress`` None: a bar on a terminal only.
    """
    bag = Path(bag)
    out_dir = Path(out_dir)
    started = time.perf_counter()
    with BagInput(bag, params, topic_map) as source:
        make_output_dir(out_dir)
        return replay_source(source, out_dir, write_bag=write_bag, plot=plot, progress=progress,
                             keep_results=keep_results, on_result=on_result, started=started)


def replay_source(source: BagInput, out_dir: Path, *, write_bag: bool = True, plot: bool = True,
              progress: bool | None = None, keep_results: bool = False,
              on_result: Callable[[CycleResult], None] | None = None, started: float | None = None) -> ReplayReport:
    """Replay the opened ``source`` into ``out_dir`` (an existing folder): ``replay_bag``'s files and report."""
    started = time.perf_counter() if started is None else started
    report = ReplayReport(source.path, t0=source.start_time)
    events = EventSink()
    bag_out = OutputBagSink(out_dir / "output_bag", source.params) if write_bag else None
    try:
        sinks: list[Sink] = [TableSink(out_dir / "result.csv")]
    except BaseException:
        if bag_out is not None:
            bag_out.close(True)
        raise
    if bag_out is not None:
        sinks.append(bag_out)
    sinks.append(events)
    kept = ResultsSink() if keep_results else None
    if plot:
        note = "timeline not drawn: interrupted (the CSV and the output bag hold the cycles so far)"
        sinks.append(timeline := TimelineSink(out_dir / "timeline.png", f"skid_monitor replay: {source.path.name}",
                                              interrupted_note=note))
        kept = timeline if keep_results else None
    elif kept is not None:
        sinks.append(kept)
    drive = run_drive(source, sinks, progress=progress, on_result=on_result)
    report.cycles = drive.cycles
    report.t_first, report.t_last = drive.t_first, drive.t_last
    report.interrupted = drive.interrupted
    report.events, report.understeer = events.events, events.understeer
    report.input_lines = drive.input_lines
    report.monitor_counts = drive.monitor_counts
    report.files, report.notes = drive.files, drive.notes
    report.results = kept.results if kept is not None else []
    report.wall_s = time.perf_counter() - started
    return report
