"""The Kalman filter on its own: equations, time handling, signs (synthetic inputs, fast)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skid_monitor.core.estimator import REJECT_OUTLIER, REJECT_TOO_OLD, Estimator, EstimatorConfig
from skid_monitor.core.params import defaults

RD = 0.29  # paper's wheel radius


def make(**over) -> Estimator:
    p = defaults()
    p.update(over)
    return Estimator(EstimatorConfig.from_params(p))


def drive_straight(est: Estimator, v: float, t0: float, t1: float, dt: float = 0.01, s_x: float = 0.0):
    t = t0
    while t <= t1 + 1e-9:
        w = v / RD
        est.wheels(t, w, w, w / (1 - s_x), w / (1 - s_x))
        est.yaw_rate(t, 0.0)
        est.steering(t, 0.0)
        t += dt
    return t


def test_fast_update_matches_filterpy():
    a, b = make(), make()
    for est in (a, b):
        est.kf.x[:] = (10.0, 0.3, 0.1, 0.002, 0.05, 0.5)
        est.kf.P = np.array([[1.0, 0.1, 0.0, 0.0, 0.0, 0.0], [0.1, 0.5, 0.05, 0.0, 0.01, 0.02],
                             [0.0, 0.05, 0.2, 0.01, 0.0, 0.0], [0.0, 0.0, 0.01, 0.001, 0.0, 0.0],
                             [0.0, 0.01, 0.0, 0.0, 0.01, 0.0], [0.0, 0.02, 0.0, 0.0, 0.0, 0.04]])
    H = np.array([0.99, 0.1, 0.8, 0.0, 0.3, 0.2])
    z, hx, var = 10.4, 10.1, 0.02
    a._h[:] = H
    assert a._update(z, hx, var)
    b.update_filterpy(z, H, hx, var)
    np.testing.assert_allclose(a.kf.x, b.kf.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.kf.P, b.kf.P, rtol=1e-9, atol=1e-12)


def test_straight_line_speed_from_wheels():
    est = make()
    drive_straight(est, 20.0, 0.0, 1.0)
    assert est.v_x == pytest.approx(20.0, abs=0.01)
    assert abs(est.v_y) < 0.01 and abs(est.r) < 0.005


def test_left_steer_turns_left():
    """REP-103: a positive road-wheel angle gives a positive yaw rate and leftward v_y at the front."""
    est = make()
    drive_straight(est, 15.0, 0.0, 0.5)
    est.steering(est.t, 0.02)
    est.predict(0.3)
    assert est.r > 0.02
    assert est.v_y + est.cfg.a * est.r > 0.0


def test_gyro_bias_learnt_at_standstill():
    est = make()
    t = 0.0
    for _ in range(300):
        est.wheels(t, 0.0, 0.0, 0.0, 0.0)
        est.yaw_rate(t, 0.006)
        t += 0.01
    assert est.gyro_bias == pytest.approx(0.006, abs=0.001)
    assert abs(est.r) < 0.001


def test_late_sample_applied_without_going_back_and_too_old_rejected():
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    t_f = est.t
    assert est.yaw_rate(t_f - 0.05, 0.0) == ""  # within max_sample_age (0.1 s)
    assert est.t == t_f
    assert est.yaw_rate(t_f - 0.5, 0.0) == REJECT_TOO_OLD


def test_stray_old_sample_is_rejected_without_reset():
    # a clock jump back is the monitor's to detect (cycle times); one old stamp must not reset
    est = make()
    drive_straight(est, 10.0, 100.0, 101.0)
    t_f = est.t
    assert est.wheels(5.0, 3 / RD, 3 / RD, 3 / RD, 3 / RD) == REJECT_TOO_OLD
    assert not est.reset_pending and est.resets == 0
    assert est.t == t_f and est.v_x == pytest.approx(10.0, abs=0.05)


def test_wheel_outlier_rejected_by_innovation_gate():
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    w = 30.0 / RD
    assert est.wheels(1.01, w, w, w, w) == REJECT_OUTLIER
    assert est.v_x == pytest.approx(10.0, abs=0.05)


def test_wheels_rejected_from_the_start_reset_filter_too():
    """The 0.5 s of rejections count from the wheel sample that initialised the filter (and again
    from the restart), not only from the last accepted update."""
    est = make()
    assert est.wheels(0.0, 10 / RD, 10 / RD, 10 / RD, 10 / RD) == ""  # initialises v_x = 10 m/s
    w = 100.0 / RD  # beyond the gate even for the prior's σ(v_x) = 10 m/s
    t, first_reset = 0.01, None
    while t < 0.7:
        est.wheels(t, w, w, w, w)
        if est.resets and first_reset is None:
            first_reset = t
        t += 0.01
    assert first_reset == pytest.approx(0.51, abs=0.015)
    assert est.resets == 1 and est.v_x == pytest.approx(100.0, abs=1.0)  # started again from the wheels


def test_wheels_lost_for_long_reset_filter():
    """Persistent wheel rejections mean the filter lost v_x: it restarts from the wheels."""
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    t = 1.01
    for _ in range(80):
        est.wheels(t, 25.0 / RD, 25.0 / RD, 25.0 / RD, 25.0 / RD)
        t += 0.01
    assert est.resets == 1
    assert est.v_x == pytest.approx(25.0, abs=0.5)


def test_long_gap_stays_finite():
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    est.steering(1.0, 0.05)
    est.yaw_rate(30.0, 0.1)
    assert all(math.isfinite(v) for v in est.kf.x)
    assert np.isfinite(est.kf.P).all()


def test_kinematic_fast_path_matches_the_process_model():
    """predict/_propagate_cov inline _deriv's pure-kinematics branch (fresh IMU and gyro): same numbers."""
    import copy

    est = make()
    est.kf.x[:] = (12.0, 0.3, 0.25, 0.001, 0.05, 0.8)
    est.initialised = True
    est.t = est.t_acc = est.t_gyro = 1.0
    est.ax, est.ay = 0.4, 3.0
    ref = copy.deepcopy(est)
    est.predict(0.007)  # > P_STEP: the covariance is propagated too
    x = ref.kf.x
    vx, vy, r = float(x[0]), float(x[1]), float(x[2])
    d = ref._deriv(vx, vy, r, None)
    x[0], x[1], x[2] = vx + 0.007 * d[0], vy + 0.007 * d[1], r + 0.007 * d[2]
    J = np.zeros((6, 6))
    ref._deriv(float(x[0]), float(x[1]), float(x[2]), J)
    F = np.eye(6) + 0.007 * J
    P = F @ ref.kf.P @ F.T + np.diag(ref._q) * 0.007
    P[0, 0] = P[0, 0] - ref._q[0] * 0.007 + ref.cfg.accel_noise**2 * 0.007  # IMU as process input
    P[1, 1] = P[1, 1] - ref._q[1] * 0.007 + ref.cfg.accel_noise**2 * 0.007
    np.testing.assert_allclose(est.kf.x, x, rtol=0.0, atol=0.0)
    np.testing.assert_allclose(est.kf.P, P, rtol=1e-12, atol=1e-15)
