"""Per-cycle cost of the estimator and of the whole Monitor.cycle with realistic 100 Hz inputs.

Inputs: the simulator's standard power-oversteer run (wheel speeds 50 Hz, gyro, steering and IMU at
100 Hz, with their phases), replayed on the 100 Hz grid. The estimator figure is the time spent in
the filter's predict/update for one cycle's samples; the monitor figure is the whole
``Monitor.cycle`` (filter + ε_z + V_Xstab + gate + status + CycleResult). Baselines: filterpy's own
``ExtendedKalmanFilter.update`` for one scalar measurement against ours, and a filterpy
``UnscentedKalmanFilter.predict`` of the same 4-state model against our EKF prediction (why EKF).
"""

from __future__ import annotations

import statistics
import time

from benchmarks import BenchRow, median_us, time_call

AREA = "estimator"


def _grouped(samples, rate: float):
    """Samples grouped per cycle tick k/rate (those with stamp in ((k-1)/rate, k/rate])."""
    import math

    groups: list[tuple[float, list]] = []
    k = None
    cur: list = []
    for s in samples:
        kk = math.ceil(s.t * rate - 1e-9)
        if k is None:
            k = kk
        while kk > k:
            groups.append((k / rate, cur))
            cur = []
            k += 1
        cur.append(s)
    groups.append((k / rate, cur))
    return groups


def _cycle_costs(samples, params, repeat: int):
    from skid_monitor.core.monitor import Monitor

    groups = _grouped(samples, float(params.get("rate_hz", 100.0)))
    est_cost: list[float] = []
    mon_cost: list[float] = []
    clock = time.perf_counter
    for _ in range(repeat):
        m = Monitor(params)
        apply = m._apply
        for _t, group in groups:
            # estimator alone: the samples of one cycle through the filter
            t0 = clock()
            for s in group:
                apply(s)
            est_cost.append(clock() - t0)
        m = Monitor(params)
        for t, group in groups:
            for s in group:
                m.push(s)
            t0 = clock()
            m.cycle(t)
            mon_cost.append(clock() - t0)
    return est_cost, mon_cost


def _filterpy_baselines():
    import numpy as np
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    from skid_monitor.core.estimator import Estimator, EstimatorConfig
    from skid_monitor.core.params import defaults

    est = Estimator(EstimatorConfig.from_params(defaults()))
    est.kf.x[:] = (15.0, 0.1, 0.2, 0.0, 0.0, 0.8)
    est.initialised = True
    est.delta = 0.04
    H = np.array([1.0, 0.04, 0.05, 0.0, 0.0, 0.0])
    P0 = est.kf.P.copy()
    P0[-1, -1] = max(P0[-1, -1], 1e-4)  # the UKF needs a positive-definite P (μ is frozen by default)

    def ours_update():
        est.kf.P[:] = P0
        est._h[:] = H
        est._update(15.0, 15.0, 1e-4)

    def fp_update():
        est.kf.P = P0.copy()
        est.update_filterpy(15.0, H, 15.0, 1e-4)

    def ours_predict():
        est.kf.P[:] = P0
        est.kf.x[:] = (15.0, 0.1, 0.2, 0.0, 0.0, 0.8)
        est.predict(0.01)

    def fx(x, dt):
        d = est._deriv(float(x[0]), float(x[1]), float(x[2]), None)
        return np.array([x[0] + dt * d[0], x[1] + dt * d[1], x[2] + dt * d[2], x[3], x[4], x[5]])

    ukf = UnscentedKalmanFilter(6, 1, 0.01, hx=lambda x: x[:1], fx=fx,
                                points=MerweScaledSigmaPoints(6, 0.1, 2.0, 0.0))
    ukf.x = np.array([15.0, 0.1, 0.2, 0.0, 0.0, 0.8])
    ukf.P = P0.copy()
    ukf.Q = np.eye(6) * 1e-3

    def ukf_predict():
        ukf.x = np.array([15.0, 0.1, 0.2, 0.0, 0.0, 0.8])
        ukf.P = P0.copy()
        ukf.predict()

    return (median_us(time_call(ours_update)), median_us(time_call(fp_update)),
            median_us(time_call(ours_predict)), median_us(time_call(ukf_predict, repeat=500)))


def run(quick: bool = False) -> list[BenchRow]:
    from skid_monitor.sim import simulator as sim

    r = sim.simulate(sim.standard_power_oversteer(), seed=0)
    params = dict(r.params())
    est_cost, mon_cost = _cycle_costs(r.samples, params, 1 if quick else 3)
    up, fp_up, pred, ukf_pred = _filterpy_baselines()
    p95 = statistics.quantiles(mon_cost, n=20)[-1] * 1e6
    return [
        BenchRow(AREA, "estimator per cycle (median, 100 Hz sim inputs)", median_us(est_cost), "µs",
                 target="≤ 40 µs"),
        BenchRow(AREA, "Monitor.cycle per cycle (median)", median_us(mon_cost), "µs", target="≤ 60 µs"),
        BenchRow(AREA, "Monitor.cycle per cycle (95th percentile)", p95, "µs"),
        BenchRow(AREA, "scalar update (preallocated)", up, "µs", "filterpy EKF.update", fp_up),
        BenchRow(AREA, "EKF predict 10 ms (analytic Jacobian)", pred, "µs", "filterpy UKF.predict", ukf_pred),
    ]


if __name__ == "__main__":
    from benchmarks import machine, print_rows

    print(machine())
    print_rows(run())
