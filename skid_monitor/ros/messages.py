"""ROS message ↔ monitor conversions, without importing ROS.

Duck-typed on field names, so the same functions serve rclpy messages in the node and ``rosbags``
messages in the bag replay: one conversion, one set of rules, identical results live and offline.
Times are seconds, angles radians, speeds as the message gives them (wheel speeds rad/s).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

from skid_monitor.core.result import CycleResult
from skid_monitor.core.samples import Acceleration, RoadFriction, Sample, Steering, WheelSpeeds, YawRate

__all__ = [
    "DIAGNOSTICS_TOPIC",
    "DIAGNOSTIC_NAME",
    "HARDWARE_ID",
    "INPUT_TOPICS",
    "OUTPUT_TOPICS",
    "ImuReader",
    "InputCounts",
    "WheelJointIndex",
    "diagnostic_message",
    "diagnostic_values",
    "imu_samples",
    "road_friction",
    "stamp_seconds",
    "steering",
    "wheel_speeds",
]

# Input topics (relative names) and their types (README, "ROS 2").
INPUT_TOPICS: dict[str, str] = {
    "wheel_speeds": "sensor_msgs/msg/JointState",
    "imu": "sensor_msgs/msg/Imu",
    "steering_angle": "std_msgs/msg/Float64",
    "road_friction": "std_msgs/msg/Float64",
}

# Output topics (relative names) and their types.
OUTPUT_TOPICS: dict[str, str] = {
    "skid_risk": "std_msgs/msg/Bool",
    "epsilon_z": "std_msgs/msg/Float64",
    "v_xstab": "std_msgs/msg/Float64",
    "slip_ratio": "std_msgs/msg/Float64",
    "front_slip_angle": "std_msgs/msg/Float64",
    "sideslip_angle": "std_msgs/msg/Float64",
}
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTIC_NAME = "skid_monitor: skid risk"
HARDWARE_ID = "skid_monitor"


class InputCounts:
    """Per-topic counts of messages read and of those that never became a sample (with the reason)."""

    def __init__(self) -> None:
        self.by_topic: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))

    def add(self, topic: str, what: str, n: int = 1) -> None:
        """Count ``n`` messages of ``topic`` under ``what`` ("received" or a reason)."""
        self.by_topic[topic][what] += n

    def as_dict(self) -> dict[str, dict[str, int]]:
        """A copy: {topic: {what: count}}."""
        return {t: dict(c) for t, c in self.by_topic.items()}


def stamp_seconds(header: Any) -> float | None:
    """Header stamp in seconds, or None when the stamp is zero (publisher did not stamp)."""
    stamp = header.stamp
    sec, nsec = int(stamp.sec), int(stamp.nanosec)
    if sec == 0 and nsec == 0:
        return None
    return sec + nsec * 1e-9


class WheelJointIndex:
    """Finds the four wheel joints in a JointState by name (cached per name list)."""

    def __init__(self, fl: str, fr: str, rl: str, rr: str) -> None:
        self.names = (fl, fr, rl, rr)
        self._cache_key: tuple[str, ...] | None = None
        self._cache: tuple[int, int, int, int] = (-1, -1, -1, -1)

    def indices(self, names: Sequence[str]) -> tuple[int, int, int, int]:
        """Positions of fl, fr, rl, rr in ``names`` (−1 for one that is missing)."""
        key = tuple(names)
        if key != self._cache_key:
            pos = {n: i for i, n in enumerate(key)}
            fl, fr, rl, rr = (pos.get(n, -1) for n in self.names)
            self._cache = (fl, fr, rl, rr)
            self._cache_key = key
        return self._cache


def wheel_speeds(msg: Any, t: float, index: WheelJointIndex) -> WheelSpeeds | str:
    """A WheelSpeeds sample from a JointState, or the reason it is rejected.

    Wheels not listed in ``msg.name`` are ``nan``; none of the four listed → rejected.
    """
    names, vel = msg.name, msg.velocity
    if len(vel) != len(names):
        return "length_mismatch"
    idx = index.indices(names)
    if idx == (-1, -1, -1, -1):
        return "no_wheel_joints"
    v = [float(vel[i]) if i >= 0 else math.nan for i in idx]
    return WheelSpeeds(t, v[0], v[1], v[2], v[3])


def imu_samples(msg: Any, t: float, use_acceleration: bool, zeros_absent: bool = False) -> list[Sample]:
    """YawRate (and Acceleration when present and trusted) from an Imu message.

    A covariance whose first element is −1 marks the field as absent (sensor_msgs/Imu convention).
    With ``zeros_absent``, so does a linear_acceleration of exactly (0, 0, 0) (see ``ImuReader``).
    """
    out: list[Sample] = []
    if float(msg.angular_velocity_covariance[0]) != -1.0:
        out.append(YawRate(t, float(msg.angular_velocity.z)))
    if use_acceleration and float(msg.linear_acceleration_covariance[0]) != -1.0:
        acc = msg.linear_acceleration
        ax, ay = float(acc.x), float(acc.y)
        if not (zeros_absent and ax == 0.0 and ay == 0.0 and float(acc.z) == 0.0):
            out.append(Acceleration(t, ax, ay))
    return out


class ImuReader:
    """``imu_samples`` for one Imu topic, with one thing remembered: whether it has an accelerometer.

    Until the topic has given a linear_acceleration other than exactly (0, 0, 0), such a reading
    counts as absent. That is a gyro-only IMU that left the field at its default instead of
    setting the covariance to −1, as many do. Taken as a measurement, it would say the car turns
    without lateral acceleration, i.e. that it drifts. Once a non-zero reading has come, zeros are
    readings: a source without gravity (a simulator, a gravity-removed output) can give them at
    rest.
    """

    def __init__(self, use_acceleration: bool) -> None:
        self.use_acceleration = use_acceleration
        self.accelerometer = False  # a non-zero linear_acceleration has been seen

    def __call__(self, msg: Any, t: float) -> list[Sample]:
        out = imu_samples(msg, t, self.use_acceleration, zeros_absent=not self.accelerometer)
        if not self.accelerometer and out and isinstance(out[-1], Acceleration):
            self.accelerometer = True
        return out


def steering(msg: Any, t: float) -> Steering:
    """A Steering sample at ``t`` (s) from a Float64: the angle in rad (the monitor applies ``steering_ratio``)."""
    return Steering(t, float(msg.data))


def road_friction(msg: Any, t: float) -> RoadFriction:
    """A RoadFriction sample at ``t`` (s) from a Float64 (the grip coefficient φ, 1)."""
    return RoadFriction(t, float(msg.data))


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def diagnostic_values(r: CycleResult) -> list[tuple[str, str]]:
    """Key values of /diagnostics (DiagnosticStatus.values), in a fixed order."""
    kv = [
        ("status", r.status),
        ("skid_risk", "true" if r.skid_risk else "false"),
        ("raw_risk", "true" if r.raw_risk else "false"),
        ("V [m/s]", _fmt(r.v_x)),
        ("V_Xstab [m/s]", _fmt(r.v_xstab)),
        ("epsilon_z [rad/s^2]", _fmt(r.epsilon_z)),
        ("omega_z [rad/s]", _fmt(r.omega_z)),
        ("S_x", _fmt(r.slip_ratio)),
        ("delta1 [rad]", _fmt(r.front_slip_angle)),
        ("rear slip angle [rad]", _fmt(r.rear_slip_angle)),
        ("beta [rad]", _fmt(r.sideslip_angle)),
        ("phi", _fmt(r.phi)),
        ("stale inputs", ",".join(r.stale)),
    ]
    kv.extend((k, _fmt(v)) for k, v in r.extras.items())
    return kv


def diagnostic_message(r: CycleResult) -> str:
    """The DiagnosticStatus.message: the reason for the level, never empty."""
    if r.message:
        return r.message
    return "skid risk: V > V_Xstab" if r.skid_risk else "no skid risk"
