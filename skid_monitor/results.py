"""The result table (CSV) and the skid-risk events, shared by replay, canlog and scenarios."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from .result import CycleResult

# INTERFACE.md columns first (a contract), then extras users asked for.
COLUMNS: tuple[str, ...] = (
    "t", "v_x", "omega_z", "slip_ratio", "front_slip_angle", "sideslip_angle", "phi",
    "epsilon_z", "v_xstab", "skid_risk", "status",
    "raw_risk", "rear_slip_angle", "level", "message",
)


def _num(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def row(r: CycleResult) -> list[str]:
    """One CSV row; floats written with repr so that a re-read gives the same value."""
    return [
        _num(r.t), _num(r.v_x), _num(r.omega_z), _num(r.slip_ratio), _num(r.front_slip_angle),
        _num(r.sideslip_angle), _num(r.phi), _num(r.epsilon_z), _num(r.v_xstab),
        "1" if r.skid_risk else "0", r.status,
        "1" if r.raw_risk else "0", _num(r.rear_slip_angle), r.level.name, r.message,
    ]


class CsvWriter:
    """Writes cycle results as the INTERFACE.md table, one row per cycle, flushed as it goes."""

    def __init__(self, stream: IO[str]) -> None:
        self._w = csv.writer(stream, lineterminator="\n")
        self._stream = stream
        self._w.writerow(COLUMNS)

    def write(self, r: CycleResult) -> None:
        self._w.writerow(row(r))


def write_csv(path: str | Path, results: Iterable[CycleResult]) -> int:
    """Write all results to ``path``; return the number of rows."""
    n = 0
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = CsvWriter(f)
        for r in results:
            w.write(r)
            n += 1
    return n


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Read a result table back as dicts of strings (for tests and tools)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@dataclass(slots=True)
class Event:
    """One skid-risk episode: the published flag true from ``start`` to ``end`` (s)."""

    start: float
    end: float
    peak_epsilon_z: float  # rad/s², largest ε_z while flagged
    min_margin: float  # m/s, smallest V − V_Xstab while flagged (negative inside the hysteresis)

    @property
    def duration(self) -> float:
        return self.end - self.start


class EventTracker:
    """Turns a stream of cycle results into skid-risk events (incrementally)."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self._open: Event | None = None

    def add(self, r: CycleResult) -> None:
        if r.skid_risk:
            margin = r.v_x - r.v_xstab if math.isfinite(r.v_xstab) else -math.inf
            eps = r.epsilon_z if math.isfinite(r.epsilon_z) else -math.inf
            if self._open is None:
                self._open = Event(r.t, r.t, eps, margin)
                self.events.append(self._open)
            ev = self._open
            ev.end = r.t
            ev.peak_epsilon_z = max(ev.peak_epsilon_z, eps)
            ev.min_margin = min(ev.min_margin, margin)
        else:
            self._open = None


def events(results: Iterable[CycleResult]) -> list[Event]:
    """All skid-risk events of a run."""
    tracker = EventTracker()
    for r in results:
        tracker.add(r)
    return tracker.events


def format_events(evts: list[Event]) -> Iterator[str]:
    """Human-readable lines, one per event."""
    if not evts:
        yield "no skid-risk events"
        return
    yield f"{len(evts)} skid-risk event(s):"
    for i, e in enumerate(evts, 1):
        yield (f"  {i}: t = {e.start:.2f} … {e.end:.2f} s ({e.duration:.2f} s), "
               f"peak ε_z = {e.peak_epsilon_z:.3f} rad/s², min V − V_Xstab = {e.min_margin:.2f} m/s")
