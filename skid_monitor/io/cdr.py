"""Direct little-endian CDR decoding of the three input types, for the hot paths: the replay's
reader and the node's polled JointState / Imu inputs (``skid_monitor.ros.polled``).

Only the fields the conversions in ``skid_monitor.io.messages`` read are decoded, into small view
objects with the same attribute names, so the conversion rules stay in one place. Anything else
(big-endian CDR, ROS 1, a message that does not parse) goes through rosbags' deserializer; the
tests check that both give the same samples.
"""

from __future__ import annotations

import struct
from typing import Any

_stamp = struct.Struct("<iiI").unpack_from  # sec, nanosec, frame_id length (after the 4-byte header)
_u32 = struct.Struct("<I").unpack_from
_d = struct.Struct("<d").unpack_from
_imu = struct.Struct("<ddd d 64x ddd d").unpack_from  # from angular_velocity.x: see decode_imu


class Vec3:
    __slots__ = ("x", "y", "z")

    def __init__(self, x: float, y: float, z: float) -> None:
        self.x, self.y, self.z = x, y, z


class Stamp:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, sec: int, nanosec: int, frame_id: str = "") -> None:
        self.stamp = Stamp(sec, nanosec)
        self.frame_id = frame_id


class ImuView:
    """The Imu fields ros_io.imu_samples reads (covariances: their first element only)."""

    __slots__ = ("angular_velocity", "angular_velocity_covariance", "header", "linear_acceleration",
                 "linear_acceleration_covariance")
    header: Header
    angular_velocity: Vec3  # rad/s
    angular_velocity_covariance: tuple[float]
    linear_acceleration: Vec3  # m/s²
    linear_acceleration_covariance: tuple[float]


class JointStateView:
    """The JointState fields ros_io.wheel_speeds and ros_io.steering_from_joint_state read."""

    __slots__ = ("header", "name", "position", "velocity")
    header: Header
    name: list[str]
    position: tuple[float, ...]  # rad (a steering joint)
    velocity: tuple[float, ...]  # rad/s


class Float64View:
    """A std_msgs/Float64."""

    __slots__ = ("data",)
    data: float


def _after_header(raw: bytes) -> tuple[int, int, int]:
    """(sec, nanosec, offset after frame_id) with offsets relative to the CDR payload (raw[4:])."""
    sec, nsec, n = _stamp(raw, 4)
    return sec, nsec, 12 + n


def _frame_id(raw: bytes, end: int) -> str:
    """The header's frame_id, given the payload offset ``end`` after it (``_after_header``)."""
    return str(raw[16:4 + end - 1], "utf-8") if end > 13 else ""


def decode_imu(raw: bytes) -> ImuView:
    """sensor_msgs/Imu: header; orientation (4 d), its covariance (9 d); angular_velocity (3 d),
    its covariance (9 d); linear_acceleration (3 d), its covariance (9 d)."""
    sec, nsec, pos0 = _after_header(raw)
    pos = (pos0 + 7) & ~7  # align 8 for the doubles
    base = 4 + pos + 13 * 8  # skip orientation and its covariance
    if len(raw) < base + 24 * 8:
        raise ValueError("Imu message too short")
    wx, wy, wz, wcov, ax, ay, az, acov = _imu(raw, base)
    m = ImuView()
    m.header = Header(sec, nsec, _frame_id(raw, pos0))
    m.angular_velocity = Vec3(wx, wy, wz)
    m.angular_velocity_covariance = (wcov,)
    m.linear_acceleration = Vec3(ax, ay, az)
    m.linear_acceleration_covariance = (acov,)
    return m


def _doubles(raw: bytes, pos: int) -> tuple[tuple[float, ...], int]:
    """A sequence<double> at payload offset ``pos``; (values, next offset)."""
    pos = (pos + 3) & ~3
    (n,) = _u32(raw, 4 + pos)
    pos += 4
    if n:
        pos = (pos + 7) & ~7
        vals = struct.unpack_from(f"<{n}d", raw, 4 + pos)
        return vals, pos + 8 * n
    return (), pos


def decode_joint_state(raw: bytes) -> JointStateView:
    """sensor_msgs/JointState: header; name (sequence<string>); position, velocity, effort (sequence<double>)."""
    sec, nsec, pos = _after_header(raw)
    pos = (pos + 3) & ~3
    (count,) = _u32(raw, 4 + pos)
    pos += 4
    names = []
    for _ in range(count):
        pos = (pos + 3) & ~3
        (n,) = _u32(raw, 4 + pos)
        start = 4 + pos + 4
        names.append(str(raw[start:start + n - 1], "utf-8"))
        pos += 4 + n
    position, pos = _doubles(raw, pos)
    velocity, _ = _doubles(raw, pos)
    if len(raw) < 4 + pos:
        raise ValueError("JointState message too short")
    m = JointStateView()
    m.header = Header(sec, nsec)
    m.name = names
    m.position = position
    m.velocity = velocity
    return m


def decode_float64(raw: bytes) -> Float64View:
    m = Float64View()
    (m.data,) = _d(raw, 4)
    return m


DECODERS: dict[str, Any] = {
    "sensor_msgs/msg/Imu": decode_imu,
    "sensor_msgs/msg/JointState": decode_joint_state,
    "std_msgs/msg/Float64": decode_float64,
}
