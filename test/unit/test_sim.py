"""The truth simulator: sane physics, REP-103 signs, mirror symmetry, sensor streams, reproducibility."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from skid_monitor.core.params import validate
from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate
from skid_monitor.errors import UserError
from skid_monitor.sim.simulator import (
    Recovery,
    SensorSpec,
    SimRun,
    simulate,
    standard_power_oversteer,
    standard_steady_bend,
)


@pytest.fixture(scope="module")
def bend() -> SimRun:
    return simulate(standard_steady_bend(mu=0.5, v=15.0, radius=60.0), seed=1)


@pytest.fixture(scope="module")
def oversteer() -> SimRun:
    return simulate(standard_power_oversteer(), seed=2)


@pytest.fixture(scope="module")
def oversteer_right() -> SimRun:
    return simulate(standard_power_oversteer(left=False), seed=3)


def _late(run: SimRun, t0: float) -> np.ndarray:
    return run.truth.t >= t0


def test_steady_bend_follows_the_radius_and_stays_stable(bend: SimRun) -> None:
    T, m = bend.truth, _late(bend, 4.0)
    assert not bend.skid and bend.t_beta5 is None
    # v / R for a 60 m bend at 15 m/s; the car is neutral-steer, so within a few percent
    assert np.allclose(T.r[m], 15.0 / 60.0, rtol=0.05)
    assert np.allclose(T.a_y[m], T.v_x[m] * T.r[m], rtol=0.02)  # steady state: a_y = v·r
    assert np.max(np.abs(T.beta)) < math.radians(1.0)
    assert np.nanmax(np.abs(T.s_x[m])) < 0.01  # only the speed-holding drive slip
    assert abs(np.mean(T.v_x[m]) - 15.0) < 0.2  # speed holding works


def test_signs_follow_rep103(bend: SimRun, oversteer: SimRun) -> None:
    T, m = bend.truth, _late(bend, 4.0)
    assert np.all(T.delta[m] > 0)  # the standard bend turns left
    assert np.all(T.r[m] > 0) and np.all(T.a_y[m] > 0)  # left turn: yaw CCW positive, a_y to the left
    gyro = np.array([s.r for s in bend.samples if isinstance(s, YawRate) and s.t > 4.0])
    acc = np.array([s.ay for s in bend.samples if isinstance(s, Acceleration) and s.t > 4.0])
    assert gyro.mean() > 0.2 and acc.mean() > 3.0
    # power oversteer in a left bend: the tail swings out to the right, so the velocity points right of x
    T = oversteer.truth
    k = np.searchsorted(T.t, oversteer.t_beta5)
    assert T.beta[k] < -math.radians(5.0) + 1e-3
    assert T.delta1[k] > 0  # MODEL.md: the front axle drifts away from the rotation


def test_power_oversteer_truly_skids_after_the_throttle(oversteer: SimRun) -> None:
    sc, T = oversteer.scenario, oversteer.truth
    assert oversteer.skid and oversteer.t_beta5 is not None
    assert sc.t_event < oversteer.t_beta5 < sc.t_event + 1.5
    before = T.t < sc.t_event
    assert np.max(np.abs(T.beta[before])) < math.radians(2.0)
    assert np.nanmax(np.abs(T.s_x[before])) < 0.02
    # the rear wheels spin up once the throttle is on (S_x = 1 − V_X1 / V_circ rises)
    k = np.searchsorted(T.t, oversteer.t_beta5)
    assert T.s_x[k] > 0.2
    assert T.omega_r[k] * 0.344 > T.v_x[k] * 1.2


def test_mirrored_manoeuvre_gives_mirrored_truth(oversteer: SimRun, oversteer_right: SimRun) -> None:
    a, b = oversteer.truth, oversteer_right.truth
    assert oversteer.t_beta5 == pytest.approx(oversteer_right.t_beta5, abs=1e-9)
    assert np.allclose(a.beta, -b.beta, atol=1e-9)
    assert np.allclose(a.r, -b.r, atol=1e-9)
    assert np.allclose(a.a_y, -b.a_y, atol=1e-9)
    assert np.allclose(a.v_x, b.v_x, atol=1e-9)
    assert np.allclose(a.s_x, b.s_x, atol=1e-9, equal_nan=True)
    # oriented: identical for either direction (NaN where the spun car's |v_x| ≤ 1 m/s)
    assert np.allclose(a.delta1, b.delta1, atol=1e-9, equal_nan=True)
    assert np.allclose(a.alpha_r, b.alpha_r, atol=1e-9, equal_nan=True)
    assert oversteer.t_skid == pytest.approx(oversteer_right.t_skid, abs=1e-9)


def _times(run: SimRun, kind: type) -> np.ndarray:
    return np.array([s.t for s in run.samples if isinstance(s, kind)])


def test_sensor_rates_and_time_order(bend: SimRun) -> None:
    t_all = [s.t for s in bend.samples]
    assert t_all == sorted(t_all)
    for kind, rate in ((WheelSpeeds, 50.0), (YawRate, 100.0), (Steering, 100.0), (Acceleration, 100.0)):
        dt = np.diff(_times(bend, kind))
        assert np.allclose(dt, 1.0 / rate, atol=1e-9), kind.__name__
        assert len(dt) + 1 == pytest.approx(rate * bend.scenario.duration, abs=1)


def test_wheel_speeds_are_quantised_like_a_can_signal(bend: SimRun) -> None:
    q = SensorSpec().wheel_quant  # m/s per bit (0.0625 km/h)
    R = bend.vehicle["vehicle.wheel_radius"]
    w = np.array([[s.fl, s.fr, s.rl, s.rr] for s in bend.samples if isinstance(s, WheelSpeeds)])
    bits = w * R / q
    assert np.allclose(bits, np.round(bits), atol=1e-6)
    # in a left bend the outer (right) wheels turn faster than the inner ones
    late = w[len(w) // 2:]
    assert np.mean(late[:, 1] - late[:, 0]) > 0 and np.mean(late[:, 3] - late[:, 2]) > 0


def test_yaw_rate_has_the_stated_bias_and_noise(bend: SimRun) -> None:
    spec = SensorSpec()
    ys = [s for s in bend.samples if isinstance(s, YawRate)]
    err = np.array([s.r for s in ys]) - bend.truth.at("r", np.array([s.t for s in ys]))
    assert abs(abs(err.mean()) - spec.yaw_bias) < 0.2 * spec.yaw_bias
    assert err.std() == pytest.approx(spec.yaw_noise, rel=0.25)


def test_ideal_sensors_reproduce_the_kinematics() -> None:
    run = simulate(standard_steady_bend(mu=0.9, v=10.0, radius=80.0), sensors=SensorSpec.ideal())
    R = run.vehicle["vehicle.wheel_radius"]
    ws = [s for s in run.samples if isinstance(s, WheelSpeeds) and s.t > 3.0]
    t = np.array([s.t for s in ws])
    front = np.array([(s.fl + s.fr) / 2 for s in ws]) * R
    rear = np.array([(s.rl + s.rr) / 2 for s in ws])
    # front wheels roll freely: mean circumferential speed ≈ v_x (to the steer/yaw geometry, < 0.2 %)
    assert np.allclose(front, run.truth.at("v_x", t), rtol=2e-3)
    assert np.allclose(rear, run.truth.at("omega_r", t), rtol=1e-9)
    ys = [s for s in run.samples if isinstance(s, YawRate)]
    assert np.allclose([s.r for s in ys], run.truth.at("r", np.array([s.t for s in ys])), atol=1e-4)


def test_seed_makes_noise_reproducible() -> None:
    sc = standard_steady_bend()
    sc = replace(sc, duration=2.0)
    a, b, c = simulate(sc, seed=7), simulate(sc, seed=7), simulate(sc, seed=8)
    assert a.samples == b.samples
    assert a.samples != c.samples
    assert np.array_equal(a.truth.beta, c.truth.beta)  # the truth does not depend on the noise


def test_params_configure_the_monitor_for_the_simulated_car(bend: SimRun) -> None:
    p = validate(bend.params())
    assert p["phi"] == pytest.approx(0.5)
    assert p["vehicle.wheel_radius"] == pytest.approx(0.344)
    assert p["vehicle.wheelbase"] == pytest.approx(2.5789128)
    assert p["vehicle.yaw_radius_of_gyration"] == pytest.approx(math.sqrt(1791.5995300122856 / 1093.2952334674046))
    assert p["drive"] == "rear"


def test_impossible_scenarios_are_refused_with_a_reason() -> None:
    sc = standard_steady_bend()
    with pytest.raises(UserError, match="μ must be"):
        simulate(replace(sc, mu=((0.0, 0.0),)))
    with pytest.raises(UserError, match="v0"):
        simulate(replace(sc, v0=0.5))
    with pytest.raises(UserError, match="time order"):
        simulate(replace(sc, steer=((1.0, 0.0), (0.5, 0.1))))


@pytest.fixture(scope="module")
def caught() -> SimRun:
    sc = standard_power_oversteer()
    return simulate(replace(sc, duration=10.0, recovery=Recovery()), seed=2)


def test_recovery_driver_catches_the_power_oversteer(oversteer: SimRun, caught: SimRun) -> None:
    T, beta = caught.truth, np.abs(caught.truth.beta)
    assert caught.skid and caught.t_beta5 == pytest.approx(oversteer.t_beta5, abs=1e-9)  # a real skid first
    assert caught.max_beta > math.radians(5.0)
    k_peak = int(np.argmax(beta))
    below = np.flatnonzero(beta[k_peak:] < math.radians(2.0))
    assert below.size, "the car never recovers"
    t_back = T.t[k_peak + below[0]]
    assert t_back < caught.t_beta5 + 6.0
    assert np.all(beta[T.t >= t_back] < math.radians(2.0))  # recovered and stays so
    late = T.t >= T.t[-1] - 1.0
    assert np.all(T.v_x[late] > 5.0) and np.all(T.r[late] > 0.0)  # drives on, still turning left in the bend
    # the driver counter-steered: the road-wheel angle went right (δ < 0) of the left bend's reference
    assert np.min(T.delta) < -math.radians(5.0)
    # until the driver notices the slide, the run is the uncaught one
    pre = T.t < caught.t_beta5 - 0.2
    assert np.array_equal(T.beta[pre], oversteer.truth.beta[pre[: len(oversteer.truth.t)]])


def test_recovery_is_off_by_default_and_idle_without_a_slide(bend: SimRun, oversteer: SimRun) -> None:
    assert bend.scenario.recovery is None and oversteer.scenario.recovery is None
    assert oversteer.max_beta > math.radians(30.0)  # without the driver the slide is not caught
    # a driver that never sees a slide changes nothing, bit for bit
    on = simulate(replace(bend.scenario, recovery=Recovery()), seed=1)
    assert on.samples == bend.samples
    assert np.array_equal(on.truth.beta, bend.truth.beta) and np.array_equal(on.truth.delta, bend.truth.delta)


# ----------------------------------------------------------------------------------------------------
# The truth criterion: the rear axle sliding, |α_r| = |atan((v_y − b·r)/v_x)| > 5° where |v_x| > 1 m/s


def test_rear_slip_angle_geometry() -> None:
    from skid_monitor.sim.simulator import rear_slip_angle

    b = 1.42
    # rolling without slip: the rear axle's velocity along the car (v_y = b·r) is no slip angle, forward or back
    assert rear_slip_angle(np.array([10.0, -2.0]), np.array([b * 0.3, b * -0.4]), np.array([0.3, -0.4]), b) == \
        pytest.approx([0.0, 0.0], abs=1e-12)
    # the rear axle drifting sideways at 1 m/s at 10 m/s: atan(0.1), in REP-103 sign (to the right: negative)
    assert float(rear_slip_angle(np.array(10.0), np.array(-1.0), np.array(0.0), b)) == pytest.approx(-math.atan(0.1))
    # standing or creeping: no slip angle at all
    assert np.isnan(rear_slip_angle(np.array([0.0, 0.9, -1.0]), np.ones(3), np.ones(3), b)).all()


def test_skid_onset_is_the_first_rear_slide() -> None:
    from skid_monitor.sim.simulator import ALPHA_SKID, skid_onset

    b, t = 1.42, np.arange(5) * 0.1
    v_x = np.array([10.0, 10.0, 0.5, 10.0, 10.0])
    # sample 2 slides sideways at 0.5 m/s (|α_r| huge) but creeps: not judged; sample 3 is just over 5°
    v_y = np.array([0.0, 10.0 * math.tan(ALPHA_SKID) * 0.99, 2.0, -10.0 * math.tan(ALPHA_SKID) * 1.01, 0.0])
    assert skid_onset(t, v_x, v_y, np.zeros(5), b) == pytest.approx(0.3)
    assert skid_onset(t[:3], v_x[:3], v_y[:3], np.zeros(3), b) is None


def test_slow_full_lock_turn_has_big_sideslip_but_no_rear_slide() -> None:
    from skid_monitor.sim.scenarios import tight_turn

    run = simulate(tight_turn("full_lock", 3.0, 0.6, 0.9, hold=2.5), seed=1)
    late = run.truth.t > 1.5
    assert np.min(np.abs(run.truth.beta[late & (run.truth.t < 3.5)])) > math.radians(12.0)  # β by geometry
    assert run.t_beta5 is not None  # the old |β| > 5° label would have called it a skid
    assert run.max_alpha_r < math.radians(2.0) and not run.skid and run.t_skid is None


def test_reversing_is_kinematic_with_unsigned_wheel_speeds() -> None:
    from skid_monitor.sim.scenarios import reversing

    run = simulate(reversing("rev", -2.0, 0.5, duration=4.0), seed=3)
    T, m = run.truth, run.truth.t > 2.5
    assert np.allclose(T.v_x[m], -2.0) and np.all(T.r[m] < 0)  # backwards, left lock: the car yaws clockwise
    assert np.nanmax(np.abs(T.alpha_r)) < 1e-9 and np.max(np.abs(T.beta[m])) > math.radians(10.0)
    assert not run.skid
    ws = np.array([[s.fl, s.fr, s.rl, s.rr] for s in run.samples if isinstance(s, WheelSpeeds) and s.t > 2.5])
    assert np.all(ws > 0) and np.mean(ws[:, 2:]) * 0.344 == pytest.approx(2.0, rel=0.02)  # magnitudes only
    gyro = np.array([s.r for s in run.samples if isinstance(s, YawRate) and s.t > 2.5])
    assert gyro.mean() < -0.2


def test_standing_with_spinning_wheels() -> None:
    from skid_monitor.sim.scenarios import standing_spin

    run = simulate(standing_spin("lift", 8.0, split=1.0), seed=4)  # one wheel spins, the other stands
    T = run.truth
    assert np.all(T.v_x == 0.0) and not run.skid and run.max_alpha_r == 0.0
    assert np.nanmax(T.s_x) == pytest.approx(1.0)  # eq. (3) with the body at rest: full spin
    ws = np.array([[s.fl, s.fr, s.rl, s.rr] for s in run.samples if isinstance(s, WheelSpeeds) and 3.2 < s.t < 4.8])
    assert np.allclose(ws[:, 2] * 0.344, 16.0, rtol=0.01) and np.all(ws[:, [0, 1, 3]] * 0.344 < 0.1)


def test_wheel_spikes_hit_only_the_named_wheel() -> None:
    sc = replace(standard_steady_bend(), duration=3.0)
    plain = simulate(sc, seed=5, sensors=SensorSpec.ideal())
    bumpy = simulate(replace(sc, wheel_spikes=((2.0, 1, -0.4, 0.05),)), seed=5, sensors=SensorSpec.ideal())
    a = np.array([[s.fl, s.fr, s.rl, s.rr] for s in plain.samples if isinstance(s, WheelSpeeds)])
    b = np.array([[s.fl, s.fr, s.rl, s.rr] for s in bumpy.samples if isinstance(s, WheelSpeeds)])
    diff = np.abs(b - a) / a
    assert diff[:, 1].max() > 0.3 and np.all(diff[:, [0, 2, 3]] == 0.0)
    assert np.array_equal(plain.truth.beta, bumpy.truth.beta)  # the body does not notice


def test_reseeded_is_simulating_with_that_seed(bend: SimRun) -> None:
    assert bend.reseeded(11).samples == simulate(bend.scenario, seed=11).samples
    assert bend.reseeded(bend.seed).samples == bend.samples
