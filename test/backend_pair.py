"""The two estimator backends ("fast", "filterpy") run side by side on the same samples, for
test/unit/test_estimator_backends.py and test/integration/test_estimator_catalogue.py."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pytest

from skid_monitor.core.estimator.backends import FastBackend, FilterpyBackend
from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.params import validate
from skid_monitor.sim.scenarios import catalogue, scenario_seed
from skid_monitor.sim.simulator import simulate

TOL = 1e-9


def deviation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


def compare(samples: list[Any], params: Mapping[str, Any]) -> tuple[int, float, float]:
    """Cycles run, the largest deviation of x and of P between the backends."""
    fast = Monitor({**params, "estimator.backend": "fast"})
    ref = Monitor({**params, "estimator.backend": "filterpy"})
    assert isinstance(fast.est._backend, FastBackend) and isinstance(ref.est._backend, FilterpyBackend)
    n, dx, dp = 0, 0.0, 0.0
    for a, b in zip(run_offline(samples, None, fast), run_offline(samples, None, ref), strict=True):
        assert (a.skid_risk, a.status) == (b.skid_risk, b.status), a.t
        dx = max(dx, deviation(fast.est.x, ref.est.x))
        dp = max(dp, deviation(fast.est.P, ref.est.P))
        n += 1
    assert fast.counts() == ref.counts()  # the same samples used, the same ones gated out
    return n, dx, dp


def scenarios(every: bool) -> Iterable[Any]:
    seen: set[str] = set()
    for sc in catalogue():
        if every or sc.kind not in seen:
            seen.add(sc.kind)
            yield pytest.param(sc, id=sc.name)


def check_scenario(sc: Any, overrides: Mapping[str, Any] | None = None) -> None:
    run = simulate(sc, seed=scenario_seed(sc))
    n, dx, dp = compare(run.samples, validate({**run.params(), **(overrides or {})}))
    assert n > 100
    assert dx < TOL and dp < TOL, (sc.name, dx, dp)
