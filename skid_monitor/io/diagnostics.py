"""When /diagnostics goes out, without ROS: ``DiagnosticsSchedule``, for the node (on the node clock)
and the output bag (``bag.writer``, on the input clock) alike."""

from __future__ import annotations

__all__ = ["MIN_INTERVAL", "DiagnosticsSchedule"]

MIN_INTERVAL = 0.1  # s: /diagnostics never faster than 10 Hz
_EPS = 1e-6  # s, slack for times that are sums of float steps (50 cycles of 0.02 s ≈ 1 s)


class DiagnosticsSchedule:
    """When /diagnostics goes out, on one clock (s): once per ``period`` and at once when the level
    changes, but never sooner than ``min_interval`` after the last report.

    ``due(t, level)`` asks, ``sent(t, level)`` records a report (``step`` does both). A report is due
    at the first call, when the clock went back (a bag loop, a sim restart), ``period`` after the
    last one, or when ``level`` differs from the last one reported and ``min_interval`` has passed;
    a level change inside ``min_interval`` waits for it, and one that has reverted by then is not
    reported on its own. Status or stale-input changes at the same level wait for the period.
    """

    def __init__(self, period: float = 1.0, min_interval: float = MIN_INTERVAL) -> None:
        if not period > 0.0 or not min_interval >= 0.0:
            raise ValueError(f"period must be > 0 and min_interval >= 0, got {period!r}, {min_interval!r}")
        self.period = period  # s
        self.min_interval = min(min_interval, period)  # s
        self.last_t: float | None = None  # s, the last report's time
        self.last_level: int | None = None  # its level
        self.reports = 0  # reports recorded

    def due(self, t: float, level: int) -> bool:
        """Whether a report at ``t`` (s) of a status at ``level`` is due."""
        last = self.last_t
        if last is None or t < last:
            return True
        since = t - last + _EPS
        return since >= self.period or (level != self.last_level and since >= self.min_interval)

    def sent(self, t: float, level: int) -> None:
        """Record a report at ``t`` (s) with ``level``."""
        self.last_t, self.last_level = t, int(level)
        self.reports += 1

    def step(self, t: float, level: int) -> bool:
        """``due``, recorded as sent when it is."""
        if self.due(t, level):
            self.sent(t, level)
            return True
        return False
