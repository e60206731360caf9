"""The fast estimator backend held to the filterpy reference: x and P at every monitor cycle.

Two Monitors, ``estimator.backend`` "fast" and "filterpy", run the same samples; after each cycle
their filters' x and P must agree within TOL relative to max(1, |value|) (an absolute 1e-9 for
entries below 1). The bundled drive and one scenario of each kind of the catalogue run by
default; the whole catalogue is the slow variant.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skid_monitor.core.estimator import ACCEPTED, Estimator, EstimatorConfig, States
from skid_monitor.core.estimator.backends import FastBackend, FilterpyBackend
from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.params import defaults, validate
from skid_monitor.sim.scenarios import catalogue, scenario_seed
from skid_monitor.sim.simulator import simulate

TOL = 1e-9
DATA = Path(__file__).resolve().parents[2] / "skid_monitor" / "data"


def _deviation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


def _compare(samples: list[Any], params: Mapping[str, Any]) -> tuple[int, float, float]:
    """Cycles run, the largest deviation of x and of P between the backends."""
    fast = Monitor({**params, "estimator.backend": "fast"})
    ref = Monitor({**params, "estimator.backend": "filterpy"})
    assert isinstance(fast.est._backend, FastBackend) and isinstance(ref.est._backend, FilterpyBackend)
    n, dx, dp = 0, 0.0, 0.0
    for a, b in zip(run_offline(samples, None, fast), run_offline(samples, None, ref), strict=True):
        assert (a.skid_risk, a.status) == (b.skid_risk, b.status), a.t
        dx = max(dx, _deviation(fast.est.x, ref.est.x))
        dp = max(dp, _deviation(fast.est.P, ref.est.P))
        n += 1
    assert fast.counts() == ref.counts()  # the same samples used, the same ones gated out
    return n, dx, dp


def _scenarios(every: bool) -> Iterable[Any]:
    seen: set[str] = set()
    for sc in catalogue():
        if every or sc.kind not in seen:
            seen.add(sc.kind)
            yield pytest.param(sc, id=sc.name)


def test_bundled_drive() -> None:
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.io.param_files import load_params_file

    params = load_params_file(DATA / "sample_drive.yaml")
    with BagInput(DATA / "sample_drive.mcap", params) as source:
        samples = list(source.samples())
    n, dx, dp = _compare(samples, params)
    assert n > 1000
    assert dx < TOL and dp < TOL, (dx, dp)


def _check_scenario(sc: Any, overrides: Mapping[str, Any] | None = None) -> None:
    run = simulate(sc, seed=scenario_seed(sc))
    n, dx, dp = _compare(run.samples, validate({**run.params(), **(overrides or {})}))
    assert n > 100
    assert dx < TOL and dp < TOL, (sc.name, dx, dp)


@pytest.mark.parametrize("sc", list(_scenarios(every=False)))
def test_one_scenario_of_each_kind(sc: Any) -> None:
    _check_scenario(sc)


def test_estimated_friction() -> None:
    """With μ a filter state its row and column take part in every update."""
    sc = next(s for s in catalogue() if s.kind == "mu_drop")
    _check_scenario(sc, {"estimator.estimate_friction": True})


@pytest.mark.slow
@pytest.mark.parametrize("sc", list(_scenarios(every=True)))
def test_every_scenario(sc: Any) -> None:
    _check_scenario(sc)


def test_gate_decides_alike() -> None:
    """An innovation beyond the gate leaves both backends untouched; one inside updates both."""
    p = defaults()
    ests = [Estimator(EstimatorConfig.from_params({**p, "estimator.backend": b})) for b in ("fast", "filterpy")]
    for est in ests:
        t = 0.0
        for _ in range(50):
            w = 10.0 / 0.29
            assert est.wheels(t, w, w, w, w) == ACCEPTED
            t += 0.01
    x0 = [e.x.copy() for e in ests]
    w = 40.0 / 0.29
    assert [e.wheels(0.5, w, w, w, w) for e in ests] == ["outlier", "outlier"]
    for e, x in zip(ests, x0, strict=True):
        np.testing.assert_array_equal(e.x, x)
    w = 10.05 / 0.29
    assert [e.wheels(0.51, w, w, w, w) for e in ests] == [ACCEPTED, ACCEPTED]
    assert _deviation(ests[0].x, ests[1].x) < TOL and _deviation(ests[0].P, ests[1].P) < TOL
    assert ests[0].x[States.V_X] > x0[0][States.V_X]
