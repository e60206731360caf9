"""The drivers' message types as samples (rosbags messages of the shipped and Kilted definitions, the
duck-typed ones the node gets from rclpy alike), the per-sample speed variance in the core, and when
/diagnostics goes out (``DiagnosticsSchedule``) with its status names (``use_fqn``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skid_monitor.bag.msgtypes import EXTRA_TYPES, input_typestore, msg_text
from skid_monitor.core.estimator import Estimator, EstimatorConfig
from skid_monitor.core.params import validate
from skid_monitor.core.samples import Steering, VehicleSpeed
from skid_monitor.io import messages as ros_io
from skid_monitor.io.outputs import status_name
from skid_monitor.ros.diagnostics import MIN_INTERVAL, DiagnosticsSchedule

TS = input_typestore()
T = TS.types


def _header(sec: int, nsec: int, frame: str = "base_link"):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)


def _twist_cov(vx: float, cov0: float, frame: str = "base_link", *, others: float = 0.0):
    V3 = T["geometry_msgs/msg/Vector3"]
    cov = np.full(36, others)
    cov[0] = cov0
    tw = T["geometry_msgs/msg/Twist"](linear=V3(x=vx, y=0.7, z=0.0), angular=V3(x=0.0, y=0.0, z=0.3))
    with_cov = T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov)
    return T[ros_io.INPUT_TYPES["vehicle_speed"][2]](header=_header(5, 250_000_000, frame), twist=with_cov)


def _roundtrip(msg, msgtype: str):
    return TS.deserialize_cdr(TS.serialize_cdr(msg, msgtype), msgtype)


def test_shipped_definitions_are_autowares_with_the_licence_notice():
    from importlib import resources

    assert msg_text("autoware_vehicle_msgs/msg/SteeringReport").splitlines()[0] == "builtin_interfaces/Time stamp"
    assert "float32 longitudinal_velocity" in msg_text("autoware_vehicle_msgs/msg/VelocityReport")
    notice = (resources.files("skid_monitor") / "data" / "msgs" / "autoware_vehicle_msgs" / "NOTICE").read_text()
    assert "Apache License, Version 2.0" in notice and "Autoware Foundation" in notice
    assert set(EXTRA_TYPES) <= set(TS.fielddefs)
    for name, types in ros_io.INPUT_TYPES.items():  # every accepted type is known to the replay's typestore
        assert all(t in TS.fielddefs for t in types), name


def test_steering_report_is_a_road_wheel_angle_at_its_stamp():
    msg = _roundtrip(T["autoware_vehicle_msgs/msg/SteeringReport"](
        stamp=T["builtin_interfaces/msg/Time"](sec=7, nanosec=500_000_000), steering_tire_angle=-0.125),
        "autoware_vehicle_msgs/msg/SteeringReport")
    assert ros_io.message_stamp(msg) == 7.5
    convert = ros_io.input_converter("steering_angle", "autoware_vehicle_msgs/msg/SteeringReport", validate({}))
    assert convert(msg, 7.5) == Steering(7.5, -0.125, road_wheel=True)
    # without a stamp (0): None, the node's and the replay's receive time then
    msg.stamp.sec = msg.stamp.nanosec = 0
    assert ros_io.message_stamp(msg) is None
    assert ros_io.message_stamp(T["std_msgs/msg/Float64"](data=1.0)) is None


def test_velocity_report_gives_the_longitudinal_velocity_only():
    msg = _roundtrip(T["autoware_vehicle_msgs/msg/VelocityReport"](
        header=_header(3, 0), longitudinal_velocity=-2.5, lateral_velocity=0.75, heading_rate=0.5),
        "autoware_vehicle_msgs/msg/VelocityReport")
    convert = ros_io.input_converter("vehicle_speed", "autoware_vehicle_msgs/msg/VelocityReport", validate({}))
    out = convert(msg, 3.0)
    assert out == VehicleSpeed(3.0, -2.5) and math.isnan(out.var)  # no variance given: the parameter's
    framed = ros_io.input_converter("vehicle_speed", "autoware_vehicle_msgs/msg/VelocityReport",
                                    validate({"vehicle_speed.frame_id": "base_footprint"}))
    assert framed(msg, 3.0) == "frame_id_mismatch"


@pytest.mark.parametrize(("cov0", "others", "want"), [
    (0.04, 0.0, 0.04),  # given: this sample's variance
    (0.0, 0.0, math.nan),  # all zero: not given
    (0.0, 0.5, math.nan),  # v_x's own term zero: not given either
    (-1.0, 0.0, ros_io.INVALID_COVARIANCE),
    (math.nan, 0.0, ros_io.INVALID_COVARIANCE),
    (math.inf, 0.0, ros_io.INVALID_COVARIANCE),
])
def test_twist_with_covariance_variance(cov0, others, want):
    msg = _roundtrip(_twist_cov(4.0, cov0, others=others), ros_io.INPUT_TYPES["vehicle_speed"][2])
    out = ros_io.input_converter("vehicle_speed", ros_io.INPUT_TYPES["vehicle_speed"][2], validate({}))(msg, 5.25)
    if isinstance(want, str):
        assert out == want
    else:
        assert isinstance(out, VehicleSpeed) and (out.t, out.v) == (5.25, 4.0)  # linear.y and angular.z unused
        assert out.var == want or (math.isnan(want) and math.isnan(out.var))


def test_odometry_covariance_is_read_too():
    odom = T["nav_msgs/msg/Odometry"]
    P, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    tw = _twist_cov(6.0, 0.01).twist
    msg = odom(header=_header(1, 0, "odom"), child_frame_id="base_link", pose=T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](position=P(x=0.0, y=0.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=np.zeros(36)), twist=tw)
    out = ros_io.input_converter("vehicle_speed", "nav_msgs/msg/Odometry", validate({}))(msg, 1.0)
    assert out == VehicleSpeed(1.0, 6.0, 0.01)


def test_the_samples_variance_is_the_observations():
    """A speed with variance σ² moves v_x as the parameter σ does; nan is the parameter's."""
    base = validate({})

    def after(var: float | None, noise: float = 0.3) -> float:
        est = Estimator(EstimatorConfig.from_params(validate({"estimator.vehicle_speed_noise": noise}, base)))
        est.wheels(0.0, 40.0, 40.0, 40.0, 40.0)
        est.vehicle_speed(0.01, 13.0, var)
        return float(est.x[0])

    assert after(0.05**2) == after(None, 0.05) != after(None)
    assert after(None) == after(0.3**2)
    assert after(0.01**2) > after(0.05**2) > after(None)  # the smaller the variance, the nearer 13 m/s


def test_monitor_takes_a_road_wheel_angle_as_it_is_and_refuses_an_impossible_variance():
    from skid_monitor.core.monitor.config import MonitorConfig
    from skid_monitor.core.monitor.inputs import REJECT_IMPLAUSIBLE, Inputs

    cfg = MonitorConfig.from_params(validate({"steering_ratio": 16.0, "vehicle_speed.use": "always"}))
    est = Estimator(cfg.estimator)
    inputs = Inputs(est, cfg)
    inputs.steering(Steering(0.0, 0.16))
    assert est.steering_angle == pytest.approx(0.01)
    inputs.steering(Steering(0.01, 0.16, road_wheel=True))
    assert est.steering_angle == 0.16
    for var in (-0.1, 0.0, math.inf):
        assert inputs.vehicle_speed(VehicleSpeed(0.02, 10.0, var)) == REJECT_IMPLAUSIBLE
    assert inputs.vehicle_speed(VehicleSpeed(0.02, 10.0, 0.04)) == ""


def test_schedule_steady_once_per_period():
    s = DiagnosticsSchedule(1.0)
    sent = [k for k in range(501) if s.step(k * 0.02, 0)]  # 10 s of 50 Hz cycles at one level
    assert sent == list(range(0, 501, 50))


def test_schedule_level_change_at_once_but_never_faster_than_10_hz():
    s = DiagnosticsSchedule(1.0)
    # the level flips every cycle (50 Hz) for 2 s: a report every 0.1 s, the first at once
    times = [k * 0.02 for k in range(101) if s.step(k * 0.02, k % 2)]
    gaps = np.diff(times)
    assert times[0] == 0.0 and len(times) == 21
    assert gaps.min() >= MIN_INTERVAL - 1e-9 and gaps.max() <= MIN_INTERVAL + 0.02 + 1e-9
    # one change after a quiet second: reported at the cycle it happens
    s = DiagnosticsSchedule(1.0)
    assert s.step(0.0, 0) and not s.step(0.5, 0) and s.step(0.52, 2) and not s.step(0.54, 2)
    assert not s.step(1.50, 2) and s.step(1.52, 2)  # the period counts from the last report
    # a change within 0.1 s of a report waits; one that reverted by then is not reported alone
    assert not s.step(1.56, 0) and s.step(1.62, 0)
    assert not s.step(1.64, 1) and not s.step(1.68, 0) and not s.step(1.72, 0)
    # the clock going back (a bag loop) reports at once
    assert s.step(0.3, 0)
    with pytest.raises(ValueError):
        DiagnosticsSchedule(0.0)


def test_status_names_as_diagnostic_updater_forms_them():
    assert status_name("/car1/skid_monitor", "skid risk") == "/car1/skid_monitor: skid risk"
    assert status_name("/car1/skid_monitor", "skid risk", use_fqn=False) == "skid_monitor: skid risk"
    assert status_name("/skid_monitor", "imu input rate", False) == "skid_monitor: imu input rate"
