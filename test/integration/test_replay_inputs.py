"""``replay`` of bags with the new inputs (a simulated power-oversteer drive written with rosbags):
a rotated IMU declared by its mounting parameters gives the flags of an aligned one (undeclared it
does not); JointState steering gives what Float64 steering gives; a TwistStamped / Odometry vehicle
speed is used beside the wheel speeds and, without them, still gives the skid-risk flag."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skid_monitor.bag.inputbag import to_ns, write_input_bag
from skid_monitor.bag.replay import replay_bag
from skid_monitor.core.params import validate
from skid_monitor.core.result import Status
from skid_monitor.core.samples import Acceleration, Sample, Steering, VehicleSpeed, WheelSpeeds, YawRate

T0 = 1_767_225_600.0
MOUNTING = (math.pi, 0.1, -math.pi / 2)  # upside down, pitched, turned right: every axis changes
JOINTS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")


@pytest.fixture(scope="module")
def drive():
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    rng = np.random.default_rng(7)
    tr = run.truth  # 100 Hz truth; a vehicle speed at 50 Hz, 0.05 m/s noise, its own clock phase
    speed = [VehicleSpeed(float(t) + T0 + 0.004, float(v + rng.normal(0.0, 0.05)))
             for t, v in zip(tr.t[::2], tr.v_x[::2], strict=True)]
    return samples, speed, validate(run.params())


def _write(path: Path, samples: Sequence[Sample], *, imu_rpy: tuple[float, float, float] | None = None,
           steering_joint: bool = False, speed: Sequence[VehicleSpeed] = (), speed_type: str = "twist",
           wheels: bool = True) -> Path:
    """A rosbag2 mcap of the samples as the node's input topics, with the variants under test."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from scipy.spatial.transform import Rotation

    ts = get_typestore(Stores.ROS2_KILTED)
    T = ts.types
    V3 = T["geometry_msgs/msg/Vector3"]
    Rt = Rotation.from_euler("xyz", imu_rpy).as_matrix().T if imu_rpy else np.eye(3)  # body → IMU axes

    def header(ns: int, frame: str):
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                        frame_id=frame)

    def quat():
        return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)

    acc_at = {to_ns(s.t): s for s in samples if isinstance(s, Acceleration)}
    msgs: list[tuple[int, str, str, object]] = []  # (ns, topic, type, message)
    for s in samples:
        ns = to_ns(s.t)
        if isinstance(s, WheelSpeeds) and wheels:
            msgs.append((ns, "/wheel_speeds", "sensor_msgs/msg/JointState", T["sensor_msgs/msg/JointState"](
                header=header(ns, "base_link"), name=list(JOINTS), position=np.zeros(0),
                velocity=np.array([s.fl, s.fr, s.rl, s.rr]), effort=np.zeros(0))))
        elif isinstance(s, YawRate):
            a = acc_at.get(ns)
            w = Rt @ np.array([0.0, 0.0, s.r])
            f = Rt @ np.array([a.ax, a.ay, 9.81]) if a is not None else np.zeros(3)
            cov = np.array([-1.0] + [0.0] * 8)
            msgs.append((ns, "/imu", "sensor_msgs/msg/Imu", T["sensor_msgs/msg/Imu"](
                header=header(ns, "imu_link"), orientation=quat(), orientation_covariance=cov,
                angular_velocity=V3(x=w[0], y=w[1], z=w[2]), angular_velocity_covariance=np.zeros(9),
                linear_acceleration=V3(x=f[0], y=f[1], z=f[2]),
                linear_acceleration_covariance=np.zeros(9) if a is not None else cov)))
        elif isinstance(s, Steering):
            if steering_joint:  # the steering joint among others, as a /joint_states publisher sends it
                msgs.append((ns, "/steering_angle", "sensor_msgs/msg/JointState", T["sensor_msgs/msg/JointState"](
                    header=header(ns, "base_link"), name=["steering_wheel", "steering"],
                    position=np.array([16.0 * s.angle, s.angle]), velocity=np.zeros(0), effort=np.zeros(0))))
            else:
                msgs.append((ns, "/steering_angle", "std_msgs/msg/Float64", T["std_msgs/msg/Float64"](data=s.angle)))
    for v in speed:
        ns = to_ns(v.t)
        tw = T["geometry_msgs/msg/Twist"](linear=V3(x=v.v, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0))
        if speed_type == "twist":
            msgs.append((ns, "/vehicle_speed", "geometry_msgs/msg/TwistStamped",
                         T["geometry_msgs/msg/TwistStamped"](header=header(ns, "base_link"), twist=tw)))
        else:
            pose = T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0), orientation=quat()),
                covariance=np.zeros(36))
            msgs.append((ns, "/vehicle_speed", "nav_msgs/msg/Odometry", T["nav_msgs/msg/Odometry"](
                header=header(ns, "odom"), child_frame_id="base_link", pose=pose,
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)))))
    msgs.sort(key=lambda m: m[0])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for ns, topic, typ, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ts)
            w.write(conns[topic], ns, ts.serialize_cdr(msg, typ))
    return path


def _replay(bag: Path, out: Path, params):
    return replay_bag(bag, out, params, write_bag=False, plot=False, keep_results=True)


def _flags(rep) -> list[bool]:
    return [r.skid_risk for r in rep.results]


@pytest.fixture(scope="module")
def aligned(drive, tmp_path_factory):
    samples, _, params = drive
    tmp = tmp_path_factory.mktemp("aligned")
    rep = _replay(write_input_bag(tmp / "bag", samples, "mcap"), tmp / "out", params)
    assert any(_flags(rep)), "the drive must contain a skid-risk event"
    return rep


def test_rotated_imu_declared_gives_the_aligned_flags_undeclared_does_not(drive, aligned, tmp_path):
    samples, _, params = drive
    bag = _write(tmp_path / "rotated", samples, imu_rpy=MOUNTING)
    roll, pitch, yaw = MOUNTING
    declared = validate({"imu.mounting_roll": roll, "imu.mounting_pitch": pitch, "imu.mounting_yaw": yaw,
                         "imu.frame_id": "imu_link"}, params)
    rep = _replay(bag, tmp_path / "declared", declared)
    assert _flags(rep) == _flags(aligned)
    assert [(e.start, e.end) for e in rep.events] == [(e.start, e.end) for e in aligned.events]
    # the rotation back reproduces a_y to its last bits: the friction in use, and with it ε_z, to 1e-12
    assert [e.peak_epsilon_z for e in rep.events] == pytest.approx([e.peak_epsilon_z for e in aligned.events],
                                                                   rel=1e-12)
    assert np.allclose([r.v_x for r in rep.results], [r.v_x for r in aligned.results], atol=1e-9, equal_nan=True)
    undeclared = _replay(bag, tmp_path / "undeclared", params)
    assert _flags(undeclared) != _flags(aligned)
    # a wrong frame_id refuses every Imu message, counted, and the yaw rate goes stale: never silent
    wrong = _replay(bag, tmp_path / "wrong_frame", validate({"imu.frame_id": "imu"}, declared))
    assert any("rejected_frame_id_mismatch" in line for line in wrong.input_lines)
    assert not any(_flags(wrong)) and all(r.status in (Status.STALE, Status.NO_DATA) for r in wrong.results)


def test_joint_state_steering_gives_the_float64_flags(drive, aligned, tmp_path):
    samples, _, params = drive
    bag = _write(tmp_path / "joint", samples, steering_joint=True)
    rep = _replay(bag, tmp_path / "out", params)  # the replay takes the type from the bag
    key = [(r.t, r.skid_risk, r.status, r.v_x, r.front_slip_angle) for r in rep.results]
    assert key == [(r.t, r.skid_risk, r.status, r.v_x, r.front_slip_angle) for r in aligned.results]
    assert not any("decoded_by_rosbags" in line or "rejected" in line for line in rep.input_lines)
    other = _replay(bag, tmp_path / "other", validate({"joints.steering": "steering_wheel", "steering_ratio": 16.0},
                                                      params))
    assert _flags(other) == _flags(aligned)  # the steering-wheel joint with its ratio: the same angle


@pytest.mark.parametrize("speed_type", ["twist", "odometry"])
def test_vehicle_speed_beside_the_wheels_and_instead_of_them(drive, aligned, tmp_path, speed_type):
    samples, speed, params = drive
    bag = _write(tmp_path / "both", samples, speed=speed, speed_type=speed_type)
    standby = _replay(bag, tmp_path / "o0", params)  # vehicle_speed.use: fallback, the default
    assert standby.monitor_counts["vehicle_speed"]["standby"] == len(speed)
    assert [(e.start, e.end) for e in standby.events] == [(e.start, e.end) for e in aligned.events]
    # an independent ground speed (the truth + noise here), fused beside the wheels:
    both = _replay(bag, tmp_path / "o1", validate({"vehicle_speed.use": "always"}, params))
    used = both.monitor_counts["vehicle_speed"]
    # a cross-check: it agrees with the wheels until the car spins (then the filter's v_x leaves the truth)
    assert used["used"] > 0.85 * len(speed)
    assert used["received"] == len(speed) == used["used"] + used.get("rejected_outlier", 0)
    assert both.events and abs(both.events[0].start - aligned.events[0].start) < 0.05
    alone = _replay(_write(tmp_path / "alone", samples, speed=speed, speed_type=speed_type, wheels=False),
                    tmp_path / "o2", params)
    statuses = {r.status for r in alone.results}
    assert Status.SPEED_ONLY in statuses and Status.OK not in statuses
    assert alone.monitor_counts["wheel_speeds"]["received"] == 0
    # without the wheels S_x is unknown (0): the flag still comes, later (MODEL: S_x feeds eq. 23 and the gate)
    assert alone.events, "no skid-risk flag from the vehicle speed alone"
    assert aligned.events[0].start <= alone.events[0].start < aligned.events[0].end


def test_speed_samples_written_by_write_input_bag_replay_as_the_samples_run(drive, tmp_path):
    from skid_monitor.bag.inputbag import as_read_back
    from skid_monitor.core.monitor import run_offline

    samples, speed, params = drive
    mixed = sorted([*samples, *speed], key=lambda s: s.t)
    rep = _replay(write_input_bag(tmp_path / "bag", mixed, "mcap"), tmp_path / "out", params)
    offline = list(run_offline(as_read_back(mixed), params))
    assert [(r.t, r.v_x, r.skid_risk, r.status) for r in rep.results] == [
        (r.t, r.v_x, r.skid_risk, r.status) for r in offline]
    assert rep.monitor_counts["vehicle_speed"]["received"] == len(speed)
