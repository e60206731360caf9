"""The result table (CSV) and the skid-risk events, shared by replay, canlog and scenarios."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from skid_monitor.core.result import CycleResult

# INTERFACE.md columns first (a contract), then extras users asked for.
COLUMNS: tuple[str, ...] = (
    "t", "v_x", "omega_z", "slip_ratio", "front_slip_angle", "sideslip_angle", "phi",
    "epsilon_z", "v_xstab", "skid_risk", "status",
    "raw_risk", "rear_slip_angle", "level", "message",
)


def _num(x: float) -> str:
    # repr of a float is the shortest text that reads back as the same value; 'nan', 'inf', '-inf'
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
    """Writes cycle results as the INTERFACE.md table, one row per cycle, as it goes.

    The text is what ``csv.writer(stream, lineterminator="\n").writerow(row(r))`` writes; the
    lines are put together here (floats with repr, the text fields quoted by the csv module once
    per distinct text), which is about twice as fast.
    """

    _QUOTED_MAX = 4096  # distinct texts remembered

    def __init__(self, stream: IO[str]) -> None:
        self._w = csv.writer(stream, lineterminator="\n")
        self._stream = stream
        self._write = stream.write
        self._quoted: dict[str, str] = {}
        self._w.writerow(COLUMNS)

    def _q(self, text: str) -> str:
        """``text`` as the csv module writes a field (quoted when it has to be)."""
        q = self._quoted.get(text)
        if q is None:
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerow(("", text))  # not the only field, as in a row
            q = buf.getvalue()[1:-1]
            if len(self._quoted) >= self._QUOTED_MAX:
                self._quoted.clear()
            self._quoted[text] = q
        return q

    def write(self, r: CycleResult) -> None:
        q = self._q
        self._write(",".join(map(repr, map(float, (
            r.t, r.v_x, r.omega_z, r.slip_ratio, r.front_slip_angle, r.sideslip_angle, r.phi, r.epsilon_z,
            r.v_xstab))))
            + (",1," if r.skid_risk else ",0,") + q(r.status) + (",1," if r.raw_risk else ",0,")
            + repr(float(r.rear_slip_angle)) + "," + q(r.level.name) + "," + q(r.message) + "\n")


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
