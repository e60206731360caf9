"""The node's /diagnostics beyond the monitor's own status: when to publish, input rates and how
levels combine.

No rclpy here (statuses are (level, name, message, hardware_id, values) tuples, the node turns them
into ``DiagnosticStatus``). Conventions (ROS diagnostics, diagnostic_updater): a status name
``"<node>: <task>"``, the node's name or, with ``diagnostics.use_fqn``, its fully qualified name
(``io.outputs.status_name``); ERROR for the node's own faults. ``DiagnosticsSchedule`` decides when a
report goes out, for the node (node clock) and the output bag (input clock) alike.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping

from skid_monitor.core.result import Level

__all__ = ["MIN_INTERVAL", "RATE_INPUTS", "DiagnosticsSchedule", "FrequencyStatus", "worst"]

MIN_INTERVAL = 0.1  # s: /diagnostics never faster than 10 Hz
_EPS = 1e-6  # s, slack for times that are sums of float steps (50 cycles of 0.02 s ≈ 1 s)

RATE_INPUTS = ("wheel_speeds", "imu", "steering_angle", "road_friction", "vehicle_speed", "can")
Status = tuple[int, str, str, str, list[tuple[str, str]]]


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


def worst(a: Level, b: Level) -> Level:
    """The level of two parts together: ERROR (a fault of the node, e.g. a CAN channel that cannot
    be opened) wins over STALE (inputs missing, which such a fault explains), else the higher."""
    if Level.ERROR in (a, b):
        return Level.ERROR
    return Level(max(int(a), int(b)))


class FrequencyStatus:
    """The measured rate of one input over a window, checked against an expected rate, as
    diagnostic_updater's FrequencyStatus does (min = max = expected, with a tolerance):

    - no message in the window: ERROR "No events recorded." (OK with "no expected rate set");
    - below expected·(1 − tolerance): WARN "Frequency too low.";
    - above expected·(1 + tolerance): WARN "Frequency too high.";
    - else OK "Desired frequency met". ``expected`` 0: only measured, always OK.

    ``count()`` is the input's cumulative message count; ``clock()`` steady seconds.
    """

    def __init__(self, name: str, count: Callable[[], int], expected: float, tolerance: float, window: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.name, self.count, self.clock = name, count, clock
        self.expected, self.tolerance, self.window = expected, tolerance, window
        self._history: deque[tuple[float, int]] = deque([(clock(), count())])
        self._started = self._history[0]

    def set_limits(self, expected: float, tolerance: float, window: float) -> None:
        self.expected, self.tolerance, self.window = expected, tolerance, window

    def measure(self) -> tuple[float, int, float]:
        """(rate Hz, messages in the window, window length s) now; the window's start is kept."""
        now, n = self.clock(), self.count()
        hist = self._history
        hist.append((now, n))
        while len(hist) > 2 and now - hist[1][0] >= self.window:
            hist.popleft()
        t0, n0 = hist[0]
        span = now - t0
        events = n - n0
        return (events / span if span > 0 else 0.0), events, span

    def status(self, status_name: str, hardware_id: str) -> Status:
        rate, events, span = self.measure()
        exp, tol = self.expected, self.tolerance
        total = self.count() - self._started[1]
        if exp <= 0.0:
            level = Level.OK
            message = (f"{rate:.3g} Hz" if events else "no messages") + " (no expected rate set)"
        elif events == 0:
            level, message = Level.ERROR, "No events recorded."
        elif rate < exp * (1.0 - tol):
            level, message = Level.WARN, "Frequency too low."
        elif rate > exp * (1.0 + tol):
            level, message = Level.WARN, "Frequency too high."
        else:
            level, message = Level.OK, "Desired frequency met"
        values = [("Events in window", str(events)), ("Events since startup", str(total)),
                  ("Duration of window (s)", f"{span:.6g}"), ("Actual frequency (Hz)", f"{rate:.6g}")]
        if exp > 0.0:
            values += [("Target frequency (Hz)", f"{exp:.6g}"),
                       ("Minimum acceptable frequency (Hz)", f"{exp * (1.0 - tol):.6g}"),
                       ("Maximum acceptable frequency (Hz)", f"{exp * (1.0 + tol):.6g}")]
        return int(level), status_name, message, hardware_id, values


def expected_rates(params: Mapping[str, object]) -> dict[str, float]:
    """Input name → ``diagnostics.rate.<input>`` (Hz; 0: not checked)."""
    return {name: float(params[f"diagnostics.rate.{name}"]) for name in RATE_INPUTS}  # type: ignore[arg-type]
