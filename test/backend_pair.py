"""Two estimator backends (by default "fast" against the reference "filterpy") run side by side on
the same samples, for test/unit/test_estimator_backends.py, test/unit/test_estimator_compiled.py and
test/integration/test_estimator_catalogue.py."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pytest

from skid_monitor.core.estimator.backends import CompiledBackend, FastBackend, FilterpyBackend
from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.params import validate
from skid_monitor.sim.scenarios import catalogue, scenario_seed, simulate_with
from skid_monitor.sim.simulator import simulate

TOL = 1e-9


def deviation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


CLASSES = {"fast": FastBackend, "filterpy": FilterpyBackend, "compiled": CompiledBackend}


def compare(samples: list[Any], params: Mapping[str, Any], backend: str = "fast",
            reference: str = "filterpy", flags: list[bool] | None = None) -> tuple[int, float, float]:
    """Cycles run, the largest deviation of x and of P between ``backend`` and ``reference``; the
    flags and status of every cycle, and the counts at the end, identical (``flags``: gets the
    skid-risk flag of every cycle)."""
    fast = Monitor({**params, "estimator.backend": backend})
    ref = Monitor({**params, "estimator.backend": reference})
    assert isinstance(fast.est._backend, CLASSES[backend]) and isinstance(ref.est._backend, CLASSES[reference])
    n, dx, dp = 0, 0.0, 0.0
    for a, b in zip(run_offline(samples, None, fast), run_offline(samples, None, ref), strict=True):
        assert (a.skid_risk, a.status) == (b.skid_risk, b.status), a.t
        if flags is not None:
            flags.append(bool(a.skid_risk))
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


def check_scenario(sc: Any, overrides: Mapping[str, Any] | None = None, backend: str = "fast",
                   sim: str = "std", flags: list[bool] | None = None) -> None:
    """``backend`` held to filterpy on the scenario's run on simulator ``sim`` ("std", "mb")."""
    run = simulate(sc, seed=scenario_seed(sc)) if sim == "std" else simulate_with(sim, sc, seed=scenario_seed(sc))
    n, dx, dp = compare(run.samples, validate({**run.params(), **(overrides or {})}), backend, flags=flags)
    assert n > 100
    assert dx < TOL and dp < TOL, (sc.name, dx, dp)
