"""One CAN log through the monitor: samples → run_offline → results, events, accounting, files."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from skid_monitor.can.config import CanSetup
from skid_monitor.can.decoder import Accounting
from skid_monitor.can.logs import Progress
from skid_monitor.can.source import CanLogSource
from skid_monitor.core.result import CycleResult, Status
from skid_monitor.errors import make_output_dir
from skid_monitor.io.drive import DriveReport, ResultsSink, Sink, run_drive
from skid_monitor.io.events import Event, events, format_events, understeer_episodes
from skid_monitor.io.table import write_csv


@dataclass
class LogRun:
    """What one log gave: cycle results, skid-risk events, frame accounting and timings."""

    path: Path
    results: list[CycleResult]
    events: list[Event]
    accounting: Accounting
    monitor_counts: dict[str, dict[str, int]]
    n_samples: int
    span: float  # s of log time covered by the cycles
    seconds: float  # wall-clock processing time
    statuses: dict[str, int] = field(default_factory=dict)

    def summary_lines(self, setup: CanSetup | None = None) -> list[str]:
        out = [f"{self.path.name}: {self.span:.1f} s of log, {len(self.results)} cycles, "
               f"processed in {self.seconds:.2f} s"]
        if setup is not None:
            out.append(f"  signals: {setup.source} (DBC {setup.dbc_path.name}), drive {setup.params['drive']}, "
                       f"steering_ratio {setup.params['steering_ratio']:g}, phi {setup.params['phi']:g}")
            out.extend(f"  warning: {w}" for w in setup.warnings)
        out.extend("  " + line for line in self.accounting.lines())
        if self.statuses:
            out.append("  status: " + ", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items(),
                                                                               key=lambda kv: -kv[1])))
        if self.statuses.get(Status.OUTSIDE_MODEL):
            out.append("  note: drive is not 'rear': the paper's model does not apply (status outside_model), "
                       "the skid-risk flag stays false")
        evts = self.events
        us = understeer_episodes(self.results)  # status understeer: listed beside, never skid risk
        t0 = self.results[0].t if self.results else 0.0
        if (evts or us) and abs(t0) > 1e6:  # epoch stamps: say when, then count from the first cycle
            start = datetime.fromtimestamp(t0, timezone.utc)
            out.append(f"  event times in s from the first cycle at {start:%Y-%m-%d %H:%M:%S.%f} UTC (t = {t0:.3f})")
            evts = [dataclasses.replace(e, start=e.start - t0, end=e.end - t0) for e in evts]
            us = [dataclasses.replace(e, start=e.start - t0, end=e.end - t0) for e in us]
        out.extend("  " + line for line in format_events(evts, us))
        return out

    def summary_dict(self, setup: CanSetup | None = None) -> dict[str, Any]:
        def num(x: float) -> float | str:
            return x if math.isfinite(x) else str(x)

        d: dict[str, Any] = {
            "log": str(self.path), "span_s": self.span, "cycles": len(self.results), "samples": self.n_samples,
            "processing_s": self.seconds, "status_counts": self.statuses,
            "events": [{"start": e.start, "end": e.end, "duration": e.duration,
                        "peak_epsilon_z": num(e.peak_epsilon_z), "min_margin": num(e.min_margin),
                        "reason": e.reason, "phi": num(e.phi), "phi_std": num(e.phi_std),
                        "phi_source": e.phi_source}
                       for e in self.events],
            "accounting": self.accounting.as_dict(), "monitor_counts": self.monitor_counts,
        }
        if setup is not None:
            d["signals"] = setup.source
            d["dbc"] = str(setup.dbc_path)
            d["warnings"] = setup.warnings
        return d


def process_log(path: str | Path, setup: CanSetup, *, fast: bool = True,
                progress: Progress | None = None, can_topic: str | None = None,
                sinks: Sequence[Sink] = ()) -> LogRun:
    """Run one log (or a bag's ``can_msgs/msg/Frame`` topic ``can_topic``, see ``read_samples``) through
    a fresh Monitor with ``setup.params`` (same code as the node): ``io.drive.run_drive`` of a
    :class:`~skid_monitor.can.source.CanLogSource`, every cycle also to ``sinks``. Ctrl-C closes the
    sinks and raises KeyboardInterrupt."""
    t0 = time.perf_counter()
    source = CanLogSource(path, setup, fast=fast, progress=progress, can_topic=can_topic)
    return _log_run(source, run_drive(source, [kept := ResultsSink(), *sinks]), kept.results,
                   time.perf_counter() - t0)


def _log_run(source: CanLogSource, report: DriveReport, results: list[CycleResult], seconds: float) -> LogRun:
    """The :class:`LogRun` of a drive of ``source`` (KeyboardInterrupt when it was interrupted)."""
    if report.interrupted:
        raise KeyboardInterrupt
    statuses: dict[str, int] = {}
    for r in results:
        statuses[r.status] = statuses.get(r.status, 0) + 1
    span = results[-1].t - results[0].t if len(results) > 1 else 0.0
    return LogRun(source.path, results, events(results), source.acc, report.monitor_counts, report.samples, span,
                  seconds, statuses)


def write_outputs(run: LogRun, out_dir: str | Path, stem: str, setup: CanSetup | None = None,
                  plot: bool = True) -> list[Path]:
    """``<stem>.csv`` (INTERFACE.md table), ``<stem>.summary.txt/.json``, and with ``plot``
    ``<stem>.png`` (timeline; matplotlib is imported only then)."""
    out = make_output_dir(out_dir)
    files = [out / f"{stem}.csv", out / f"{stem}.summary.txt", out / f"{stem}.summary.json"]
    write_csv(files[0], run.results)
    files[1].write_text("\n".join(run.summary_lines(setup)) + "\n", encoding="utf-8")
    files[2].write_text(json.dumps(run.summary_dict(setup), indent=1, default=str) + "\n", encoding="utf-8")
    if plot and run.results:
        from skid_monitor.io.timeline import plot_timeline

        png = out / f"{stem}.png"
        plot_timeline(run.results, png, title=run.path.name)
        files.append(png)
    return files
