"""The rate of a signal, low-passed, and the look-ahead along it: one of each for every derivative
the monitor takes (the rear slip angle, the rear slip, |δ|, the yaw rate) (pure)."""

from __future__ import annotations

__all__ = ["RateFilter", "look_ahead"]


class RateFilter:
    """The low-passed rate (unit/s) of a signal seen at irregular times: each new sight ``x`` at ``t``
    moves ``rate`` by k = dt/(dt + ``tau``) of the way to the finite difference (x − x0)/dt since the
    last sight (x0 at t0); the first sight, and one at a time not after the last, leave it (0 at
    the start)."""

    __slots__ = ("_t", "_x", "rate", "tau")

    def __init__(self, tau: float) -> None:
        """``tau``: the low-pass time constant (s)."""
        self.tau = tau
        self.rate = 0.0
        self._x = 0.0
        self._t: float | None = None  # s, the last sight (None: never seen)

    def update(self, t: float, x: float) -> float:
        """See ``x`` at ``t`` (s); return the rate after it."""
        t0, x0 = self._t, self._x
        self._t = t
        self._x = x
        if t0 is not None and t > t0:
            dt = t - t0
            rate = self.rate
            self.rate = rate = rate + dt / (dt + self.tau) * ((x - x0) / dt - rate)  # k = dt/(dt + τ)
            return rate
        return self.rate


def look_ahead(x: float, rate: float, lead: float) -> float:
    """``x`` looked ahead by ``lead`` s along its ``rate`` (unit/s) where that rises: x + lead·rate,
    else x (a falling signal is not looked back)."""
    return x + lead * rate if rate > 0.0 else x
