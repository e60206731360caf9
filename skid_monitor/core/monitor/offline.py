"""run_offline: time-ordered samples through a Monitor on the cycle grid k / rate_hz."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping

from skid_monitor.core.monitor.pipeline import Monitor
from skid_monitor.core.params import Value
from skid_monitor.core.result import CycleResult
from skid_monitor.core.samples import Sample

OFFLINE_MAX_GAP = 10.0  # s, the longest silence run_offline cycles through (then it skips ahead)
_isfinite = math.isfinite


def run_offline(samples: Iterable[Sample], params: Mapping[str, Value] | None = None,
                monitor: Monitor | None = None) -> Iterator[CycleResult]:
    """Run time-ordered samples through a Monitor, one cycle per tick of the grid k / rate_hz.

    The first tick is the first grid point ≥ the first sample's stamp; ticks go on until the
    last sample has been consumed. ``params`` applies to a new Monitor, or (if given) is set on
    ``monitor`` first.

    - Stamps going back by more than ``estimator.time_jump_back`` (a looped or concatenated
      recording) restart the grid from the new time, and the monitor resets its filter as the
      node does when its clock jumps back — but only when the next sample confirms the new
      timeline; a single stray old stamp is passed on and rejected as ``too_old``.
    - A silence longer than ``OFFLINE_MAX_GAP`` is cycled through for that long (the inputs go
      STALE, as in the node), then the grid skips to the next sample: an absurd stamp hours or
      years ahead costs at most ``OFFLINE_MAX_GAP · rate_hz`` cycles, never a hang.
    """
    if monitor is None:
        monitor = Monitor(params)
    elif params:
        monitor.set_params(params)
    rate = monitor.cfg.rate_hz
    jump = monitor.cfg.estimator.time_jump_back
    k: int | None = None
    it = iter(samples)
    nxt = next(it, None)
    while nxt is not None:
        s, nxt = nxt, next(it, None)
        st = s.t
        if not _isfinite(st):
            monitor.push(s)
            continue
        if k is None:
            k = math.ceil(st * rate - 1e-9)
        elif st < k / rate - jump:
            if nxt is None or not (_isfinite(nxt.t) and nxt.t < k / rate - jump):
                monitor.push(s)  # a stray old stamp, not a new timeline: rejected as too_old
                continue
            yield monitor.cycle(k / rate)  # flush what is due before the jump
            k = math.ceil(st * rate - 1e-9)
        k_end = k + int(OFFLINE_MAX_GAP * rate)
        while k / rate < st and k < k_end:
            yield monitor.cycle(k / rate)
            k += 1
        if k / rate < st:
            k = math.ceil(st * rate - 1e-9)  # skip the rest of a long silence
        monitor.push(s)
    if k is not None:
        while monitor.buffered():
            yield monitor.cycle(k / rate)
            k += 1
