"""One drive through the monitor: a :class:`Source` of samples → ``run_offline`` → :class:`Sink` s.

The one offline pipeline of ``replay``, ``canlog``, ``fleet`` and ``demo``: :func:`run_drive` takes an
opened source (a bag of input topics, ``bag.reader.BagInput``; a CAN log or a bag of CAN frames,
``can.source.CanLogSource``; ``fleet.sources.open_source`` picks one), runs its samples through a
fresh ``Monitor`` on the grid of ``run_offline``, hands every cycle to each sink in order, closes the
sinks and returns a :class:`DriveReport`. Ctrl-C stops it: the sinks are closed (what was written
stays valid) and the report says ``interrupted``. The sinks here write the result table
(:class:`TableSink`), follow the events (:class:`EventSink`), draw the timeline (:class:`TimelineSink`)
and keep the results (:class:`ResultsSink`); the output bag's is ``bag.replay.OutputBagSink``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

from skid_monitor.core.params import Value
from skid_monitor.core.result import CycleResult
from skid_monitor.core.samples import Sample
from skid_monitor.io.batches import READ_BATCH, WRITE_BATCH, CycleBatch, batched, read_ahead
from skid_monitor.io.events import Episode, Event, EventTracker
from skid_monitor.io.table import TableWriter

__all__ = ["DriveReport", "EventSink", "ResultsSink", "Sink", "Source", "TableSink", "TimelineSink", "run_drive"]


class Source(Protocol):
    """An opened drive: samples in the order a node would receive them, and what reading them counted."""

    path: Path
    kind: str  # 'bag' (input topics) or 'can' (a CAN log or a bag of CAN frames)

    @property
    def params(self) -> Mapping[str, Value]:
        """The parameters the monitor runs with (a CAN setup's own, or the ones given)."""
        ...

    @property
    def start_time(self) -> float:
        """s, the drive's start in its own clock (nan until known: a log is known once read)."""
        ...

    @property
    def end_time(self) -> float:
        """s, the drive's end (nan until known)."""
        ...

    def samples(self) -> Iterator[Sample]:
        """The samples, once."""
        ...

    def report_lines(self) -> list[str]:
        """The input accounting as the report prints it (after :meth:`samples` ran)."""
        ...

    def accounting(self) -> dict[str, int]:
        """The input accounting as flat counts (the fleet's drives table)."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Source: ...

    def __exit__(self, *exc: object) -> None: ...


class Sink(Protocol):
    """Receives every cycle of a drive, then is closed once; :attr:`files` names what it wrote.

    A sink may also have ``write_batch(results)``: the cycles of a batch in order, as many
    :meth:`write` calls would take them (the sinks here and the output bag's have it); a drive whose
    sinks all have it hands its cycles over batch by batch.
    """

    files: dict[str, Path]  # what → path, e.g. 'result table' → out/result.csv
    notes: list[str]  # lines for the report (e.g. why a timeline was not drawn)

    def write(self, r: CycleResult) -> None: ...

    def close(self, interrupted: bool) -> None:
        """Finish (``interrupted``: Ctrl-C or an error stopped the drive; keep what is valid)."""
        ...


@dataclass(slots=True)
class DriveReport:
    """What one :func:`run_drive` did."""

    path: Path
    cycles: int = 0
    samples: int = 0  # samples the source gave
    t_first: float = math.nan  # s, time of the first cycle
    t_last: float = math.nan
    interrupted: bool = False
    wall_s: float = 0.0
    monitor_counts: dict[str, dict[str, int]] = field(default_factory=dict)
    input_lines: list[str] = field(default_factory=list)
    accounting: dict[str, int] = field(default_factory=dict)  # the source's counts, then monitor.<ch>.<count>
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def run_drive(source: Source, sinks: Sequence[Sink], params: Mapping[str, Value] | None = None, *,
              progress: bool | None = False, desc: str = "replay",
              on_result: Callable[[CycleResult], None] | None = None) -> DriveReport:
    """Run the opened ``source`` through a new ``Monitor`` (``params``, default the source's) into ``sinks``.

    ``progress``: a bar of the drive's time on stderr (None: on a terminal only; only where the
    source knows its end). ``on_result`` is called after the sinks for each cycle. Ctrl-C (also
    from ``on_result``) ends the drive with ``interrupted``; any other error closes the sinks and
    propagates.

    The cycles go to the sinks in batches of ``WRITE_BATCH``: each sink's ``write_batch`` where
    every sink has one and there is no ``on_result``, else cycle by cycle, each cycle to every sink
    in turn, then to ``on_result``. A Ctrl-C while the monitor computes a batch hands its cycles so
    far to the sinks first, and one while the sinks write a batch waits until they have it (in the
    main thread, under Python's own SIGINT handler), so that every sink holds every counted cycle
    and no file is cut inside a record.
    """
    from skid_monitor.core.monitor import Monitor, run_offline

    started = time.perf_counter()
    report = DriveReport(source.path)
    if progress is None:
        progress = sys.stderr.isatty()
    t0 = source.start_time
    bar = None
    n = 0
    n_samples = 0

    def counted() -> Iterator[Sample]:
        nonlocal n_samples
        for s in source.samples():
            n_samples += 1
            yield s

    batch_writes = [getattr(s, "write_batch", None) for s in sinks]
    writes = [s.write for s in sinks]
    by_batch = all(batch_writes) and on_result is None
    done = False
    try:
        monitor = Monitor(source.params if params is None else params)
        bar = _bar(source, desc) if progress else None
        for batch in batched(run_offline(read_ahead(counted(), READ_BATCH), monitor=monitor), WRITE_BATCH):
            with _sigint_deferred():
                if by_batch:
                    batch = CycleBatch(batch)  # its numbers' texts made once for all sinks
                    for wb in batch_writes:
                        wb(batch)  # type: ignore[misc]
                    if n == 0:
                        report.t_first = batch[0].t
                    report.t_last = batch[-1].t
                    n += len(batch)
                else:
                    for r in batch:
                        for w in writes:
                            w(r)
                        if n == 0:
                            report.t_first = r.t
                        report.t_last = r.t
                        n += 1
                        if on_result is not None:
                            on_result(r)
            if bar is not None:
                bar.n = round(batch[-1].t - t0, 1)
                bar.refresh()
        done = True
    except KeyboardInterrupt:
        report.interrupted = True
    finally:
        if bar is not None:
            bar.close()
        for s in sinks:
            s.close(not done)
    report.cycles = n
    report.samples = n_samples
    report.input_lines = source.report_lines()
    report.monitor_counts = monitor.counts()
    report.accounting = {**source.accounting(), **monitor_counts(report.monitor_counts)}
    for s in sinks:
        report.notes.extend(s.notes)
        report.files.update(s.files)
    report.wall_s = time.perf_counter() - started
    return report


@contextmanager
def _sigint_deferred() -> Iterator[None]:
    """A Ctrl-C inside the block raised at its end (in the main thread, where SIGINT has Python's
    default handler; elsewhere the block runs as it is)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    caught: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if caught:
        raise KeyboardInterrupt


def monitor_counts(mc: Mapping[str, Mapping[str, int]]) -> dict[str, int]:
    """``Monitor.counts()`` flat: ``monitor.<channel>.<count>``."""
    return {f"monitor.{ch}.{k}": int(v) for ch, c in mc.items() for k, v in c.items()}


def _bar(source: Source, desc: str) -> Any:
    """A tqdm bar over the source's time span, or None when its end is not known before reading."""
    span = source.end_time - source.start_time
    if not math.isfinite(span):
        return None
    from tqdm import tqdm

    return tqdm(total=round(span, 1), unit="s", desc=desc, file=sys.stderr, leave=False,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s bag time")


class TableSink:
    """The result table (INTERFACE.md columns) written as the cycles come: ``path``, flushed on close."""

    def __init__(self, path: str | Path, what: str = "result table") -> None:
        self.path = Path(path)
        self._f: IO[str] = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115 (closed in close)
        self._w = TableWriter(self._f)
        self.write = self._w.write
        self.write_batch = self._w.write_batch
        self.files: dict[str, Path] = {}
        self.notes: list[str] = []
        self._what = what

    def close(self, interrupted: bool) -> None:
        self._f.close()
        self.files[self._what] = self.path


class EventSink:
    """The skid-risk events and the understeer episodes (``io.events.EventTracker``) of the cycles."""

    def __init__(self) -> None:
        self.tracker = EventTracker()
        self.write = self.tracker.add
        self.write_batch = self.tracker.add_batch
        self.files: dict[str, Path] = {}
        self.notes: list[str] = []

    @property
    def events(self) -> list[Event]:
        return self.tracker.events

    @property
    def understeer(self) -> list[Episode]:
        return self.tracker.understeer

    def close(self, interrupted: bool) -> None:
        pass


class ResultsSink:
    """Keeps every cycle in :attr:`results`."""

    def __init__(self) -> None:
        self.results: list[CycleResult] = []
        self.write = self.results.append
        self.write_batch = self.results.extend
        self.files: dict[str, Path] = {}
        self.notes: list[str] = []

    def close(self, interrupted: bool) -> None:
        pass


class TimelineSink(ResultsSink):
    """The PNG timeline (``io.timeline``, matplotlib imported only here) drawn on close, of a whole drive;
    a drive stopped early or without cycles draws none (the reason in :attr:`notes`)."""

    def __init__(self, path: str | Path, title: str, interrupted_note: str = "timeline not drawn: interrupted") -> None:
        super().__init__()
        self.path = Path(path)
        self.title = title
        self._interrupted_note = interrupted_note

    def close(self, interrupted: bool) -> None:
        if interrupted:
            self.notes.append(self._interrupted_note)
            return
        if not self.results:
            return
        why = plot(self.results, self.path, self.title)
        if why:
            self.notes.append(why)
        else:
            self.files["timeline"] = self.path


def plot(results: list[CycleResult], path: Path, title: str) -> str | None:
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
