"""Samples → the node's input messages, for the DDS tests and the node benchmark (the reverse of
``skid_monitor.io.messages``).

Imports only message types (no rclpy). Times are seconds; a stamp is (sec, nanosec) rounded to 1 ns,
and ``ros_seconds`` gives the float the node reads back from it, so an offline run can be fed
exactly what the node saw.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from skid_monitor.core.samples import Acceleration, RoadFriction, Sample, Steering, WheelSpeeds, YawRate

NS = 1_000_000_000
JOINTS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")


def stamp_ns(t: float) -> int:
    """``t`` (s) in whole nanoseconds."""
    return round(t * 1e9)


def ros_seconds(t: float) -> float:
    """``t`` after the round trip through a header stamp (what ``messages.stamp_seconds`` returns), s."""
    sec, nsec = divmod(stamp_ns(t), NS)
    return sec + nsec * 1e-9


def set_stamp(header: Any, t: float) -> None:
    """Stamp ``header`` with ``t`` (s), rounded to 1 ns."""
    sec, nsec = divmod(stamp_ns(t), NS)
    header.stamp.sec, header.stamp.nanosec = int(sec), int(nsec)


def joint_state(s: WheelSpeeds, joints: tuple[str, ...] = JOINTS) -> JointState:
    """A stamped JointState with the four wheel speeds (rad/s) as ``velocity`` of ``joints``."""
    msg = JointState()
    set_stamp(msg.header, s.t)
    msg.name = list(joints)
    msg.velocity = [s.fl, s.fr, s.rl, s.rr]
    return msg


def imu(t: float, yaw: YawRate | None, acc: Acceleration | None) -> Imu:
    """One Imu message; a field without a sample is marked absent (covariance[0] = −1)."""
    msg = Imu()
    set_stamp(msg.header, t)
    msg.orientation_covariance[0] = -1.0
    if yaw is None:
        msg.angular_velocity_covariance[0] = -1.0
    else:
        msg.angular_velocity.z = float(yaw.r)
    if acc is None:
        msg.linear_acceleration_covariance[0] = -1.0
    else:
        msg.linear_acceleration.x, msg.linear_acceleration.y = float(acc.ax), float(acc.ay)
        msg.linear_acceleration.z = 9.81  # a level IMU reads g, as in the input bags (bag/inputbag.py)
    return msg


def steering_joint_state(s: Steering, joint: str = "steering") -> JointState:
    """A stamped steering JointState (``steering.msg_type: sensor_msgs/msg/JointState``): the angle
    (rad) as the ``position`` of ``joint``, stamped with the sample's time."""
    msg = JointState()
    set_stamp(msg.header, s.t)
    msg.name = [joint]
    msg.position = [float(s.angle)]
    return msg


def float64(x: float) -> Float64:
    """A Float64 (steering angle rad, or road friction φ)."""
    return Float64(data=float(x))


def messages(samples: Iterable[Sample], joints: tuple[str, ...] = JOINTS,
             steering_joint: str | None = None) -> Iterator[tuple[str, Any, float]]:
    """(topic, message, sample time) in time order; a YawRate and an Acceleration with the same stamp
    share one Imu message. RoadFriction becomes a Float64 (no stamp: the node stamps it with the
    cycle that reads it); Steering too, or with ``steering_joint`` a JointState stamped with the
    sample's time (``steering_joint_state``), which a lock-step test can send ahead of its cycle."""
    pending_yaw: YawRate | None = None
    pending_acc: Acceleration | None = None

    def flush() -> Iterator[tuple[str, Any, float]]:
        nonlocal pending_yaw, pending_acc
        if pending_yaw is not None or pending_acc is not None:
            t = (pending_yaw or pending_acc).t  # type: ignore[union-attr]
            yield "imu", imu(t, pending_yaw, pending_acc), t
        pending_yaw = pending_acc = None

    for s in samples:
        if isinstance(s, (YawRate, Acceleration)):
            pending = pending_yaw or pending_acc
            taken = pending_yaw if isinstance(s, YawRate) else pending_acc
            if pending is not None and (pending.t != s.t or taken is not None):
                yield from flush()
            if isinstance(s, YawRate):
                pending_yaw = s
            else:
                pending_acc = s
            continue
        yield from flush()
        if isinstance(s, WheelSpeeds):
            yield "wheel_speeds", joint_state(s, joints), s.t
        elif isinstance(s, Steering):
            yield "steering_angle", (float64(s.angle) if steering_joint is None
                                     else steering_joint_state(s, steering_joint)), s.t
        elif isinstance(s, RoadFriction):
            yield "road_friction", float64(s.phi), s.t
    yield from flush()
