"""ROS message ↔ monitor conversions, without importing ROS.

Duck-typed on field names, so the same functions serve rclpy messages in the node and ``rosbags``
messages in the bag replay: one conversion, one set of rules, identical results live and offline.
Times are seconds, angles radians, speeds as the message gives them (wheel speeds rad/s).

Inputs beyond the original interface (docs/INTERFACE.md, "Inputs"), for a subscriber built from the
tables: ``INPUT_TOPICS`` (name → default type), ``INPUT_TYPES`` / ``INPUT_TYPE_PARAMS`` (the types an
input can have and the parameter that picks one), ``input_types(params)`` (name → the type to
subscribe) and ``input_converter(name, msgtype, params)`` (the conversion for it: the node and the bag
replay call the same one). The conversions themselves: ``steering_from_joint_state(msg, t, joint_name)``,
``steering_from_report(msg, t)`` (Autoware's SteeringReport), ``vehicle_speed_from_twist(msg, t)``,
``vehicle_speed_from_twist_covariance(msg, t)``, ``vehicle_speed_from_odometry(msg, t)``,
``vehicle_speed_from_report(msg, t)`` (Autoware's VelocityReport) (a sample, or the reason string of a
counted skip) and ``ImuReader`` (mounting rotation, lever arm and frame_id check from the ``imu.*``
parameters: ``ImuReader.from_params``). ``message_stamp(msg)``: the stamp of a message with a header or,
as SteeringReport, a ``stamp`` field. Topic names and types of the inputs and outputs, the
/diagnostics status of a cycle (``diagnostic_values``, ``diagnostic_message``) and ``InputCounts`` (what
never became a sample) are here too: the node (``ros/``) and the bags (``bag/``) share all of it.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from skid_monitor.core.result import CycleResult
from skid_monitor.core.samples import (
    Acceleration,
    RoadFriction,
    Sample,
    Steering,
    VehicleSpeed,
    WheelSpeeds,
    YawRate,
)

__all__ = [
    "DIAGNOSTICS_TOPIC",
    "DIAGNOSTIC_NAME",
    "HARDWARE_ID",
    "INPUT_TOPICS",
    "INPUT_TYPES",
    "INPUT_TYPE_PARAMS",
    "INVALID_COVARIANCE",
    "LEVER_ARM_GAP",
    "LEVER_ARM_TAU",
    "OUTPUT_TOPICS",
    "Converter",
    "ImuMounting",
    "ImuReader",
    "InputCounts",
    "WheelJointIndex",
    "accepted_types",
    "diagnostic_message",
    "diagnostic_values",
    "imu_samples",
    "input_converter",
    "input_types",
    "message_stamp",
    "road_friction",
    "stamp_seconds",
    "steering",
    "steering_from_joint_state",
    "steering_from_report",
    "twist_variance",
    "vehicle_speed_from_odometry",
    "vehicle_speed_from_report",
    "vehicle_speed_from_twist",
    "vehicle_speed_from_twist_covariance",
    "wheel_speeds",
]


# Input topics (relative names) and their types (README, "ROS 2").
INPUT_TOPICS: dict[str, str] = {
    "wheel_speeds": "sensor_msgs/msg/JointState",
    "imu": "sensor_msgs/msg/Imu",
    "steering_angle": "std_msgs/msg/Float64",  # the default of steering.msg_type (INPUT_TYPES)
    "road_friction": "std_msgs/msg/Float64",
    "vehicle_speed": "geometry_msgs/msg/TwistStamped",  # optional; the default of vehicle_speed.msg_type
}

# Inputs that take one of several types: the parameter that picks the node's subscription type …
INPUT_TYPE_PARAMS: dict[str, str] = {
    "steering_angle": "steering.msg_type",
    "vehicle_speed": "vehicle_speed.msg_type",
}
# … and the types it may be (the bag replay takes whichever of them the bag has).
INPUT_TYPES: dict[str, tuple[str, ...]] = {
    "steering_angle": ("std_msgs/msg/Float64", "sensor_msgs/msg/JointState",
                       "autoware_vehicle_msgs/msg/SteeringReport"),
    "vehicle_speed": ("geometry_msgs/msg/TwistStamped", "nav_msgs/msg/Odometry",
                      "geometry_msgs/msg/TwistWithCovarianceStamped", "autoware_vehicle_msgs/msg/VelocityReport"),
}
INVALID_COVARIANCE = "invalid_covariance"  # a twist.covariance[0] (v_x variance) < 0, nan or inf
# (The rclpy classes of the Autoware types, from a package a ROS machine may lack: ros.msgtypes.)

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
DIAGNOSTIC_NAME = "/skid_monitor: skid risk"  # of a node without namespace: "<fully qualified node name>: skid risk"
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


def message_stamp(msg: Any) -> float | None:
    """The stamp (s) of a message with a ``header`` or, as Autoware's SteeringReport, a ``stamp``
    field; None when it has neither (Float64) or the stamp is zero."""
    header = getattr(msg, "header", None)
    if header is None:
        header = msg if hasattr(msg, "stamp") else None
        if header is None:
            return None
    return stamp_seconds(header)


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


LEVER_ARM_TAU = 0.05  # s, low-pass time constant of the yaw acceleration dr/dt for the lever-arm correction
LEVER_ARM_GAP = 0.5  # s, a longer gap between gyro readings restarts dr/dt from 0


@dataclass(frozen=True, slots=True)
class ImuMounting:
    """Where the IMU sits on the body (base) frame, REP-103, from the ``imu.*`` parameters.

    ``roll``, ``pitch``, ``yaw`` (rad): the IMU frame's orientation in the body frame, as the rpy of a
    URDF joint or a static transform body → imu (R = Rz(yaw)·Ry(pitch)·Rx(roll); v_body = R·v_imu).
    ``lever_x/y/z`` (m): the IMU's position from the centre of mass, in the body frame. ``frame_id``:
    the header.frame_id the IMU's messages must carry ('' = not checked).
    """

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    lever_x: float = 0.0
    lever_y: float = 0.0
    lever_z: float = 0.0
    frame_id: str = ""

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> ImuMounting:
        """From validated parameters (``imu.mounting_roll`` … ``imu.lever_arm_z``, ``imu.frame_id``)."""
        return cls(float(p["imu.mounting_roll"]), float(p["imu.mounting_pitch"]), float(p["imu.mounting_yaw"]),
                   float(p["imu.lever_arm_x"]), float(p["imu.lever_arm_y"]), float(p["imu.lever_arm_z"]),
                   str(p["imu.frame_id"]))

    @property
    def rotated(self) -> bool:
        return self.roll != 0.0 or self.pitch != 0.0 or self.yaw != 0.0

    @property
    def offset(self) -> bool:
        """The IMU is not at the centre of mass in the plane (lever_z changes nothing in-plane)."""
        return self.lever_x != 0.0 or self.lever_y != 0.0

    def matrix(self) -> tuple[float, float, float, float, float, float, float, float, float]:
        """R (row-major) with v_body = R·v_imu."""
        cr, sr = math.cos(self.roll), math.sin(self.roll)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
                sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
                -sp, cp * sr, cp * cr)


class ImuReader:
    """``imu_samples`` for one Imu topic, in the body frame: the mounting rotation and the lever arm
    applied, the frame_id checked; one thing remembered: whether the IMU has an accelerometer.

    Until the topic has given a linear_acceleration other than exactly (0, 0, 0), such a reading
    counts as absent. That is a gyro-only IMU that left the field at its default instead of
    setting the covariance to −1, as many do. Taken as a measurement, it would say the car turns
    without lateral acceleration, i.e. that it drifts. Once a non-zero reading has come, zeros are
    readings: a source without gravity (a simulator, a gravity-removed output) can give them at
    rest.

    Mounting (``ImuMounting``): angular_velocity and linear_acceleration are rotated into the body
    frame (v_body = R·v_imu) before the samples are made, so gravity of a tilted IMU goes to z.
    An IMU off the centre of mass by (x, y) reads a_p = a_cg + ṙ×p + r×(r×p), in the plane
    a_x,p = a_x − ṙ·y − r²·x, a_y,p = a_y + ṙ·x − r²·y; the reader undoes it with the gyro's r and
    its derivative ṙ, differenced and low-passed (``LEVER_ARM_TAU``). Roll and pitch rates are
    left out (a planar body). A message whose header.frame_id is not ``frame_id`` is refused
    (``frame_id_mismatch``, counted): the declared mounting is not known to hold for it.
    ``read`` returns the samples, or the reason string of a refused message; ``__call__`` only the
    samples (none for a refused one), for callers that count an empty result themselves.
    """

    def __init__(self, use_acceleration: bool, mounting: ImuMounting | None = None) -> None:
        self.use_acceleration = use_acceleration
        self.accelerometer = False  # a non-zero linear_acceleration has been seen
        self.mounting = m = mounting or ImuMounting()
        self._plain = not (m.rotated or m.offset)  # the message's own axes are the body's
        self._R = m.matrix()
        self._r = 0.0  # rad/s, last body yaw rate (lever arm)
        self._rdot = 0.0  # rad/s², its low-passed derivative
        self._t_r: float | None = None  # s, its stamp

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> ImuReader:
        """From validated parameters (``imu.use_acceleration`` and ``ImuMounting.from_params``)."""
        return cls(bool(p["imu.use_acceleration"]), ImuMounting.from_params(p))

    def __call__(self, msg: Any, t: float) -> list[Sample]:
        out = self.read(msg, t)
        return [] if isinstance(out, str) else out

    def read(self, msg: Any, t: float) -> list[Sample] | str:
        """The samples of one Imu message at ``t`` (s), or why it is refused (``frame_id_mismatch``)."""
        frame = self.mounting.frame_id
        if frame and msg.header.frame_id != frame:
            return "frame_id_mismatch"
        if self._plain:
            out = imu_samples(msg, t, self.use_acceleration, zeros_absent=not self.accelerometer)
        else:
            out = self._body_samples(msg, t)
        if not self.accelerometer and out and isinstance(out[-1], Acceleration):
            self.accelerometer = True
        return out

    def _body_samples(self, msg: Any, t: float) -> list[Sample]:
        """imu_samples' rules on the vectors rotated into the body frame, a_x, a_y moved to the CG."""
        R = self._R
        out: list[Sample] = []
        if float(msg.angular_velocity_covariance[0]) != -1.0:
            w = msg.angular_velocity
            r = R[6] * float(w.x) + R[7] * float(w.y) + R[8] * float(w.z)
            out.append(YawRate(t, r))
            self._track_yaw(t, r)
        if self.use_acceleration and float(msg.linear_acceleration_covariance[0]) != -1.0:
            acc = msg.linear_acceleration
            x, y, z = float(acc.x), float(acc.y), float(acc.z)
            if self.accelerometer or not (x == 0.0 and y == 0.0 and z == 0.0):
                ax = R[0] * x + R[1] * y + R[2] * z
                ay = R[3] * x + R[4] * y + R[5] * z
                m = self.mounting
                if m.offset:
                    r2, rdot = self._r * self._r, self._rdot
                    ax += rdot * m.lever_y + r2 * m.lever_x
                    ay += r2 * m.lever_y - rdot * m.lever_x
                out.append(Acceleration(t, ax, ay))
        return out

    def _track_yaw(self, t: float, r: float) -> None:
        """Keep the body yaw rate and its low-passed derivative for the lever-arm correction."""
        if not (math.isfinite(r) and math.isfinite(t)):
            return
        t0 = self._t_r
        if t0 is not None:
            dt = t - t0
            if dt <= 0.0:
                return  # a repeated or older stamp: keep the newer state
            if dt > LEVER_ARM_GAP:
                self._rdot = 0.0
            else:
                self._rdot += dt / (LEVER_ARM_TAU + dt) * ((r - self._r) / dt - self._rdot)
        self._r, self._t_r = r, t


def steering(msg: Any, t: float) -> Steering:
    """A Steering sample at ``t`` (s) from a Float64: the angle in rad (the monitor applies ``steering_ratio``)."""
    return Steering(t, float(msg.data))


def steering_from_joint_state(msg: Any, t: float, joint_name: str) -> Steering | str:
    """A Steering sample at ``t`` (s) from the position of joint ``joint_name`` in a JointState (rad,
    positive left: a steering joint whose axis points up, REP-103; like the Float64 input a road-wheel
    or steering-wheel angle per ``steering_ratio``), or the reason: ``no_steering_joint`` (not in
    ``msg.name``: e.g. a /joint_states message of another publisher), ``length_mismatch`` (position
    not one value per name, or empty)."""
    names = msg.name
    try:
        i = names.index(joint_name)
    except ValueError:
        return "no_steering_joint"
    pos = msg.position
    if len(pos) != len(names):
        return "length_mismatch"
    return Steering(t, float(pos[i]))


def steering_from_report(msg: Any, t: float) -> Steering:
    """A Steering sample at ``t`` (s) from Autoware's SteeringReport: ``steering_tire_angle``, the
    road-wheel (tyre) angle in rad, positive left; ``road_wheel``, so ``steering_ratio`` does not apply."""
    return Steering(t, float(msg.steering_tire_angle), True)


def twist_variance(covariance: Sequence[float]) -> float | None:
    """The v_x variance of a TwistWithCovariance's row-major 6×6 ``covariance`` ((m/s)²): element 0
    when > 0 (and finite); ``nan`` when it is not given (0: the all-zero matrix of a publisher that
    fills none, or one that fills other terms only); None when it cannot be a variance (< 0, nan, inf)."""
    var = float(covariance[0]) if len(covariance) else 0.0
    if var == 0.0:
        return math.nan
    if not 0.0 < var < math.inf:
        return None
    return var


def vehicle_speed_from_twist(msg: Any, t: float, frame_id: str = "") -> VehicleSpeed | str:
    """A VehicleSpeed at ``t`` (s) from a TwistStamped: twist.linear.x, m/s, signed (negative reversing),
    in the body frame; ``frame_id_mismatch`` when ``frame_id`` is set and header.frame_id differs.
    linear.y is not used (see docs/INTERFACE.md, "The vehicle speed input")."""
    if frame_id and msg.header.frame_id != frame_id:
        return "frame_id_mismatch"
    return VehicleSpeed(t, float(msg.twist.linear.x))


def _speed_with_covariance(twist: Any, t: float, frame: str, frame_id: str) -> VehicleSpeed | str:
    """A TwistWithCovariance's linear.x (m/s) at ``t`` (s) in ``frame``, its covariance[0] the variance
    (``twist_variance``): ``frame_id_mismatch`` when ``frame_id`` is set and is not ``frame``,
    ``invalid_covariance`` when the variance is negative or nan."""
    if frame_id and frame != frame_id:
        return "frame_id_mismatch"
    var = twist_variance(twist.covariance)
    if var is None:
        return INVALID_COVARIANCE
    return VehicleSpeed(t, float(twist.twist.linear.x), var)


def vehicle_speed_from_odometry(msg: Any, t: float, frame_id: str = "") -> VehicleSpeed | str:
    """A VehicleSpeed at ``t`` (s) from an Odometry: twist.twist.linear.x, m/s, signed, in the frame
    child_frame_id (REP-105: the body), with twist.covariance[0] as its variance where given
    (``twist_variance``; ``invalid_covariance`` when negative or nan); ``frame_id_mismatch`` when
    ``frame_id`` is set and differs."""
    return _speed_with_covariance(msg.twist, t, msg.child_frame_id, frame_id)


def vehicle_speed_from_twist_covariance(msg: Any, t: float, frame_id: str = "") -> VehicleSpeed | str:
    """A VehicleSpeed at ``t`` (s) from a TwistWithCovarianceStamped (robot_localization, Autoware's
    converters): twist.twist.linear.x, m/s, signed, in header.frame_id, with twist.covariance[0] as its
    variance where given (``twist_variance``; ``invalid_covariance`` when negative or nan);
    ``frame_id_mismatch`` when ``frame_id`` is set and differs. linear.y and the angular terms are
    not used."""
    return _speed_with_covariance(msg.twist, t, msg.header.frame_id, frame_id)


def vehicle_speed_from_report(msg: Any, t: float, frame_id: str = "") -> VehicleSpeed | str:
    """A VehicleSpeed at ``t`` (s) from Autoware's VelocityReport: ``longitudinal_velocity``, m/s,
    signed, in header.frame_id (base_link); ``frame_id_mismatch`` when ``frame_id`` is set and differs.
    ``lateral_velocity`` is not used (as a TwistStamped's linear.y), nor ``heading_rate`` (the yaw
    rate comes from the IMU's gyro)."""
    if frame_id and msg.header.frame_id != frame_id:
        return "frame_id_mismatch"
    return VehicleSpeed(t, float(msg.longitudinal_velocity))


Converter = Callable[[Any, float], "Sample | list[Sample] | str"]
"""A message and its time (s) → a sample, samples, or the reason string of a counted skip."""


def input_types(params: Mapping[str, Any]) -> dict[str, str]:
    """Input name → the message type to subscribe with, per ``INPUT_TYPE_PARAMS`` (validated params)."""
    out = dict(INPUT_TOPICS)
    for name, pname in INPUT_TYPE_PARAMS.items():
        out[name] = str(params[pname])
    return out


def accepted_types(name: str) -> tuple[str, ...]:
    """The message types input ``name`` may have (the first is the default)."""
    return INPUT_TYPES.get(name, (INPUT_TOPICS[name],))


def input_converter(name: str, msgtype: str, params: Mapping[str, Any]) -> Converter:
    """The conversion of input ``name`` carried as ``msgtype`` (one of ``accepted_types(name)``), with
    the parameters it needs; stateful ones (the wheel index, ``ImuReader``) are made once here."""
    p = params
    if name == "wheel_speeds":
        index = WheelJointIndex(str(p["joints.fl"]), str(p["joints.fr"]), str(p["joints.rl"]), str(p["joints.rr"]))
        return lambda msg, t: wheel_speeds(msg, t, index)
    if name == "imu":
        imu = ImuReader.from_params(p)
        return lambda msg, t: imu.read(msg, t) or "no_usable_field"
    if name == "steering_angle":
        if msgtype == "sensor_msgs/msg/JointState":
            joint = str(p["joints.steering"])
            return lambda msg, t: steering_from_joint_state(msg, t, joint)
        if msgtype == "autoware_vehicle_msgs/msg/SteeringReport":
            return steering_from_report
        return steering
    if name == "vehicle_speed":
        frame = str(p["vehicle_speed.frame_id"])
        speed = {"nav_msgs/msg/Odometry": vehicle_speed_from_odometry,
                 "geometry_msgs/msg/TwistWithCovarianceStamped": vehicle_speed_from_twist_covariance,
                 "autoware_vehicle_msgs/msg/VelocityReport": vehicle_speed_from_report,
                 }.get(msgtype, vehicle_speed_from_twist)
        return lambda msg, t: speed(msg, t, frame)
    if name == "road_friction":
        return road_friction
    raise ValueError(f"unknown input {name!r}")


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
        ("phi_std", _fmt(r.phi_std)),
        ("phi_source", r.phi_source),
    ]
    kv.extend((k, _fmt(v)) for k, v in r.extras.items())
    return kv


def diagnostic_message(r: CycleResult) -> str:
    """The DiagnosticStatus.message: the reason for the level, never empty."""
    if r.message:
        return r.message
    return "skid risk: V > V_Xstab" if r.skid_risk else "no skid risk"
