"""Two estimator backends (by default "fast" against the reference "filterpy") run side by side on
the same samples, for test/unit/test_estimator_backends.py, test/unit/test_estimator_compiled.py and
test/integration/test_estimator_catalogue.py."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pytest

from skid_monitor.core.estimator import States
from skid_monitor.core.estimator.backends import CompiledBackend, FastBackend, FilterpyBackend
from skid_monitor.core.model import StabilityModel
from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.monitor.status import clamp_slip
from skid_monitor.core.params import validate
from skid_monitor.sim.scenarios import catalogue, scenario_seed, simulate_with
from skid_monitor.sim.simulator import simulate

TOL = 1e-9


def deviation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


CLASSES = {"fast": FastBackend, "filterpy": FilterpyBackend, "compiled": CompiledBackend}


def relative(a: float, b: float) -> float:
    """|a − b|/|b| (0 when a and b are the same infinity or both nan)."""
    if a == b or (a != a and b != b):
        return 0.0
    return abs(a - b) / abs(b) if b != 0.0 else abs(a)


def compiled_model(monitor: Monitor) -> StabilityModel:
    """The monitor's StabilityModel on the compiled V_Xstab (``backend="compiled"``): the monitor's
    own when it builds it so (from ``estimator.backend``), else one put in its place."""
    if monitor.model.backend != "compiled":
        cfg = monitor.cfg
        monitor.model = StabilityModel(cfg.vehicle, cfg.equations, cfg.v_lo, cfg.v_hi, backend="compiled")
    return monitor.model


def kernels_hold(monitor: Monitor, reference: StabilityModel, a: Any) -> tuple[float, float]:
    """The compiled kernels of ``monitor`` (estimator.backend: compiled) against their Python references
    at this cycle: the relative deviation of the gate's forecast (at the gate's latest arguments and the
    filter's state) and of the cycle's V_Xstab (on its own inputs)."""
    est, args = monitor.est, monitor._gate._ahead
    d_forecast = 0.0
    if args[1] > 0.0 and est.x[States.V_X] > 0.0:  # the gate has set them (μ > 0) and v_x > 0, as the gate asks it
        kernel = est.forecast_rear_angle(*args)
        ahead, est._ahead = est._ahead, None  # the reference: forecast.rear_angle_ahead
        try:
            d_forecast = relative(kernel, est.forecast_rear_angle(*args))
        finally:
            est._ahead = ahead
    d_vxstab = 0.0
    if a.v_xstab == a.v_xstab:  # evaluated this cycle
        s = clamp_slip(a.slip_ratio)[0]
        d_vxstab = relative(a.v_xstab, reference.v_xstab(a.omega_z, a.phi, s, a.front_slip_angle))
    return d_forecast, d_vxstab


def compare(samples: list[Any], params: Mapping[str, Any], backend: str = "fast",
            reference: str = "filterpy", flags: list[bool] | None = None) -> tuple[int, float, float]:
    """Cycles run, the largest deviation of x and of P between ``backend`` and ``reference``; the
    flags and status of every cycle, and the counts at the end, identical (``flags``: gets the
    skid-risk flag of every cycle). For ``compiled``, its forecast and V_Xstab held to their Python
    references at every cycle too (``kernels_hold``: within TOL)."""
    fast = Monitor({**params, "estimator.backend": backend})
    ref = Monitor({**params, "estimator.backend": reference})
    assert isinstance(fast.est._backend, CLASSES[backend]) and isinstance(ref.est._backend, CLASSES[reference])
    compiled = backend == "compiled"
    if compiled:
        compiled_model(fast)
        python_model = StabilityModel(fast.cfg.vehicle, fast.cfg.equations, fast.cfg.v_lo, fast.cfg.v_hi)
    n, dx, dp, forecasts = 0, 0.0, 0.0, 0
    for a, b in zip(run_offline(samples, None, fast), run_offline(samples, None, ref), strict=True):
        assert (a.skid_risk, a.status) == (b.skid_risk, b.status), a.t
        if flags is not None:
            flags.append(bool(a.skid_risk))
        dx = max(dx, deviation(fast.est.x, ref.est.x))
        dp = max(dp, deviation(fast.est.P, ref.est.P))
        if compiled:
            d_forecast, d_vxstab = kernels_hold(fast, python_model, a)
            assert d_forecast < TOL and d_vxstab < TOL, (a.t, d_forecast, d_vxstab)
            forecasts += fast._gate._ahead[1] > 0.0 and fast.est.x[States.V_X] > 0.0
        n += 1
    if compiled:
        # the forecast's kernel ran on the drive (the gate forecasts with the accelerometer only)
        assert forecasts > n // 4 or fast.est.acceleration_in_use() is None, (n, forecasts)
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
