"""Write monitor samples as an input bag (rosbag2 mcap/sqlite3 or ROS 1), for the sample drive and tests.

Topics and types are those the node subscribes to (``ros_io.INPUT_TOPICS``): WheelSpeeds →
sensor_msgs/JointState (velocity, rad/s), YawRate (+ an Acceleration at the same stamp) →
sensor_msgs/Imu, Steering → std_msgs/Float64, RoadFriction → std_msgs/Float64, VehicleSpeed →
geometry_msgs/TwistStamped (twist.linear.x, frame base_link). Header stamps and record times are the
sample times (ns); Float64 has no header, so its record time is its time.

``types`` picks another of the types an input may have (``ros_io.INPUT_TYPES``), as the drivers
publish them: steering as JointState (joint ``steering``) or Autoware's SteeringReport
(``steering_tire_angle``: the sample's angle is taken as the road-wheel angle, so write it with
``steering_ratio`` 1), the vehicle speed as Odometry, TwistWithCovarianceStamped (``twist.covariance[0]``
= the sample's ``var``, 0 when it has none) or Autoware's VelocityReport. Autoware's types come from
the shipped definitions (``bag.msgtypes``); ROS 1 bags take the default types only.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from skid_monitor.core.samples import Acceleration, RoadFriction, Sample, Steering, VehicleSpeed, WheelSpeeds, YawRate

FORMATS = ("mcap", "sqlite3", "ros1")
JOINTS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")


def to_ns(t: float) -> int:
    """Seconds → integer nanoseconds, as a bag stores them."""
    return round(t * 1e9)


def bag_time(t: float) -> float:
    """The time a bag replay reads back for a sample written at ``t`` (ns resolution)."""
    ns = to_ns(t)
    return ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9


def as_read_back(samples: Iterable[Sample]) -> list[Sample]:
    """``samples`` with their times as a replay of the written bag sees them."""
    return [replace(s, t=bag_time(s.t)) for s in samples]


def _messages(samples: Sequence[Sample]) -> list[tuple[str, int, Sample, Acceleration | None]]:
    """(input topic, ns, sample, acceleration for the same Imu) in sample order."""
    out: list[tuple[str, int, Sample, Acceleration | None]] = []
    accel_at: dict[int, Acceleration] = {}
    yaw_ns: set[int] = set()
    for s in samples:
        if isinstance(s, YawRate):
            yaw_ns.add(to_ns(s.t))
    for s in samples:
        if isinstance(s, Acceleration) and to_ns(s.t) in yaw_ns:
            accel_at[to_ns(s.t)] = s
    for s in samples:
        ns = to_ns(s.t)
        if isinstance(s, WheelSpeeds):
            out.append(("wheel_speeds", ns, s, None))
        elif isinstance(s, YawRate):
            out.append(("imu", ns, s, accel_at.get(ns)))
        elif isinstance(s, Acceleration):
            if ns not in yaw_ns:
                out.append(("imu", ns, s, s))
        elif isinstance(s, Steering):
            out.append(("steering_angle", ns, s, None))
        elif isinstance(s, RoadFriction):
            out.append(("road_friction", ns, s, None))
        elif isinstance(s, VehicleSpeed):
            out.append(("vehicle_speed", ns, s, None))
    return out


class _Builder:
    """Message objects of one typestore (ROS 2 or ROS 1 definitions)."""

    def __init__(self, typestore: Any, ros1: bool, joints: Sequence[str], types: Mapping[str, str]) -> None:
        T = typestore.types
        self.T = T
        self.ros1 = ros1
        self.joints = list(joints)
        self.types = types  # input name → message type
        self.seq = 0

    def header(self, ns: int, frame: str) -> Any:
        T = self.T
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        if self.ros1:
            self.seq += 1
            return T["std_msgs/msg/Header"](seq=self.seq, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def build(self, topic: str, ns: int, s: Sample, acc: Acceleration | None) -> Any:
        import numpy as np

        T = self.T
        if topic == "wheel_speeds":
            assert isinstance(s, WheelSpeeds)
            vel = [s.fl, s.fr, s.rl, s.rr]
            keep = [i for i, v in enumerate(vel) if not math.isnan(v)]
            return T["sensor_msgs/msg/JointState"](
                header=self.header(ns, "base_link"), name=[self.joints[i] for i in keep],
                position=np.zeros(0), velocity=np.array([vel[i] for i in keep], dtype=np.float64),
                effort=np.zeros(0))
        if topic == "imu":
            V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
            absent = np.array([-1.0] + [0.0] * 8)
            zero = np.zeros(9)
            r = s.r if isinstance(s, YawRate) else 0.0
            lin = V3(x=acc.ax, y=acc.ay, z=9.81) if acc is not None else V3(x=0.0, y=0.0, z=0.0)
            return T["sensor_msgs/msg/Imu"](
                header=self.header(ns, "imu_link"), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=absent.copy(), angular_velocity=V3(x=0.0, y=0.0, z=r),
                angular_velocity_covariance=zero.copy() if isinstance(s, YawRate) else absent.copy(),
                linear_acceleration=lin,
                linear_acceleration_covariance=zero.copy() if acc is not None else absent.copy())
        typ = self.types[topic]
        if topic == "vehicle_speed":
            assert isinstance(s, VehicleSpeed)
            if typ == "autoware_vehicle_msgs/msg/VelocityReport":
                return T[typ](header=self.header(ns, "base_link"), longitudinal_velocity=s.v, lateral_velocity=0.0,
                              heading_rate=0.0)
            V3 = T["geometry_msgs/msg/Vector3"]
            twist = T["geometry_msgs/msg/Twist"](linear=V3(x=s.v, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0))
            if typ == "geometry_msgs/msg/TwistStamped":
                return T[typ](header=self.header(ns, "base_link"), twist=twist)
            cov = np.zeros(36)
            cov[0] = 0.0 if math.isnan(s.var) else s.var
            with_cov = T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov)
            if typ == "nav_msgs/msg/Odometry":
                P, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
                pose = T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](position=P(x=0.0, y=0.0, z=0.0),
                                                     orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)),
                    covariance=np.zeros(36))
                return T[typ](header=self.header(ns, "odom"), child_frame_id="base_link", pose=pose, twist=with_cov)
            return T[typ](header=self.header(ns, "base_link"), twist=with_cov)
        if topic == "steering_angle" and typ != "std_msgs/msg/Float64":
            assert isinstance(s, Steering)
            if typ == "autoware_vehicle_msgs/msg/SteeringReport":
                stamp = T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                return T[typ](stamp=stamp, steering_tire_angle=s.angle)
            return T[typ](header=self.header(ns, "base_link"), name=["steering"], position=np.array([s.angle]),
                          velocity=np.zeros(0), effort=np.zeros(0))
        value = s.angle if isinstance(s, Steering) else s.phi  # type: ignore[union-attr]
        return T["std_msgs/msg/Float64"](data=float(value))


def write_input_bag(path: str | Path, samples: Sequence[Sample], fmt: str = "mcap", *, namespace: str = "",
                    joints: Sequence[str] = JOINTS, compress: bool = False,
                    types: Mapping[str, str] | None = None) -> Path:
    """Write ``samples`` to a new bag at ``path`` (a directory for rosbag2, a .bag file for ROS 1);
    ``types``: input name → one of the types it may have (``ros_io.INPUT_TYPES``), else its default."""
    from rosbags.typesys import Stores, get_typestore

    from skid_monitor.bag.msgtypes import input_typestore
    from skid_monitor.io.messages import INPUT_TOPICS, accepted_types

    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {FORMATS}, got {fmt!r}")
    chosen = {**INPUT_TOPICS, **(types or {})}
    for name, typ in (types or {}).items():
        if name not in INPUT_TOPICS or typ not in accepted_types(name):
            raise ValueError(f"input {name!r} cannot be written as {typ!r}")
    path = Path(path)
    ns_prefix = "/" + namespace.strip("/") + "/" if namespace.strip("/") else "/"

    msgs = _messages(samples)
    used = [t for t in INPUT_TOPICS if any(m[0] == t for m in msgs)]
    if fmt == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        if chosen != INPUT_TOPICS:
            raise ValueError("ROS 1 bags take the default input types only")
        ts = get_typestore(Stores.ROS1_NOETIC)
        b = _Builder(ts, True, joints, chosen)
        with Writer1(path) as w:
            conns = {t: w.add_connection(ns_prefix + t, INPUT_TOPICS[t], typestore=ts) for t in used}
            for topic, ns, s, acc in msgs:
                typ = INPUT_TOPICS[topic]
                w.write(conns[topic], ns, ts.serialize_ros1(b.build(topic, ns, s, acc), typ))
        return path
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    ts = input_typestore() if chosen != INPUT_TOPICS else get_typestore(Stores.ROS2_KILTED)
    b = _Builder(ts, False, joints, chosen)
    plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
    w2 = Writer2(path, version=9, storage_plugin=plugin)
    if compress and fmt == "mcap":
        w2.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with w2:
        conns = {t: w2.add_connection(ns_prefix + t, chosen[t], typestore=ts) for t in used}
        for topic, ns, s, acc in msgs:
            typ = chosen[topic]
            w2.write(conns[topic], ns, ts.serialize_cdr(b.build(topic, ns, s, acc), typ))
    return path
