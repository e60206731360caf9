"""Skid-risk events and understeer episodes: spans of cycles, shared by replay, canlog and scenarios.

A skid-risk event is a span of cycles with the published flag true (with the gate's reason and the φ
in use, its σ and source, of its first cycle); an understeer episode a span
with status ``understeer`` (the front axle sliding, the rear gripping: never skid risk). The peaks
are taken over the finite values only; a peak with no finite value in its span is ``nan`` (printed
``n/a``), never ±inf.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from skid_monitor.core.result import CycleResult, Status

__all__ = ["Episode", "Event", "EventTracker", "events", "format_events", "understeer_episodes"]

_NAN = math.nan
_isfinite = math.isfinite


@dataclass(slots=True)
class Event:
    """One skid-risk episode: the published flag true from ``start`` to ``end`` (s)."""

    start: float
    end: float
    peak_epsilon_z: float  # rad/s², largest finite ε_z while flagged (nan: none finite)
    min_margin: float  # m/s, smallest finite V − V_Xstab while flagged (negative inside the hysteresis; nan: none)
    reason: str = ""  # the gate's rule that raised the flag (the ``reason`` of the event's first cycle)
    phi: float = _NAN  # the φ in use at the event's first cycle (1)
    phi_std: float = _NAN  # its σ (1; 0: told by road_friction, taken as exact; nan: unknown)
    phi_source: str = ""  # where it came from: told, learned or prior (core.result.PhiSource)

    @property
    def duration(self) -> float:
        """s from the first to the last flagged cycle."""
        return self.end - self.start


@dataclass(slots=True)
class Episode:
    """One understeer episode: status ``understeer`` from ``start`` to ``end`` (s)."""

    start: float
    end: float
    peak_front_slip: float  # rad, largest front tyre slip angle |α_f| in it (nan: not reported)

    @property
    def duration(self) -> float:
        """s from the first to the last understeer cycle."""
        return self.end - self.start


def _max(a: float, b: float) -> float:
    """The larger of two values where ``b`` counts only when finite (``a`` may be nan: none yet)."""
    if not _isfinite(b):
        return a
    return b if a != a or b > a else a


class EventTracker:
    """Turns a stream of cycle results into skid-risk events and understeer episodes (incrementally)."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self.understeer: list[Episode] = []
        self._open: Event | None = None
        self._open_us: Episode | None = None

    def add(self, r: CycleResult) -> None:
        """Take the next cycle: it extends the open event or episode, opens one, or closes it."""
        if r.skid_risk:
            margin = r.v_x - r.v_xstab
            if self._open is None:
                self._open = Event(r.t, r.t, _NAN, _NAN, r.reason, r.phi, r.phi_std, r.phi_source)
                self.events.append(self._open)
            ev = self._open
            ev.end = r.t
            ev.peak_epsilon_z = _max(ev.peak_epsilon_z, r.epsilon_z)
            if _isfinite(margin):
                ev.min_margin = margin if ev.min_margin != ev.min_margin else min(ev.min_margin, margin)
        else:
            self._open = None
        if r.status == Status.UNDERSTEER:
            if self._open_us is None:
                self._open_us = Episode(r.t, r.t, _NAN)
                self.understeer.append(self._open_us)
            us = self._open_us
            us.end = r.t
            us.peak_front_slip = _max(us.peak_front_slip, r.extras.get("front_tyre_slip", _NAN))
        else:
            self._open_us = None

    def add_batch(self, results: Iterable[CycleResult]) -> None:
        """:meth:`add` each of ``results``, in order."""
        add = self.add
        for r in results:
            add(r)


def events(results: Iterable[CycleResult]) -> list[Event]:
    """All skid-risk events of a run."""
    tracker = EventTracker()
    for r in results:
        tracker.add(r)
    return tracker.events


def understeer_episodes(results: Iterable[CycleResult]) -> list[Episode]:
    """All understeer episodes of a run."""
    tracker = EventTracker()
    for r in results:
        tracker.add(r)
    return tracker.understeer


def _num(x: float, fmt: str, unit: str) -> str:
    return f"{x:{fmt}} {unit}" if _isfinite(x) else "n/a"


def _phi_text(e: Event) -> str:
    """', φ = 0.45 (told)', ', φ = 0.90 ± 0.45 (prior)': the φ at the event's start, its σ when above 0."""
    if not e.phi_source:
        return ""
    phi = f"{e.phi:.2f}" if _isfinite(e.phi) else "n/a"
    sigma = f" ± {e.phi_std:.2f}" if _isfinite(e.phi_std) and e.phi_std > 0.0 else ""
    return f", φ = {phi}{sigma} ({e.phi_source})"


def format_events(evts: list[Event], understeer: list[Episode] | None = None) -> Iterator[str]:
    """Human-readable lines, one per event (then one per understeer episode when given). A peak
    without a finite value in its span prints as ``n/a``; the φ is the one in use at the event's start,
    with its σ (when above 0) and source."""
    if not evts:
        yield "no skid-risk events"
    else:
        yield f"{len(evts)} skid-risk event(s):"
        for i, e in enumerate(evts, 1):
            yield (f"  {i}: t = {e.start:.2f} … {e.end:.2f} s ({e.duration:.2f} s), "
                   f"peak ε_z = {_num(e.peak_epsilon_z, '.3f', 'rad/s²')}, "
                   f"min V − V_Xstab = {_num(e.min_margin, '.2f', 'm/s')}"
                   + (f", raised by {e.reason}" if e.reason else "") + _phi_text(e))
    if understeer:
        yield f"{len(understeer)} understeer episode(s) (front axle sliding, not skid risk):"
        for i, u in enumerate(understeer, 1):
            peak = math.degrees(u.peak_front_slip)
            yield (f"  {i}: t = {u.start:.2f} … {u.end:.2f} s ({u.duration:.2f} s), "
                   f"peak front slip angle = {_num(peak, '.1f', '°')}")
