"""Per-cycle cost of the estimator and of the whole Monitor.cycle with realistic 100 Hz inputs.

Inputs: the simulator's standard power-oversteer run (wheel speeds 50 Hz, gyro, steering and IMU at
100 Hz, with their phases), replayed on the 100 Hz grid. The estimator figure is the time one
cycle's samples take through ``Estimator.predict_and_observe`` (backend ``fast``, next to the
``filterpy`` reference backend); the monitor figure is the whole ``Monitor.cycle`` (filter + ε_z +
V_Xstab + gate + status + CycleResult). Baselines: filterpy's ``ExtendedKalmanFilter.update`` for
one scalar measurement against the fast backend's, and a filterpy ``UnscentedKalmanFilter.predict``
of the same process model against the EKF prediction (why an EKF). The compiled backend (numba
kernels, ``estimator.backend: compiled``) beside the fast one in the same run: per cycle, per
scalar update, per covariance step, per prediction and per forecast of the gate; the compiled
Monitor.cycle with the compiled V_Xstab (``StabilityModel(backend="compiled")``) too.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Mapping
from types import SimpleNamespace
from typing import Any

from benchmarks import BenchRow, median_us, time_call

AREA = "estimator"


def _grouped(samples: list[Any], rate: float) -> list[tuple[float, list[Any]]]:
    """Samples grouped per cycle tick k/rate (those with stamp in ((k-1)/rate, k/rate])."""
    groups: list[tuple[float, list[Any]]] = []
    k: int | None = None
    cur: list[Any] = []
    for s in samples:
        kk = math.ceil(s.t * rate - 1e-9)
        if k is None:
            k = kk
        while kk > k:
            groups.append((k / rate, cur))
            cur = []
            k += 1
        cur.append(s)
    if k is not None:
        groups.append((k / rate, cur))
    return groups


def _observation(s: Any, ratio: float) -> tuple[Any, tuple[float, ...]]:
    """The estimator's (kind, z) of a sample, as the monitor hands it over."""
    from skid_monitor.core.estimator import ObservationKind
    from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

    if isinstance(s, WheelSpeeds):
        return ObservationKind.WHEELS, (s.fl, s.fr, s.rl, s.rr)
    if isinstance(s, YawRate):
        return ObservationKind.YAW_RATE, (s.r,)
    if isinstance(s, Steering):
        return ObservationKind.STEERING, (s.angle / ratio,)
    if isinstance(s, Acceleration):
        return ObservationKind.ACCELERATION, (s.ax, s.ay)
    raise TypeError(type(s).__name__)


def _estimator_costs(samples: list[Any], params: Mapping[str, Any], backend: str, repeat: int) -> list[float]:
    from skid_monitor.core.estimator import Estimator, EstimatorConfig

    ratio = float(params["steering_ratio"])
    groups = [[(s.t, *_observation(s, ratio)) for s in g] for _t, g in _grouped(samples, float(params["rate_hz"]))]
    cfg = EstimatorConfig.from_params({**params, "estimator.backend": backend})
    clock = time.perf_counter
    cost: list[float] = []
    for _ in range(repeat):
        observe = Estimator(cfg).predict_and_observe
        for group in groups:
            t0 = clock()
            for t, kind, z in group:
                observe(t, kind, z)
            cost.append(clock() - t0)
    return cost


def _monitor_costs(samples: list[Any], params: Mapping[str, Any], repeat: int, backend: str = "fast") -> list[float]:
    from skid_monitor.core.model import StabilityModel
    from skid_monitor.core.monitor import Monitor

    params = {**params, "estimator.backend": backend}
    groups = _grouped(samples, float(params["rate_hz"]))
    clock = time.perf_counter
    cost: list[float] = []
    for _ in range(repeat):
        m = Monitor(params)
        if backend == "compiled" and m.model.backend != "compiled":  # a monitor that builds it from cfg.equations
            cfg = m.cfg  # alone: its V_Xstab on the compiled kernel as the switch names it
            m.model = StabilityModel(cfg.vehicle, cfg.equations, cfg.v_lo, cfg.v_hi, backend="compiled")
        for t, group in groups:
            for s in group:
                m.push(s)
            t0 = clock()
            m.cycle(t)
            cost.append(clock() - t0)
    return cost


def _filterpy_baselines() -> dict[str, float]:
    """Median µs per call: the scalar update of the fast, compiled and filterpy backends, one
    covariance step (P ← F·P·Fᵀ + Q) of fast and compiled, the 10 ms EKF prediction (fast and
    compiled process model) and filterpy's UKF prediction."""
    import numpy as np
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    from skid_monitor.core.estimator import N_STATES, Estimator, EstimatorConfig, States
    from skid_monitor.core.estimator.backends import CompiledBackend, FastBackend, FilterpyBackend
    from skid_monitor.core.params import defaults

    est = Estimator(EstimatorConfig.from_params(defaults()))
    est_c = Estimator(EstimatorConfig.from_params({**defaults(), "estimator.backend": "compiled"}))
    x0 = np.array([15.0, 0.1, 0.2, 0.0, 0.0, 0.8])
    for e in (est, est_c):
        e.x[:] = x0
        e.initialised = True
        e.steering_angle = 0.04
    P0 = est.P.copy()
    P0[States.FRICTION, States.FRICTION] = 1e-4  # the UKF needs a positive-definite P (μ is frozen by default)
    H = np.array([1.0, 0.04, 0.05, 0.0, 0.0, 0.0])
    ph = (P0 @ H).tolist()
    S = float(H @ P0 @ H) + 1e-4
    F = np.eye(N_STATES)
    est._process.transition(F, x0, 0.005, est._inputs())
    Q = est._Q * 0.005
    out: dict[str, float] = {}
    for name, cls in (("fast", FastBackend), ("compiled", CompiledBackend), ("filterpy", FilterpyBackend)):
        b = cls(x0.copy(), P0.copy())
        b.ph[:] = ph

        def update(b: Any = b) -> None:
            b.P[:] = P0
            b.update(H, ph, S, 15.0, 15.0, 1e-4)

        def step(b: Any = b) -> None:
            b.P[:] = P0
            b.propagate(F, Q, 1)

        out[f"update {name}"] = median_us(time_call(update))
        if name != "filterpy":
            out[f"step {name}"] = median_us(time_call(step))

    row = tuple(H.tolist())
    obs = SimpleNamespace(admits=None, name="bench")  # an observation row that admits every z, not prebuilt
    for name, e in (("fast", est), ("compiled", est_c)):

        def ekf_predict(e: Any = e) -> None:
            e.P[:] = P0
            e.x[:] = x0
            e.predict(0.01)

        def gated_update(e: Any = e) -> None:  # the estimator's whole scalar update: P·H, S, gate, Joseph
            e.P[:] = P0
            e._observe(obs, 15.0, (15.0, row), 1e-4)

        out[f"predict {name}"] = median_us(time_call(ekf_predict))
        out[f"gated {name}"] = median_us(time_call(gated_update))

    process, u = est._process, est._inputs()

    def fx(x: np.ndarray, dt: float) -> np.ndarray:
        out = x.copy()
        process.predict(out, dt, u)
        return out

    ukf = UnscentedKalmanFilter(N_STATES, 1, 0.01, hx=lambda x: x[:1], fx=fx,
                                points=MerweScaledSigmaPoints(N_STATES, 0.1, 2.0, 0.0))
    ukf.Q = np.eye(N_STATES) * 1e-3

    def ukf_predict() -> None:
        ukf.x = x0.copy()
        ukf.P = P0.copy()
        ukf.predict()

    out["predict ukf"] = median_us(time_call(ukf_predict, repeat=500))
    for name, e in (("fast", est), ("compiled", est_c)):  # the gate's forecast: 15 Euler steps ahead

        def forecast(e: Any = e) -> None:
            e.forecast_rear_angle(0.3, 0.6, 1.5, 4.0, 0.55, 0.05)

        out[f"forecast {name}"] = median_us(time_call(forecast))
    return out


def run(quick: bool = False) -> list[BenchRow]:
    from skid_monitor.core.params import validate
    from skid_monitor.sim import simulator as sim

    r = sim.simulate(sim.standard_power_oversteer(), seed=0)
    params = validate(dict(r.params()))
    repeat = 1 if quick else 3
    est_cost = _estimator_costs(r.samples, params, "fast", repeat)
    ref_cost = _estimator_costs(r.samples, params, "filterpy", 1)
    comp_cost = _estimator_costs(r.samples, params, "compiled", repeat)  # the kernels compiled or loaded
    mon_cost = _monitor_costs(r.samples, params, repeat)
    mon_comp = _monitor_costs(r.samples, params, repeat, "compiled")
    us = _filterpy_baselines()
    p95 = statistics.quantiles(mon_cost, n=20)[-1] * 1e6
    return [
        BenchRow(AREA, "estimator per cycle (median, 100 Hz sim inputs)", median_us(est_cost), "µs",
                 "estimator.backend filterpy", median_us(ref_cost), target="≤ 40 µs"),
        BenchRow(AREA, "estimator per cycle, backend compiled (median)", median_us(comp_cost), "µs",
                 "estimator.backend fast", median_us(est_cost)),
        BenchRow(AREA, "Monitor.cycle per cycle (median)", median_us(mon_cost), "µs", target="≤ 60 µs"),
        BenchRow(AREA, "Monitor.cycle per cycle, backend compiled (median)", median_us(mon_comp), "µs",
                 "Monitor.cycle, backend fast", median_us(mon_cost)),
        BenchRow(AREA, "Monitor.cycle per cycle (95th percentile)", p95, "µs"),
        BenchRow(AREA, "scalar update, Joseph form (fast backend)", us["update fast"], "µs", "filterpy EKF.update",
                 us["update filterpy"]),
        BenchRow(AREA, "scalar update, Joseph form (compiled backend)", us["update compiled"], "µs",
                 "fast backend", us["update fast"]),
        BenchRow(AREA, "Estimator._observe: P·H, S, gate, Joseph (compiled: one call)", us["gated compiled"], "µs",
                 "fast backend", us["gated fast"]),
        BenchRow(AREA, "covariance step P ← F·P·Fᵀ + Q (compiled backend)", us["step compiled"], "µs",
                 "fast backend", us["step fast"]),
        BenchRow(AREA, "EKF predict 10 ms (analytic Jacobian)", us["predict fast"], "µs", "filterpy UKF.predict",
                 us["predict ukf"]),
        BenchRow(AREA, "EKF predict 10 ms (compiled process model and step)", us["predict compiled"], "µs",
                 "fast backend", us["predict fast"]),
        BenchRow(AREA, "gate forecast, Estimator.forecast_rear_angle (compiled: one call)", us["forecast compiled"],
                 "µs", "fast backend (forecast.rear_angle_ahead)", us["forecast fast"]),
    ]


if __name__ == "__main__":
    from benchmarks import machine, print_rows

    print(machine())
    print_rows(run())
