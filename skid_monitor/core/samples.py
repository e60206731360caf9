"""Timestamped measurements, the only input of the monitor pipeline.

Every adapter (ROS topics, CAN bus, CAN logs, bags, simulator) turns what it reads into these
samples, in SI units and the body frame of REP-103 / ISO 8855 (x forward, y left, z up, yaw rate
positive counter-clockwise). Times ``t`` are seconds on the source's clock (header stamp, CAN frame
timestamp, bag time). A missing value inside a sample is ``nan``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class Channel(IntEnum):
    """The monitor's input channels; their names are used in diagnostics and counts."""

    WHEELS = 0
    YAW_RATE = 1
    STEERING = 2
    ACCEL = 3
    FRICTION = 4
    SPEED = 5


CHANNEL_NAMES: dict[Channel, str] = {
    Channel.WHEELS: "wheel_speeds",
    Channel.YAW_RATE: "yaw_rate",
    Channel.STEERING: "steering_angle",
    Channel.ACCEL: "acceleration",
    Channel.FRICTION: "road_friction",
    Channel.SPEED: "vehicle_speed",
}


@dataclass(slots=True, frozen=True)
class WheelSpeeds:
    """Wheel angular speeds, rad/s (positive rolling forward); ``nan`` for a wheel not measured."""

    t: float
    fl: float
    fr: float
    rl: float
    rr: float
    channel = Channel.WHEELS


@dataclass(slots=True, frozen=True)
class YawRate:
    """Yaw rate r, rad/s, positive counter-clockwise (REP-103)."""

    t: float
    r: float
    channel = Channel.YAW_RATE


@dataclass(slots=True, frozen=True)
class Steering:
    """Measured steering angle, rad, positive left. Road-wheel angle when the monitor's
    ``steering_ratio`` is 1, else steering-wheel angle (the monitor divides by the ratio).
    ``road_wheel`` True: the source states a road-wheel angle itself (Autoware's
    SteeringReport.steering_tire_angle), taken as it is whatever ``steering_ratio`` says."""

    t: float
    angle: float
    road_wheel: bool = False
    channel = Channel.STEERING


@dataclass(slots=True, frozen=True)
class Acceleration:
    """Body accelerations from an IMU, m/s²: a_x forward, a_y left (``nan`` when not given)."""

    t: float
    ax: float
    ay: float
    channel = Channel.ACCEL


@dataclass(slots=True, frozen=True)
class RoadFriction:
    """Grip coefficient φ of the road (dimensionless); overrides the parameter ``phi`` while fresh."""

    t: float
    phi: float
    channel = Channel.FRICTION


@dataclass(slots=True, frozen=True)
class VehicleSpeed:
    """A speed the car reports itself (e.g. a CAN speedometer signal), m/s; optional aid.

    ``var``: the variance of ``v`` the source gives with it, (m/s)² (a TwistWithCovariance's
    covariance[0]); ``nan`` (the default): not given, the parameter ``estimator.vehicle_speed_noise``
    applies."""

    t: float
    v: float
    var: float = math.nan
    channel = Channel.SPEED


Sample = WheelSpeeds | YawRate | Steering | Acceleration | RoadFriction | VehicleSpeed
