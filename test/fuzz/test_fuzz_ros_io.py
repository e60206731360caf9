"""Fuzz: ROS-like messages through the duck-typed conversions of ``skid_monitor.io.messages``.

The message objects are plain namespaces with the fields of sensor_msgs/JointState, sensor_msgs/Imu
and std_msgs/Float64: ros_io is duck-typed by design (rclpy and rosbags messages both go through it).
Properties: a conversion returns a sample (values passed through unchanged, NaN stays NaN) or the
reason for the rejection; it never raises for anything a real message can hold.
"""

from __future__ import annotations

import math
import os
from types import SimpleNamespace

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skid_monitor.core.result import CycleResult, Level, Status
from skid_monitor.core.samples import Acceleration, RoadFriction, Steering, WheelSpeeds, YawRate
from skid_monitor.io import messages as ros_io

settings.register_profile("skid_fuzz", max_examples=150, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("skid_long", max_examples=3000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = settings.get_profile("skid_long" if os.environ.get("SKID_LONG") else "skid_fuzz")
ns = SimpleNamespace  # a message: just its fields

any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -0.0]))
WHEELS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")
joint_names = st.lists(st.one_of(st.sampled_from(WHEELS), st.text(max_size=8)), max_size=8)


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@PROFILE
@given(joint_names, st.lists(any_float, max_size=8), st.floats(0, 1e9))
def test_joint_state_gives_a_sample_or_a_reason(names, velocity, t):
    msg = ns(name=names, velocity=velocity, position=[], effort=[])
    index = ros_io.WheelJointIndex(*WHEELS)
    out = ros_io.wheel_speeds(msg, t, index)
    if len(names) != len(velocity):
        assert out == "length_mismatch"
        return
    if not set(WHEELS) & set(names):
        assert out == "no_wheel_joints"
        return
    assert isinstance(out, WheelSpeeds) and out.t == t
    for field, joint in zip(("fl", "fr", "rl", "rr"), WHEELS, strict=True):
        got = getattr(out, field)
        if joint in names:
            # a duplicated joint name (malformed message): one of its velocities is used
            assert any(same(got, float(v)) for n, v in zip(names, velocity, strict=True) if n == joint)
        else:
            assert math.isnan(got)


def test_joint_state_empty_and_mismatched_are_rejected():
    index = ros_io.WheelJointIndex(*WHEELS)
    assert ros_io.wheel_speeds(ns(name=[], velocity=[]), 1.0, index) == "no_wheel_joints"
    assert ros_io.wheel_speeds(ns(name=list(WHEELS), velocity=[]), 1.0, index) == "length_mismatch"
    assert ros_io.wheel_speeds(ns(name=list(WHEELS), velocity=[1.0] * 5), 1.0, index) == "length_mismatch"
    # the index cache must follow a changed name list
    a = ros_io.wheel_speeds(ns(name=list(WHEELS), velocity=[1.0, 2.0, 3.0, 4.0]), 1.0, index)
    b = ros_io.wheel_speeds(ns(name=list(reversed(WHEELS)), velocity=[1.0, 2.0, 3.0, 4.0]), 1.0, index)
    assert (a.fl, a.rr) == (1.0, 4.0) and (b.fl, b.rr) == (4.0, 1.0)


def _imu(wz, ax, ay, cov_w, cov_a, az=9.81):
    return ns(angular_velocity=ns(x=0.0, y=0.0, z=wz), linear_acceleration=ns(x=ax, y=ay, z=az),
              angular_velocity_covariance=[cov_w] + [0.0] * 8, linear_acceleration_covariance=[cov_a] + [0.0] * 8,
              orientation_covariance=[-1.0] + [0.0] * 8)


@PROFILE
@given(any_float, any_float, any_float, st.sampled_from([-1.0, 0.0, 0.01, math.nan]),
       st.sampled_from([-1.0, 0.0, 0.1, math.nan]), st.booleans(), st.floats(0, 1e9))
def test_imu_samples(wz, ax, ay, cov_w, cov_a, use_acc, t):
    out = ros_io.imu_samples(_imu(wz, ax, ay, cov_w, cov_a), t, use_acc)
    kinds = [type(s) for s in out]
    assert (YawRate in kinds) == (cov_w != -1.0)
    assert (Acceleration in kinds) == (use_acc and cov_a != -1.0)
    for s in out:
        assert s.t == t
        if isinstance(s, YawRate):
            assert same(s.r, wz)
        else:
            assert same(s.ax, ax) and same(s.ay, ay)


def test_imu_with_all_zero_acceleration_is_a_gyro_only_imu_until_it_reads_something():
    """linear_acceleration left at (0, 0, 0) with covariance 0 (not the −1 of the convention): no
    Acceleration sample while the topic has never given anything else; once it has (an IMU
    without gravity, at rest), zeros are readings."""
    kinds = lambda out: [type(x) for x in out]  # noqa: E731
    zero = _imu(0.2, 0.0, 0.0, 0.0, 0.0, az=0.0)
    gyro_only = ros_io.ImuReader(use_acceleration=True)
    assert [kinds(gyro_only(zero, 1.0 + k)) for k in range(3)] == [[YawRate]] * 3
    assert kinds(gyro_only(_imu(0.2, 0.0, 0.0, 0.0, 0.0, az=-0.0), 4.0)) == [YawRate]
    planar = ros_io.ImuReader(use_acceleration=True)
    assert kinds(planar(_imu(0.2, 0.3, -0.1, 0.0, 0.0, az=0.0), 1.0)) == [YawRate, Acceleration]
    assert kinds(planar(zero, 2.0)) == [YawRate, Acceleration]  # now a reading of 0
    assert kinds(ros_io.ImuReader(True)(_imu(0.2, 0.0, 0.0, 0.0, 0.0), 1.0)) == [YawRate, Acceleration]  # z = g


@PROFILE
@given(any_float, st.floats(0, 1e9))
def test_float64_conversions(x, t):
    s = ros_io.steering(ns(data=x), t)
    f = ros_io.road_friction(ns(data=x), t)
    assert isinstance(s, Steering) and same(s.angle, x)
    assert isinstance(f, RoadFriction) and same(f.phi, x)


@PROFILE
@given(st.integers(0, 2**31 - 1), st.integers(0, 2**32 - 1))
def test_stamp_seconds(sec, nsec):
    t = ros_io.stamp_seconds(ns(stamp=ns(sec=sec, nanosec=nsec)))
    if sec == 0 and nsec == 0:
        assert t is None
    else:
        assert t is not None and math.isfinite(t) and abs(t - (sec + nsec * 1e-9)) < 1e-6


@PROFILE
@given(st.lists(any_float, min_size=14, max_size=14), st.booleans(), st.text(max_size=20),
       st.lists(st.text(max_size=8), max_size=3), st.dictionaries(st.text(max_size=6), any_float, max_size=3))
def test_diagnostic_values_format_anything(xs, flag, message, stale, extras):
    r = CycleResult(*xs[:10], raw_risk=flag, skid_risk=flag, status=Status.INVALID, level=Level.ERROR,
                    message=message, stale=tuple(stale), valid=False, extras=extras)
    kv = ros_io.diagnostic_values(r)
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in kv)
    assert ros_io.diagnostic_message(r)  # never empty
