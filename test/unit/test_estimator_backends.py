"""The fast estimator backend held to the filterpy reference: x and P at every monitor cycle.

Two Monitors, ``estimator.backend`` "fast" and "filterpy", run the same samples; after each cycle
their filters' x and P must agree within TOL relative to max(1, |value|) (an absolute 1e-9 for
entries below 1). Here the bundled drive and one scenario with μ estimated; the scenario catalogue
(one scenario of each kind, and the whole of it as the slow variant) in
test/integration/test_estimator_catalogue.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from backend_pair import TOL, check_scenario, compare, deviation

from skid_monitor.core.estimator import ACCEPTED, Estimator, EstimatorConfig, States
from skid_monitor.core.params import defaults
from skid_monitor.sim.scenarios import catalogue

DATA = Path(__file__).resolve().parents[2] / "skid_monitor" / "data"


def test_bundled_drive() -> None:
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.io.param_files import load_params_file

    params = load_params_file(DATA / "sample_drive.yaml")
    with BagInput(DATA / "sample_drive.mcap", params) as source:
        samples = list(source.samples())
    n, dx, dp = compare(samples, params)
    assert n > 1000
    assert dx < TOL and dp < TOL, (dx, dp)


def test_estimated_friction() -> None:
    """With μ a filter state its row and column take part in every update."""
    sc = next(s for s in catalogue() if s.kind == "mu_drop")
    check_scenario(sc, {"estimator.estimate_friction": True})


@pytest.mark.parametrize("backend", ["fast", "compiled"])
def test_gate_decides_alike(backend: str) -> None:
    """An innovation beyond the gate leaves the backend and the filterpy reference untouched; one
    inside updates both alike."""
    p = defaults()
    ests = [Estimator(EstimatorConfig.from_params({**p, "estimator.backend": b})) for b in (backend, "filterpy")]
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
    assert deviation(ests[0].x, ests[1].x) < TOL and deviation(ests[0].P, ests[1].P) < TOL
    assert ests[0].x[States.V_X] > x0[0][States.V_X]
