"""The node's /diagnostics beyond the monitor's own status: when to publish, input rates and how
levels combine.

No rclpy here (statuses are (level, name, message, hardware_id, values) tuples, the node turns them
into ``DiagnosticStatus``). Conventions (ROS diagnostics, diagnostic_updater): a status name
``"<node>: <task>"``, the node's name or, with ``diagnostics.use_fqn``, its fully qualified name
(``io.outputs.status_name``); ERROR for the node's own faults. ``DiagnosticsSchedule``
(``io.diagnostics``, here for the node) decides when a report goes out, for the node (node clock)
and the output bag (input clock) alike.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping

from skid_monitor.core.result import Level
from skid_monitor.io.diagnostics import MIN_INTERVAL, DiagnosticsSchedule

__all__ = ["MIN_INTERVAL", "RATE_INPUTS", "DiagnosticsSchedule", "FrequencyStatus", "worst"]

RATE_INPUTS = ("wheel_speeds", "imu", "steering_angle", "road_friction", "vehicle_speed", "can")
Status = tuple[int, str, str, str, list[tuple[str, str]]]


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
