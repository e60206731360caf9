"""The inputs beyond the original interface (``skid_monitor.io.messages``): steering from a JointState,
the vehicle speed from TwistStamped / Odometry, the IMU's mounting, lever arm and frame_id; their
parameters; and what the monitor does with a vehicle speed (cross-check, stand-in for the wheels)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.params import validate
from skid_monitor.core.result import Status
from skid_monitor.core.samples import Acceleration, Steering, VehicleSpeed, WheelSpeeds, YawRate
from skid_monitor.errors import ParameterError
from skid_monitor.io import messages as ros_io
from skid_monitor.io.cdr import decode_imu, decode_joint_state

TS = get_typestore(Stores.ROS2_KILTED)
T = TS.types


def _header(frame: str = "base_link", sec: int = 5, nsec: int = 0):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)


def _joint_state(names, position, velocity=()):
    return T["sensor_msgs/msg/JointState"](header=_header(), name=list(names),
                                          position=np.array(position, dtype=np.float64),
                                          velocity=np.array(velocity, dtype=np.float64), effort=np.zeros(0))


def _imu(w, a, frame="imu_link", cov_w=0.0, cov_a=0.0):
    V3 = T["geometry_msgs/msg/Vector3"]
    return T["sensor_msgs/msg/Imu"](
        header=_header(frame), orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.array([-1.0] + [0.0] * 8), angular_velocity=V3(x=w[0], y=w[1], z=w[2]),
        angular_velocity_covariance=np.array([cov_w] + [0.0] * 8), linear_acceleration=V3(x=a[0], y=a[1], z=a[2]),
        linear_acceleration_covariance=np.array([cov_a] + [0.0] * 8))


def _twist(vx, vy=0.0, frame="base_link"):
    V3 = T["geometry_msgs/msg/Vector3"]
    tw = T["geometry_msgs/msg/Twist"](linear=V3(x=vx, y=vy, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0))
    return T["geometry_msgs/msg/TwistStamped"](header=_header(frame), twist=tw)


def _odometry(vx, child="base_link"):
    V3 = T["geometry_msgs/msg/Vector3"]
    pose = T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                         orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=np.zeros(36))
    tw = T["geometry_msgs/msg/TwistWithCovariance"](
        twist=T["geometry_msgs/msg/Twist"](linear=V3(x=vx, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)),
        covariance=np.zeros(36))
    return T["nav_msgs/msg/Odometry"](header=_header("odom"), child_frame_id=child, pose=pose, twist=tw)


# ---------------------------------------------------------------- steering from a JointState
def test_steering_joint_position_is_the_angle_with_its_sign():
    msg = _joint_state(["wheel_fl", "steering", "wheel_fr"], [0.0, 0.12, 0.0], [30.0, 0.0, 31.0])
    s = ros_io.steering_from_joint_state(msg, 5.0, "steering")
    assert s == Steering(5.0, 0.12)  # rad, positive left, unchanged
    right = ros_io.steering_from_joint_state(_joint_state(["steering"], [-0.3]), 5.0, "steering")
    assert isinstance(right, Steering) and right.angle == -0.3


def test_steering_joint_missing_or_without_position_is_a_counted_reason():
    assert ros_io.steering_from_joint_state(_joint_state(["wheel_fl"], [0.1]), 1.0, "steering") == "no_steering_joint"
    no_pos = _joint_state(["steering", "wheel_fl"], [], [0.0, 1.0])  # a publisher that fills velocity only
    assert ros_io.steering_from_joint_state(no_pos, 1.0, "steering") == "length_mismatch"


def test_steering_joint_reads_the_same_from_rclpy_rosbags_and_the_direct_decoder():
    from sensor_msgs.msg import JointState

    live = JointState(name=["steer_link", "steering"], position=[0.5, -0.07])
    bag = _joint_state(["steer_link", "steering"], [0.5, -0.07])
    fast = decode_joint_state(bytes(TS.serialize_cdr(bag, "sensor_msgs/msg/JointState")))
    got = [ros_io.steering_from_joint_state(m, 2.0, "steering") for m in (live, bag, fast)]
    assert got == [Steering(2.0, -0.07)] * 3


# ---------------------------------------------------------------- vehicle speed
def test_twist_and_odometry_speed_signed_in_the_body_frame():
    assert ros_io.vehicle_speed_from_twist(_twist(12.5, vy=0.8), 3.0) == VehicleSpeed(3.0, 12.5)  # .y unused
    assert ros_io.vehicle_speed_from_twist(_twist(-1.5), 3.0) == VehicleSpeed(3.0, -1.5)  # reversing
    assert ros_io.vehicle_speed_from_odometry(_odometry(8.0), 3.0) == VehicleSpeed(3.0, 8.0)
    assert ros_io.vehicle_speed_from_odometry(_odometry(-2.0), 3.0) == VehicleSpeed(3.0, -2.0)


def test_speed_in_another_frame_is_refused_when_the_frame_is_set():
    assert ros_io.vehicle_speed_from_twist(_twist(5.0, frame="odom"), 1.0, "base_link") == "frame_id_mismatch"
    assert ros_io.vehicle_speed_from_odometry(_odometry(5.0, child="gps"), 1.0, "base_link") == "frame_id_mismatch"
    assert isinstance(ros_io.vehicle_speed_from_odometry(_odometry(5.0), 1.0, "base_link"), VehicleSpeed)


def test_subscription_types_follow_the_parameters_and_converters_the_type():
    p = validate({"steering.msg_type": "sensor_msgs/msg/JointState", "vehicle_speed.msg_type": "nav_msgs/msg/Odometry",
                  "joints.steering": "steer"})
    types = ros_io.input_types(p)
    assert types["steering_angle"] == "sensor_msgs/msg/JointState"
    assert types["vehicle_speed"] == "nav_msgs/msg/Odometry"
    assert types["wheel_speeds"] == ros_io.INPUT_TOPICS["wheel_speeds"]
    assert ros_io.input_types(validate({}))["steering_angle"] == "std_msgs/msg/Float64"
    for name, msgtype in types.items():
        assert msgtype in ros_io.accepted_types(name)
    conv = ros_io.input_converter("steering_angle", "sensor_msgs/msg/JointState", p)
    assert conv(_joint_state(["steer"], [0.2]), 1.0) == Steering(1.0, 0.2)
    assert conv(_joint_state(["steering"], [0.2]), 1.0) == "no_steering_joint"
    odo = ros_io.input_converter("vehicle_speed", "nav_msgs/msg/Odometry", p)
    assert odo(_odometry(4.0), 1.0) == VehicleSpeed(1.0, 4.0)


def test_input_parameters_are_checked():
    with pytest.raises(ParameterError, match=r"joints\.steering"):
        validate({"steering.msg_type": "sensor_msgs/msg/JointState", "joints.steering": "wheel_fl"})
    with pytest.raises(ParameterError, match=r"steering\.msg_type"):
        validate({"steering.msg_type": "std_msgs/msg/Float32"})
    with pytest.raises(ParameterError, match=r"imu\.mounting_yaw"):
        validate({"imu.mounting_yaw": 4.0})
    with pytest.raises(ParameterError, match=r"imu\.lever_arm_x"):
        validate({"imu.lever_arm_x": 11.0})


# ---------------------------------------------------------------- IMU mounting
MOUNTINGS = [(math.pi, 0.0, 0.0), (0.0, 0.0, math.pi / 2), (math.pi, 0.1, -math.pi / 2), (0.05, -0.2, 2.5)]


@pytest.mark.parametrize("rpy", MOUNTINGS)
def test_mounting_matrix_is_the_static_transform_rpy(rpy):
    from scipy.spatial.transform import Rotation

    R = np.array(ros_io.ImuMounting(*rpy).matrix()).reshape(3, 3)
    # URDF / tf rpy: fixed axes x, y, z (scipy's extrinsic "xyz"), v_parent = R·v_child
    assert np.allclose(R, Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("rpy", MOUNTINGS)
def test_rotated_imu_declared_gives_body_frame_samples(rpy):
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", rpy).as_matrix()
    w_body, a_body = np.array([0.01, -0.02, 0.4]), np.array([1.5, 3.2, 9.81])
    w_imu, a_imu = R.T @ w_body, R.T @ a_body  # what the rotated IMU measures
    msg = _imu(w_imu.tolist(), a_imu.tolist())
    reader = ros_io.ImuReader(True, ros_io.ImuMounting(*rpy))
    yaw, acc = reader.read(msg, 1.0)
    assert isinstance(yaw, YawRate) and yaw.r == pytest.approx(0.4, abs=1e-12)
    assert isinstance(acc, Acceleration)
    assert (acc.ax, acc.ay) == pytest.approx((1.5, 3.2), abs=1e-12)
    plain = ros_io.ImuReader(True).read(msg, 1.0)  # undeclared: the IMU's own axes, other numbers
    assert isinstance(plain, list) and not (plain[0].r == pytest.approx(0.4, abs=1e-3)
                                            and plain[1].ay == pytest.approx(3.2, abs=1e-3))


def test_upside_down_imu_undeclared_flips_the_yaw_rate_declared_does_not():
    msg = _imu([0.0, 0.0, -0.3], [0.0, -2.0, -9.81])  # roll π: z and y point the other way
    assert ros_io.ImuReader(True).read(msg, 1.0)[0].r == pytest.approx(-0.3)
    flipped = ros_io.ImuReader(True, ros_io.ImuMounting(roll=math.pi)).read(msg, 1.0)
    assert flipped[0].r == pytest.approx(0.3) and flipped[1].ay == pytest.approx(2.0)


def test_absent_fields_stay_absent_when_rotated():
    m = ros_io.ImuMounting(yaw=math.pi / 2)
    gyro_only = ros_io.ImuReader(True, m)
    assert [type(s) for s in gyro_only.read(_imu([0, 0, 0.2], [0, 0, 0]), 1.0)] == [YawRate]  # zeros: no accelerometer
    assert [type(s) for s in gyro_only.read(_imu([0, 0, 0.2], [1, 0, 9.8], cov_w=-1.0), 1.1)] == [Acceleration]
    assert ros_io.input_converter("imu", "sensor_msgs/msg/Imu", validate({"imu.mounting_yaw": 1.0}))(
        _imu([0, 0, 0.2], [1, 0, 9.8], cov_w=-1.0, cov_a=-1.0), 1.0) == "no_usable_field"


def test_frame_id_mismatch_is_refused_with_a_reason():
    reader = ros_io.ImuReader(True, ros_io.ImuMounting(frame_id="imu_link"))
    assert reader.read(_imu([0, 0, 0.1], [0, 1, 9.8], frame="gps_link"), 1.0) == "frame_id_mismatch"
    assert reader(_imu([0, 0, 0.1], [0, 1, 9.8], frame="gps_link"), 1.0) == []
    assert len(reader.read(_imu([0, 0, 0.1], [0, 1, 9.8], frame="imu_link"), 1.0)) == 2
    # the direct decoder carries the frame_id, so the replay's fast path checks it too
    raw = bytes(TS.serialize_cdr(_imu([0, 0, 0.1], [0, 1, 9.8], frame="gps_link"), "sensor_msgs/msg/Imu"))
    assert decode_imu(raw).header.frame_id == "gps_link"
    assert reader.read(decode_imu(raw), 1.0) == "frame_id_mismatch"


def test_lever_arm_steady_turn_removes_the_centripetal_terms():
    x, y, r = 1.2, 0.3, 0.5
    reader = ros_io.ImuReader(True, ros_io.ImuMounting(lever_x=x, lever_y=y))
    a_cg = (0.4, 6.0)
    for k in range(50):  # constant r: dr/dt = 0; the IMU reads a_cg − r²·p
        out = reader.read(_imu([0, 0, r], [a_cg[0] - r * r * x, a_cg[1] - r * r * y, 9.81]), 1.0 + 0.01 * k)
    assert (out[1].ax, out[1].ay) == pytest.approx(a_cg, abs=1e-9)


def test_lever_arm_yaw_acceleration_term_after_the_low_pass():
    x, rdot = 1.5, 2.0  # m ahead of the CG, rad/s² of yaw acceleration
    reader = ros_io.ImuReader(True, ros_io.ImuMounting(lever_x=x))
    for k in range(100):
        t = 0.01 * k
        r = rdot * t
        out = reader.read(_imu([0, 0, r], [-r * r * x, 3.0 + rdot * x, 9.81]), t)
    # after 1 s = 20 τ the low-passed dr/dt has settled on the ramp's slope
    assert out[1].ay == pytest.approx(3.0, abs=1e-3) and out[1].ax == pytest.approx(0.0, abs=1e-9)
    plain = ros_io.ImuReader(True).read(_imu([0, 0, 1.0], [0.0, 3.0 + rdot * x, 9.81]), 1.0)
    assert plain[1].ay == pytest.approx(3.0 + rdot * x)  # undeclared: the offset point's reading


# ---------------------------------------------------------------- the monitor and a vehicle speed
def _drive(monitor: Monitor, t0: float, t1: float, wheels: bool, speed: float | None, w: float = 12.0 / 0.29):
    """Straight, slowly turning drive samples at 100 Hz, cycles at 100 Hz; returns the last result."""
    r = None
    n = round((t1 - t0) * 100)
    for k in range(n):
        t = t0 + 0.01 * k
        if wheels:
            monitor.push(WheelSpeeds(t, w, w, w, w))
        if speed is not None:
            monitor.push(VehicleSpeed(t + 0.002, speed))
        monitor.push(YawRate(t + 0.001, 0.1))
        monitor.push(Steering(t + 0.003, 0.01))
        r = monitor.cycle(t + 0.005)
    return r


def test_vehicle_speed_stands_in_for_missing_wheels():
    m = Monitor()
    r = _drive(m, 0.0, 1.0, wheels=False, speed=12.0)
    assert r.valid and r.status == Status.SPEED_ONLY and r.v_x == pytest.approx(12.0, abs=0.05)
    assert r.slip_ratio == 0.0 and "S_x unknown" in r.message
    assert m.counts()["vehicle_speed"]["used"] == 100
    m2 = Monitor()
    r2 = _drive(m2, 0.0, 1.0, wheels=True, speed=None)
    r2 = _drive(m2, 1.0, 1.5, wheels=False, speed=None)  # wheels and no speed: stale as before
    assert r2.status == Status.STALE and "wheel_speeds" in r2.stale


def test_wheels_gone_mid_drive_switch_to_speed_only_and_back():
    m = Monitor()
    assert _drive(m, 0.0, 1.0, wheels=True, speed=12.0).status != Status.SPEED_ONLY
    r = _drive(m, 1.0, 2.0, wheels=False, speed=12.0)
    assert r.status == Status.SPEED_ONLY and not r.stale and r.slip_ratio == 0.0
    assert _drive(m, 2.0, 2.5, wheels=True, speed=12.0).status != Status.SPEED_ONLY


def test_vehicle_speed_beside_fresh_wheels_stands_by_and_is_counted():
    """vehicle_speed.use: fallback (the default): beside fresh undriven wheels a vehicle speed is kept
    (it keeps the input fresh) but not used, counted as standby, even 8 m/s off the wheels' 12 m/s."""
    m = Monitor()
    _drive(m, 0.0, 1.0, wheels=True, speed=None)
    r = _drive(m, 1.0, 2.0, wheels=True, speed=20.0)
    c = m.counts()["vehicle_speed"]
    assert c.get("standby", 0) == 100 and c["used"] == 0 and c["received"] == 100
    assert r.v_x == pytest.approx(12.0, abs=0.05)


def test_vehicle_speed_disagreeing_with_the_wheels_is_counted_not_used():
    m = Monitor({"vehicle_speed.use": "always"})  # an independent ground speed, fused beside the wheels
    _drive(m, 0.0, 1.0, wheels=True, speed=None)
    r = _drive(m, 1.0, 2.0, wheels=True, speed=20.0)  # 8 m/s off the wheels' 12 m/s
    c = m.counts()["vehicle_speed"]
    assert c.get("rejected_outlier", 0) == 100 and c["used"] == 0
    assert r.v_x == pytest.approx(12.0, abs=0.05)


@pytest.mark.parametrize("drive", ["rear", "all"])
def test_a_vehicle_speed_stands_by_beside_the_undriven_wheels(drive):
    """By default (vehicle_speed.use: fallback) a vehicle speed beside fresh undriven wheels stands by:
    the results are those without it, every sample counted as standby. With all-wheel drive no axle is
    undriven, and the speed is used."""
    from skid_monitor.sim import simulator as sim

    r = sim.simulate(sim.standard_power_oversteer(), seed=3)
    rd = float(r.vehicle["vehicle.wheel_radius"])
    speed = [VehicleSpeed(s.t + 0.001, rd * (s.fl + s.fr) / 2.0) for s in r.samples if isinstance(s, WheelSpeeds)]
    mixed = sorted([*r.samples, *speed], key=lambda s: s.t)
    params = {**r.params(), "drive": drive}
    alone = list(run_offline(r.samples, params))
    m = Monitor(params)
    with_speed = list(run_offline(mixed, monitor=m))
    c = m.counts()["vehicle_speed"]
    assert c["received"] == len(speed)
    if drive == "rear":
        assert c.get("standby", 0) == len(speed) and c["used"] == 0
        assert [(x.t, x.v_x, x.skid_risk, x.status) for x in with_speed] == [
            (x.t, x.v_x, x.skid_risk, x.status) for x in alone]
    else:
        assert c.get("standby", 0) == 0 and c["used"] > 0.9 * len(speed)


def test_reversing_speed_gives_no_risk():
    m = Monitor()
    r = _drive(m, 0.0, 1.0, wheels=False, speed=-3.0)
    assert r.v_x < 0 and r.status == Status.NOT_MOVING and not r.skid_risk
