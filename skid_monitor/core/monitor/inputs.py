"""Samples into the estimator: plausibility limits, units, and what the monitor keeps of them."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from skid_monitor.core.estimator import ACCEPTED, REJECT_NONFINITE, Estimator, ObservationKind
from skid_monitor.core.monitor.config import MAX_SPEED, MonitorConfig
from skid_monitor.core.samples import Acceleration, RoadFriction, Steering, VehicleSpeed, WheelSpeeds, YawRate

# Plausibility limits: a sample beyond them is rejected as 'implausible' (sensor fault, bad scaling)
MAX_YAW_RATE = 10.0  # rad/s
MAX_STEER = 1.2  # rad, road-wheel angle
MAX_ACCEL = 100.0  # m/s²
MAX_PHI = 2.0  # grip coefficient (the parameter's own range)
REJECT_IMPLAUSIBLE = "implausible"
STANDBY = "standby"  # a vehicle speed beside fresh undriven wheels (vehicle_speed.use: fallback): kept, not used
_isfinite = math.isfinite
_NAN = math.nan
_WHEELS, _YAW_RATE, _STEERING = ObservationKind.WHEELS, ObservationKind.YAW_RATE, ObservationKind.STEERING
_ACCELERATION, _VEHICLE_SPEED = ObservationKind.ACCELERATION, ObservationKind.VEHICLE_SPEED

Handler = Callable[[Any], str]


class Inputs:
    """One handler per sample type: checks the sample, hands it to the estimator, returns '' when it
    was used, else the rejection reason. Keeps the rear wheels' mean speed and the road friction."""

    def __init__(self, est: Estimator, cfg: MonitorConfig) -> None:
        self.est = est
        self.cfg = cfg
        self.clear()

    def clear(self) -> None:
        """Forget the kept values."""
        self.w_rear = _NAN  # rad/s, mean angular speed of the rear wheels last used
        self.w_rear_prev = _NAN  # rad/s, the one before (the gate's drive slip needs two in a row)
        self.friction = _NAN  # road_friction's φ, newest stamp
        self.t_friction = -math.inf  # s, its stamp

    def handlers(self) -> dict[type, Handler]:
        """The handler of each sample type."""
        return {WheelSpeeds: self.wheels, YawRate: self.yaw_rate, Steering: self.steering,
                Acceleration: self.acceleration, RoadFriction: self.road_friction, VehicleSpeed: self.vehicle_speed}

    def wheels(self, s: WheelSpeeds) -> str:
        fl, fr, rl, rr = s.fl, s.fr, s.rl, s.rr
        frl, frr = _isfinite(rl), _isfinite(rr)
        if not (_isfinite(fl) or _isfinite(fr) or frl or frr):
            return REJECT_NONFINITE
        w_max = self.cfg.max_wheel_speed
        if abs(fl) > w_max or abs(fr) > w_max or abs(rl) > w_max or abs(rr) > w_max:  # nan compares False
            return REJECT_IMPLAUSIBLE
        why = self.est.predict_and_observe(s.t, _WHEELS, (fl, fr, rl, rr))
        if not why and (frl or frr):
            self.w_rear_prev = self.w_rear
            self.w_rear = 0.5 * (rl + rr) if frl and frr else (rl if frl else rr)
        return why

    def yaw_rate(self, s: YawRate) -> str:
        if not _isfinite(s.r):
            return REJECT_NONFINITE
        return self.est.predict_and_observe(s.t, _YAW_RATE, (s.r,)) if abs(s.r) <= MAX_YAW_RATE else REJECT_IMPLAUSIBLE

    def steering(self, s: Steering) -> str:
        if not _isfinite(s.angle):
            return REJECT_NONFINITE
        delta = s.angle if s.road_wheel else s.angle / self.cfg.steering_ratio
        return self.est.predict_and_observe(s.t, _STEERING, (delta,)) if abs(delta) <= MAX_STEER else REJECT_IMPLAUSIBLE

    def acceleration(self, s: Acceleration) -> str:
        if not (_isfinite(s.ax) or _isfinite(s.ay)):
            return REJECT_NONFINITE
        if abs(s.ax) > MAX_ACCEL or abs(s.ay) > MAX_ACCEL:
            return REJECT_IMPLAUSIBLE
        return self.est.predict_and_observe(s.t, _ACCELERATION, (s.ax, s.ay))

    def road_friction(self, s: RoadFriction) -> str:
        if not _isfinite(s.phi):
            return REJECT_NONFINITE
        if not 0.0 < s.phi <= MAX_PHI:
            return REJECT_IMPLAUSIBLE
        if s.t >= self.t_friction:
            self.friction, self.t_friction = s.phi, s.t
        return ACCEPTED

    def vehicle_speed(self, s: VehicleSpeed) -> str:
        if not _isfinite(s.v):
            return REJECT_NONFINITE
        var = s.var  # (m/s)²: the source's own (finite, > 0) is this sample's; nan: not given, the parameter's
        given = var == var
        if abs(s.v) > MAX_SPEED or (given and not 0.0 < var < math.inf):
            return REJECT_IMPLAUSIBLE
        if not self.cfg.vehicle_speed_always and s.t - self.est.undriven_time <= self.cfg.input_timeout:
            return STANDBY  # the undriven wheels give v_x; this speed stands by for when they fall silent
        return self.est.predict_and_observe(s.t, _VEHICLE_SPEED, (s.v, var) if given else (s.v,))
