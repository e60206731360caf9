"""The Kalman filter on its own: equations, time handling, signs (synthetic inputs, fast)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skid_monitor.core.estimator import (
    OBSERVATIONS,
    REJECT_OUTLIER,
    REJECT_TOO_OLD,
    SAMPLES,
    Estimator,
    EstimatorConfig,
    Observation,
    ObservationKind,
    States,
    peak_slip_angle,
)
from skid_monitor.core.estimator.observations import ObservationModel, ObservationNoise
from skid_monitor.core.estimator.process import ProcessInput
from skid_monitor.core.estimator.states import row
from skid_monitor.core.estimator.tyre import AxleForces
from skid_monitor.core.params import defaults, validate
from skid_monitor.errors import ParameterError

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
    a, b = make(), make(**{"estimator.backend": "filterpy"})
    for est in (a, b):
        est.x[:] = (10.0, 0.3, 0.1, 0.002, 0.05, 0.5)
        est.P[:] = np.array([[1.0, 0.1, 0.0, 0.0, 0.0, 0.0], [0.1, 0.5, 0.05, 0.0, 0.01, 0.02],
                             [0.0, 0.05, 0.2, 0.01, 0.0, 0.0], [0.0, 0.0, 0.01, 0.001, 0.0, 0.0],
                             [0.0, 0.01, 0.0, 0.0, 0.01, 0.0], [0.0, 0.02, 0.0, 0.0, 0.0, 0.04]])
    H = np.array([0.99, 0.1, 0.8, 0.0, 0.3, 0.2])
    z, hx, var = 10.4, 10.1, 0.02
    obs = OBSERVATIONS[Observation.VEHICLE_SPEED]  # a row of the table without a prebuilt H or an admits rule
    for est in (a, b):
        assert est._observe(obs, z, (hx, tuple(H.tolist())), var)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-9, atol=1e-12)


def test_straight_line_speed_from_wheels():
    est = make()
    drive_straight(est, 20.0, 0.0, 1.0)
    x = est.state()
    assert x.v_x == pytest.approx(20.0, abs=0.01)
    assert abs(x.v_y) < 0.01 and abs(x.r) < 0.005


def test_left_steer_turns_left():
    """REP-103: a positive road-wheel angle gives a positive yaw rate and leftward v_y at the front."""
    est = make()
    drive_straight(est, 15.0, 0.0, 0.5)
    est.steering(est.t, 0.02)
    est.predict(0.3)
    x = est.state()
    assert x.r > 0.02
    assert x.v_y + est.cfg.a * x.r > 0.0


def test_gyro_bias_learnt_at_standstill():
    est = make()
    t = 0.0
    for _ in range(300):
        est.wheels(t, 0.0, 0.0, 0.0, 0.0)
        est.yaw_rate(t, 0.006)
        t += 0.01
    assert est.state().gyro_bias == pytest.approx(0.006, abs=0.001)
    assert abs(est.state().r) < 0.001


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
    assert not est.take_reset() and est.resets == 0
    assert est.t == t_f and est.state().v_x == pytest.approx(10.0, abs=0.05)


def test_wheel_outlier_rejected_by_innovation_gate():
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    w = 30.0 / RD
    assert est.wheels(1.01, w, w, w, w) == REJECT_OUTLIER
    assert est.state().v_x == pytest.approx(10.0, abs=0.05)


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
    assert est.resets == 1 and est.state().v_x == pytest.approx(100.0, abs=1.0)  # started again from the wheels


def test_wheels_lost_for_long_reset_filter():
    """Persistent wheel rejections mean the filter lost v_x: it restarts from the wheels."""
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    t = 1.01
    for _ in range(80):
        est.wheels(t, 25.0 / RD, 25.0 / RD, 25.0 / RD, 25.0 / RD)
        t += 0.01
    assert est.resets == 1
    assert est.state().v_x == pytest.approx(25.0, abs=0.5)


def test_long_gap_stays_finite():
    est = make()
    drive_straight(est, 10.0, 0.0, 1.0)
    est.steering(1.0, 0.05)
    est.yaw_rate(30.0, 0.1)
    assert all(math.isfinite(v) for v in est.state())
    assert np.isfinite(est.P).all()


def test_prediction_is_one_euler_step_of_the_process_model():
    """predict: x ← x + h·f(x, u) and P ← F·P·Fᵀ + Q·h with F = I + h·∂f/∂x at the predicted state
    (fresh IMU and gyro: the accelerometer's noise drives the velocities)."""
    est = make()
    est.x[:] = (12.0, 0.3, 0.25, 0.001, 0.05, 0.8)
    est.initialised = True
    est.t = est._t_acc = est._t_gyro = 1.0
    est._ax, est._ay = 0.4, 3.0
    x0, P0 = est.x.copy(), est.P.copy()
    u = est._inputs()
    assert u.acc and u.gyro and u.a_y == 3.0 / 1.05
    d = est._process.derivatives(*x0[:3].tolist(), u)[:3]
    est.predict(0.007)  # > P_STEP: the covariance is propagated too
    x = x0.copy()
    x[States.KINEMATIC] = x0[:3] + 0.007 * np.array(d)
    J = np.zeros((6, 6))
    J[:3, :3] = est._process.derivatives(*x[:3].tolist(), u, True)[3]
    J[States.V_Y, States.ACCEL_SCALE] = u.day_dk
    F = np.eye(6) + 0.007 * J
    cfg = est.cfg
    q = np.zeros(6)  # per s, by state: the IMU as process input drives the velocities
    q[States.V_X] = q[States.V_Y] = cfg.accel_noise**2
    q[States.YAW_RATE], q[States.GYRO_BIAS], q[States.ACCEL_SCALE] = cfg.q_yaw**2, cfg.q_bias**2, cfg.q_scale**2
    assert not cfg.estimate_mu  # μ frozen: no noise on it
    P = F @ P0 @ F.T + np.diag(q * 0.007)
    np.testing.assert_allclose(est.x, x, rtol=0.0, atol=0.0)
    np.testing.assert_allclose(est.P, P, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("acc, gyro, vx", [(True, True, 12.0), (True, True, 2.0), (True, False, 12.0),
                                           (False, True, 12.0), (False, False, 2.0), (False, False, 1.0)])
def test_process_jacobian_matches_finite_differences(acc: bool, gyro: bool, vx: float):
    """∂f/∂x; between model_speed/2 and model_speed (3 m/s) the blend weight's own slope in v_x is left out."""
    est = make()
    u = ProcessInput()
    u.acc, u.gyro, u.a_x, u.delta, u.mu, u.capacity = acc, gyro, 0.4, 0.05, 0.6, 0.8
    u.a_y, u.day_dk = (3.0, -3.0) if acc else (0.0, 0.0)
    def f(xv: list[float], jac: bool = False) -> tuple:
        return est._process.derivatives(xv[0], xv[1], xv[2], u, jac)

    x = [vx, 0.3, 0.25]
    J = np.array(f(x, True)[3])
    assert f(x, True)[:3] == f(x)[:3]
    for j in range(1, 3) if 1.5 < vx < 3.0 else range(3):
        eps = 1e-6
        hi, lo = list(x), list(x)
        hi[j] += eps
        lo[j] -= eps
        num = (np.array(f(hi)[:3]) - np.array(f(lo)[:3])) / (2 * eps)
        np.testing.assert_allclose(J[:, j], num, rtol=1e-5, atol=1e-5)


def _h_args(obs: Observation, est: Estimator, forces: AxleForces) -> tuple:
    return {Observation.FRONT_AXLE_SPEED: (math.cos(0.05), math.sin(0.05), -0.8, est.cfg.a),
            Observation.REAR_AXLE_SPEED: (0.8,), Observation.GYRO: (),
            Observation.LATERAL_ACCELERATION: (forces, math.cos(0.05), est.cfg.mass, 0.05, True),
            Observation.STANDSTILL: (States.YAW_RATE,), Observation.VEHICLE_SPEED: (),
            Observation.STEADY_CORNERING: (0.05,)}[obs]


@pytest.mark.parametrize("obs", list(Observation))
def test_observation_rows_are_the_derivatives_of_h(obs: Observation):
    """Every row of the observation table: H = ∂h/∂x (finite differences), R > 0."""
    est = make()
    x = [12.0, 0.3, 0.25, 0.002, 0.05, 0.6]

    def h(xv: list[float]) -> float:
        forces = est._tyres.forces(xv[0], xv[1], xv[2], 0.05, xv[5], 1.0, True)
        return OBSERVATIONS[obs].h(xv, *_h_args(obs, est, forces))[0]

    forces = est._tyres.forces(x[0], x[1], x[2], 0.05, x[5], 1.0, True)
    H = OBSERVATIONS[obs].h(x, *_h_args(obs, est, forces))[1]
    assert len(H) == 6
    for j in range(6):
        if obs in (Observation.LATERAL_ACCELERATION, Observation.STEADY_CORNERING) and j == States.ACCEL_SCALE:
            continue  # k enters through the clamped value the caller passes
        eps = 1e-6
        hi, lo = list(x), list(x)
        hi[j] += eps
        lo[j] -= eps
        num = (h(hi) - h(lo)) / (2 * eps)
        assert H[j] == pytest.approx(num, rel=1e-4, abs=1e-4), (obs, j)
    noise = ObservationNoise.from_config(est.cfg)
    var_args = {Observation.FRONT_AXLE_SPEED: (0.0,), Observation.REAR_AXLE_SPEED: (0.8,),
                Observation.LATERAL_ACCELERATION: (0.2, 0.05), Observation.STEADY_CORNERING: (0.05, 0.1)}.get(obs, ())
    assert OBSERVATIONS[obs].variance(noise, *var_args) > 0.0


def test_row_is_written_by_state_name():
    """``row(name=…)`` puts the value at that state's index, 0 elsewhere: H, Q and P0 are laid out by it."""
    names = {"v_x": States.V_X, "v_y": States.V_Y, "yaw_rate": States.YAW_RATE, "gyro_bias": States.GYRO_BIAS,
             "accel_scale": States.ACCEL_SCALE, "friction": States.FRICTION}
    for name, index in names.items():
        r = row(**{name: 2.5})
        assert r[index] == 2.5 and sum(r) == 2.5, name
    est = make()  # the prior, by name: σ 0.01 rad/s of the gyro bias, 0.1 of k, μ frozen
    assert est.P[States.GYRO_BIAS, States.GYRO_BIAS] == 0.01**2
    assert est.P[States.ACCEL_SCALE, States.ACCEL_SCALE] == 0.1**2
    assert est.P[States.FRICTION, States.FRICTION] == 0.0
    assert np.count_nonzero(est.P - np.diag(np.diag(est.P))) == 0


def test_every_update_goes_through_the_observation_table_from_its_sample_kind():
    """SAMPLES dispatches each kind; each scalar update is an OBSERVATIONS row from the kind it names,
    and over a drive (standstill, straight, a steady bend with the accelerometer, a reported speed)
    every row of the table is applied."""
    assert set(SAMPLES) == set(ObservationKind)
    assert [k for k, s in SAMPLES.items() if not s.predict] == [ObservationKind.STEERING]
    est = make(drive="all")  # both axles observed
    seen: list[tuple[ObservationKind, Observation]] = []
    current: list[ObservationKind] = []
    observe, dispatch = est._observe, est.predict_and_observe

    def spy_observe(obs: ObservationModel, *args: object) -> bool:
        assert OBSERVATIONS[obs.name] is obs  # a row of the table itself
        seen.append((current[-1], obs.name))
        return observe(obs, *args)

    def spy_dispatch(t: float, kind: ObservationKind, z: tuple[float, ...]) -> str:
        current.append(kind)
        return dispatch(t, kind, z)

    est._observe, est.predict_and_observe = spy_observe, spy_dispatch
    t = 0.0
    for _ in range(20):
        est.wheels(t, 0.0, 0.0, 0.0, 0.0)
        est.yaw_rate(t, 0.0)
        t += 0.01
    drive_straight(est, 15.0, t, t + 0.5)
    _corner(est, t + 0.51, t + 2.0, 15.0, 0.2, 1.07 * 0.2 * 15.0)
    est.vehicle_speed(est.t, 15.0)
    assert {obs for _kind, obs in seen} == set(Observation)
    for kind, obs in seen:
        assert OBSERVATIONS[obs].kind is kind, (kind, obs)


def test_the_state_table_names_every_state_once():
    idx = [States.V_X, States.V_Y, States.YAW_RATE, States.GYRO_BIAS, States.ACCEL_SCALE, States.FRICTION]
    assert sorted(idx) == list(range(6))
    est = make()
    drive_straight(est, 10.0, 0.0, 0.5)
    assert tuple(est.state()) == tuple(est.x.tolist())
    assert est.state().v_x == est.x[States.V_X]


def test_sample_methods_are_the_one_entry_point():
    a, b = make(), make()
    t = 0.0
    for k in range(100):
        w = 12.0 / RD
        assert a.wheels(t, w, w, w * 1.01, w * 1.01) == b.predict_and_observe(
            t, ObservationKind.WHEELS, (w, w, w * 1.01, w * 1.01))
        assert a.steering(t + 0.001, 0.01) == b.predict_and_observe(t + 0.001, ObservationKind.STEERING, (0.01,))
        assert a.yaw_rate(t + 0.002, 0.05) == b.predict_and_observe(t + 0.002, ObservationKind.YAW_RATE, (0.05,))
        assert a.acceleration(t + 0.003, 0.1, 0.6) == b.predict_and_observe(
            t + 0.003, ObservationKind.ACCELERATION, (0.1, 0.6))
        if k % 10 == 0:
            assert a.vehicle_speed(t + 0.004, 12.0) == b.predict_and_observe(
                t + 0.004, ObservationKind.VEHICLE_SPEED, (12.0,))
        t += 0.01
    assert a.x.tolist() == b.x.tolist() and a.P.tolist() == b.P.tolist()
    assert a.steering_angle == 0.01


def test_restart_counts_and_is_taken_once():
    est = make()
    drive_straight(est, 10.0, 0.0, 0.5)
    assert not est.take_reset()
    est.restart(3.0)
    assert est.t == 3.0 and not est.initialised and est.resets == 1
    assert est.take_reset() and not est.take_reset()
    est.restart(None)
    assert est.resets == 2 and est.t is None


def test_acceleration_in_use_removes_the_roll_leakage():
    est = make(**{"input_timeout": 0.25})
    drive_straight(est, 10.0, 0.0, 0.5)
    assert est.acceleration_in_use() is None  # no accelerometer yet
    est.x[States.ACCEL_SCALE] = 0.5  # clamped to K_MAX = 0.3
    est.acceleration(est.t, math.nan, 2.6)
    assert est.acceleration_in_use() == (0.0, 2.6 / 1.3)
    est.acceleration(est.t, 0.2, math.nan)
    assert est.acceleration_in_use() is None  # a_y not finite
    off = make(**{"imu.use_acceleration": False})
    drive_straight(off, 10.0, 0.0, 0.5)
    off.acceleration(off.t, 0.2, 2.0)
    assert off.acceleration_in_use() is None


def test_use_acceleration_survives_a_restart():
    est = make(**{"imu.use_acceleration": False, "input_timeout": 0.5})
    est.restart(0.0)
    assert not est.cfg.use_acceleration and est.cfg.acc_timeout == 0.5
    est.acceleration(0.0, 0.2, 2.0)
    assert est.acceleration_in_use() is None


def test_peak_slip_angle_is_where_the_tyre_curve_peaks():
    est = make()
    alpha = peak_slip_angle(0.6, est.cfg.shape, est.cfg.c_norm)
    assert alpha == pytest.approx(math.tan(math.pi / (2 * 1.3)) * 1.3 * 0.6 / 20.0)
    tyres = est._tyres
    v = 15.0

    def rear_force(a: float) -> float:
        return abs(tyres.forces(v, v * math.tan(a), 0.0, 0.0, 0.6, 1.0, False).rear)

    assert rear_force(alpha) > rear_force(alpha * 0.97) and rear_force(alpha) > rear_force(alpha * 1.03)


def test_backend_parameter():
    assert defaults()["estimator.backend"] == "fast"
    assert validate({"estimator.backend": "filterpy"})["estimator.backend"] == "filterpy"
    with pytest.raises(ParameterError):
        validate({"estimator.backend": "ukf"})


def test_switching_backend_keeps_the_state():
    est = make()
    drive_straight(est, 10.0, 0.0, 0.5)
    x, P = est.x.copy(), est.P.copy()
    p = defaults()
    p["estimator.backend"] = "filterpy"
    est.set_config(EstimatorConfig.from_params(p))
    assert type(est._backend).__name__ == "FilterpyBackend"
    np.testing.assert_array_equal(est.x, x)
    np.testing.assert_array_equal(est.P, P)
    drive_straight(est, 10.0, 0.51, 0.8)
    assert est.state().v_x == pytest.approx(10.0, abs=0.05)


def test_transition_is_identity_plus_h_jacobian_in_every_branch():
    """F = I + h·∂f/∂x, rewritten in place on one F while the branch of the process model changes."""
    est = make()
    F = np.eye(6)
    h = 0.01
    for acc, gyro, vx in [(True, True, 12.0), (False, False, 12.0), (True, True, 12.0), (True, True, 2.0),
                          (True, False, 12.0), (True, True, 13.0), (False, True, 1.0), (True, True, 12.0)]:
        u = ProcessInput()
        u.acc, u.gyro, u.a_x, u.delta, u.mu, u.capacity = acc, gyro, 0.4, 0.05, 0.6, 0.8
        u.a_y, u.day_dk = (3.0, -3.0) if acc else (0.0, 0.0)
        x = np.array([vx, 0.3, 0.25, 0.001, 0.05, 0.6])
        est._process.transition(F, x, h, u)
        want = np.eye(6)
        want[:3, :3] += h * np.array(est._process.derivatives(vx, 0.3, 0.25, u, True)[3])
        want[States.V_Y, States.ACCEL_SCALE] = h * u.day_dk
        np.testing.assert_array_equal(F, want)


def test_fast_backend_gives_the_same_on_separate_arrays():
    """The estimator's x and P share one buffer (one subtraction updates both); separate arrays work alike."""
    from skid_monitor.core.estimator.backends import FastBackend, state_arrays

    est = make()
    assert est._backend._joint is not None
    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 6))
    P0, x0 = A @ A.T + np.eye(6), rng.normal(size=6)
    H = np.array([0.99, 0.1, 0.8, 0.0, 0.3, 0.2])
    x_joint, P_joint = state_arrays()
    out = []
    for x, P in ((x_joint, P_joint), (np.zeros(6), np.zeros((6, 6)))):
        x[:], P[:] = x0, P0
        b = FastBackend(x, P)
        assert (b._joint is not None) == (x is x_joint)
        P.dot(H, out=b.ph)
        b.update(H, b.ph.tolist(), float(H @ P @ H) + 0.02, 10.4, 10.1, 0.02)
        out.append((x.copy(), P.copy()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
    assert not np.array_equal(out[0][1], P0)


@pytest.mark.parametrize("r, target", [(0.25, "gyro"), (-0.25, "steering")])
def test_low_speed_v_y_follows_the_gyro_turning_with_the_steering(r: float, target: str):
    """Below model_speed/2, with a fresh gyro turning the way the steering does, v_y relaxes to b·r
    (the rear axle rolls about the measured yaw rate); against the steering (reversing on unsigned
    wheel speeds) both follow the steering's kinematic single track."""
    est = make()
    proc = est._process
    u = ProcessInput()
    u.acc, u.gyro, u.delta, u.a_y = True, True, 0.3, 0.0
    vx, vy = 1.0, 0.1
    _, dvy, dr, _ = proc.derivatives(vx, vy, r, u)
    b, k = proc.b, 10.0  # 1 / KIN_TAU
    if target == "gyro":
        assert dvy == pytest.approx(-(vy - b * r) * k)
        assert dr == 0.0
    else:
        r_kin = vx * math.tan(0.3) / proc.wheelbase
        assert dvy == pytest.approx(-(vy - b * r_kin) * k)
        assert dr == pytest.approx(-(r - r_kin) * k)


def test_accel_scale_prior_starts_k():
    est = make(**{"estimator.accel_scale_prior": 0.07})
    assert est.state().accel_scale == 0.07
    est.reset()
    assert est.state().accel_scale == 0.07


def _corner(est: Estimator, t0: float, t1: float, v: float, r: float, ay_read: float) -> float:
    """Constant speed v, yaw rate r, steering for it, the accelerometer reading ay_read; returns t1."""
    t = t0
    delta = math.atan(r * est.cfg.wheelbase / v)
    while t <= t1 + 1e-9:
        w = v / RD
        est.wheels(t, w, w, w, w)
        est.steering(t + 0.001, delta)
        est.yaw_rate(t + 0.002, r)
        est.acceleration(t + 0.003, 0.0, ay_read)
        t += 0.01
    return t1


def test_steady_cornering_learns_the_roll_leakage():
    """In a steady bend the accelerometer reads (1 + k)·r·v_x: k approaches the leakage within seconds."""
    est = make()
    drive_straight(est, 15.0, 0.0, 0.5)
    r = 0.2
    _corner(est, 0.51, 4.0, 15.0, r, 1.12 * r * 15.0)
    assert est.state().accel_scale == pytest.approx(0.12, abs=0.03)


def test_steady_cornering_never_lowers_k_for_a_reading_below_r_vx():
    """An accelerometer reading clearly less than r·v_x is v_y moving outwards (a rear axle sliding out),
    not roll leakage: the steady-cornering observation leaves k alone; a reading above it raises k."""
    for factor, moves in ((0.8, False), (1.1, True)):
        est = make(**{"estimator.accel_scale_prior": 0.05})
        drive_straight(est, 15.0, 0.0, 0.5)
        x = est.x
        x[States.YAW_RATE], x[States.V_Y] = 0.2, -0.05
        before = est.x.copy()
        for _ in range(60):  # 3 s of anchors at a constant yaw rate and steering angle
            est._steady_anchor(est.x.tolist(), factor * 0.2 * 15.0 * 1.05, 0.05)
        assert bool(est.x[States.ACCEL_SCALE] > before[States.ACCEL_SCALE] + 0.01) is moves
        if not moves:
            assert np.array_equal(est.x, before)
