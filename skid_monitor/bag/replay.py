"""Offline replay of a bag through the node's pipeline: CSV, output bag, timeline, events, report."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from skid_monitor.bag.reader import BagInput
from skid_monitor.core.params import Value, validate
from skid_monitor.core.result import CycleResult
from skid_monitor.errors import make_output_dir
from skid_monitor.io.batches import READ_BATCH, WRITE_BATCH, batched, read_ahead
from skid_monitor.io.events import Episode, Event, EventTracker, format_events
from skid_monitor.io.table import TableWriter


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


def _plot(results: list[CycleResult], path: Path, title: str) -> str | None:
    """Draw the timeline PNG; the reason when it could not be drawn."""
    try:
        from skid_monitor.io.timeline import plot_timeline
    except ImportError as exc:
        return f"timeline not drawn: {exc}"
    try:
        plot_timeline(results, path, title)
    except Exception as exc:  # a plotting failure must not lose the replay
        return f"timeline not drawn: {type(exc).__name__}: {exc}"
    return None


def replay_bag(bag: str | Path, out_dir: str | Path, params: Mapping[str, Value],
               topic_map: Mapping[str, str] | None = None, *, write_bag: bool = True, plot: bool = True,
               progress: bool | None = None, keep_results: bool = False,
               on_result: Callable[[CycleResult], None] | None = None) -> ReplayReport:
    """Run ``bag`` through ``run_offline`` with ``params``; write result.csv, output bag, timeline.png.

    Ctrl-C stops the replay; what was written stays valid (CSV flushed, bag closed) and the report
    says ``interrupted``. ``progress`` None: a bar on a terminal only.
    """
    from skid_monitor.bag.writer import OutputBag
    from skid_monitor.core.monitor import Monitor, run_offline

    bag = Path(bag)
    out_dir = Path(out_dir)
    report = ReplayReport(bag)
    if progress is None:
        progress = sys.stderr.isatty()
    started = time.perf_counter()
    with BagInput(bag, params, topic_map) as source:
        make_output_dir(out_dir)
        report.t0 = source.start_ns * 1e-9
        monitor = Monitor(params)
        tracker = EventTracker()
        keep = plot or keep_results
        results = report.results
        csv_path = out_dir / "result.csv"
        bag_out = OutputBag.from_params(out_dir / "output_bag", validate(params)) if write_bag else None
        bar = None
        n = 0
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round((source.end_ns - source.start_ns) * 1e-9, 1), unit="s", desc="replay",
                       file=sys.stderr, leave=False, bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s bag time")
        try:
            with open(csv_path, "w", newline="", encoding="utf-8") as f:
                csv_w = TableWriter(f)
                cycles = run_offline(read_ahead(source.samples(), READ_BATCH), params, monitor=monitor)
                for batch in batched(cycles, WRITE_BATCH):
                    for r in batch:
                        csv_w.write(r)
                        if bag_out is not None:
                            bag_out.write(r)
                        tracker.add(r)
                        if keep:
                            results.append(r)
                        if n == 0:
                            report.t_first = r.t
                        report.t_last = r.t
                        n += 1
                        if on_result is not None:
                            on_result(r)
                        if bar is not None and n % 200 == 0:
                            bar.n = round(r.t - report.t0, 1)
                            bar.refresh()
                report.cycles = n
        except KeyboardInterrupt:
            report.interrupted = True
            report.cycles = n
        finally:
            if bar is not None:
                bar.close()
            if bag_out is not None:
                bag_out.close()
        report.files["result table"] = csv_path
        if bag_out is not None:
            report.files["output bag"] = bag_out.path
        report.events = tracker.events
        report.understeer = tracker.understeer
        report.input_lines = source.report_lines()
        report.monitor_counts = monitor.counts()
    if plot and report.interrupted:
        report.notes.append("timeline not drawn: interrupted (the CSV and the output bag hold the cycles so far)")
    elif plot and results:
        png = out_dir / "timeline.png"
        why = _plot(results, png, f"skid_monitor replay: {bag.name}")
        if why:
            report.notes.append(why)
        else:
            report.files["timeline"] = png
    if not keep_results:
        report.results = []
    report.wall_s = time.perf_counter() - started
    return report
