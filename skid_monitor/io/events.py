"""Skid-risk events: the spans of cycles with the published flag true, shared by replay, canlog and scenarios."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from skid_monitor.core.result import CycleResult

__all__ = ["Event", "EventTracker", "events", "format_events"]


@dataclass(slots=True)
class Event:
    """One skid-risk episode: the published flag true from ``start`` to ``end`` (s)."""

    start: float
    end: float
    peak_epsilon_z: float  # rad/s², largest ε_z while flagged
    min_margin: float  # m/s, smallest V − V_Xstab while flagged (negative inside the hysteresis)

    @property
    def duration(self) -> float:
        """s from the first to the last flagged cycle."""
        return self.end - self.start


class EventTracker:
    """Turns a stream of cycle results into skid-risk events (incrementally)."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self._open: Event | None = None

    def add(self, r: CycleResult) -> None:
        """Take the next cycle: it extends the open event, opens one, or closes it."""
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
