"""The observation table: each measurement the filter uses, with its h(x), its row H = ∂h/∂x and R.

Every update is scalar: ``h(x, …)`` returns the predicted measurement and its row H over the
States, written by state name (``states.row``); the variance R is given in the measurement's unit
squared. ``OBSERVATIONS`` is what the filter applies: each entry names the sample kind it comes
from, its h and its R, and the filter's every update goes through it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from skid_monitor.core.estimator.config import EstimatorConfig
from skid_monitor.core.estimator.states import STATE_NAMES, Row, States, row
from skid_monitor.core.estimator.tyre import AxleForces

__all__ = ["ANCHOR_DT", "ANCHOR_GAP", "NOISE_DT", "OBSERVATIONS", "SAT_GAIN", "SAT_MAX", "STANDSTILL_VARIANCE",
           "STEADY_AY", "STEADY_DDOT", "STEADY_RDOT", "STEADY_SIGMA", "STEADY_TAU", "STEADY_TIME",
           "VEHICLE_SPEED_VARIANCE", "Observation", "ObservationKind", "ObservationModel", "ObservationNoise",
           "front_axle_speed", "gyro", "lateral_acceleration", "rear_axle_speed", "standstill",
           "steady_lateral_acceleration", "vehicle_speed"]

SAT_MAX = 0.7  # tyre slope below 30 % of the linear one: no a_y pseudo-measurement
SAT_GAIN = 4.0  # the pseudo-measurement's σ grows by this factor times the saturation
ANCHOR_DT = 0.05  # s, the a_y pseudo-measurement is applied at most this often …
NOISE_DT = 0.01  # s, … with its noise (tyre_model_noise) defined per this much time
ANCHOR_GAP = 0.2  # s, anchors further apart than this give no rate of the yaw rate (steady cornering restarts)
# steady cornering (v_y' = 0: the accelerometer reads (1 + k)·r·v_x), the observation that learns k:
STEADY_TAU = 0.2  # s, smoothing of the yaw rate's and the steering angle's rates
STEADY_RDOT = 0.05  # rad/s², |ṙ| below this …
STEADY_DDOT = 0.01  # rad/s, … and |δ'| below this …
STEADY_TIME = 0.3  # s, … for this long
STEADY_AY = 1.0  # m/s², |a_y| at least this (below it k is hardly observable)
STEADY_SIGMA = 0.5  # m/s² (1σ per ANCHOR_DT) of v_y' in steady cornering, accelerometer noise included
STANDSTILL_VARIANCE = 1e-6  # (m/s)², (rad/s)²: the car at rest neither moves sideways nor turns
VEHICLE_SPEED_VARIANCE = 0.3**2  # (m/s)², a speed the car reports itself (estimator.vehicle_speed_noise's default²)

_UNIT_ROWS = tuple(row(**{name: 1.0}) for name in STATE_NAMES)  # the state itself, by index
_GYRO_ROW = row(yaw_rate=1.0, gyro_bias=1.0)


class ObservationKind(Enum):
    """The samples ``Estimator.predict_and_observe`` takes, with the layout of z."""

    WHEELS = "wheels"  # z = (ω_fl, ω_fr, ω_rl, ω_rr), rad/s, nan = not measured
    YAW_RATE = "yaw_rate"  # z = (r,), rad/s (the gyro: r + b_g)
    STEERING = "steering"  # z = (δ,), road-wheel angle, rad (a held process input)
    ACCELERATION = "acceleration"  # z = (a_x, a_y), m/s² (process input and a_y pseudo-measurement)
    VEHICLE_SPEED = "vehicle_speed"  # z = (v,), m/s

    __hash__ = object.__hash__  # members are singletons: the C hash, not Enum's (per-sample dispatch)


class Observation(Enum):
    """The scalar measurements of the observation table."""

    FRONT_AXLE_SPEED = "front_axle_speed"
    REAR_AXLE_SPEED = "rear_axle_speed"
    GYRO = "gyro"
    LATERAL_ACCELERATION = "lateral_acceleration"
    STANDSTILL = "standstill"
    STEADY_CORNERING = "steady_cornering"
    VEHICLE_SPEED = "vehicle_speed"

    __hash__ = object.__hash__  # members are singletons: the C hash, not Enum's (per-update dispatch)


@dataclass(frozen=True, slots=True)
class ObservationNoise:
    """Measurement variances from the configuration (unit² of each measurement)."""

    wheel: float  # (m/s)² of one wheel's rim speed; the mean of an axle's two: half of it
    yaw: float  # (rad/s)², the gyro
    accel: float  # (m/s²)²
    tyre_model: float  # m/s², σ of the tyre model's a_y per NOISE_DT of anchoring
    speed: float = VEHICLE_SPEED_VARIANCE  # (m/s)², a vehicle speed that comes without its own variance

    @classmethod
    def from_config(cls, cfg: EstimatorConfig) -> ObservationNoise:
        """All-wheel drive: every wheel slips a little, so wheel speeds count 9× less."""
        return cls(wheel=cfg.wheel_noise**2 * (9.0 if cfg.drive == "all" else 1.0), yaw=cfg.yaw_noise**2,
                   accel=cfg.accel_noise**2, tyre_model=cfg.model_noise, speed=cfg.speed_noise**2)

    def axle(self, side: float) -> float:
        """R of an axle speed: one wheel (side ≠ 0) or the mean of both (side = 0)."""
        return self.wheel if side else 0.5 * self.wheel

    def steady(self, elapsed: float) -> float:
        """R of the steady-cornering a_y standing for ``elapsed`` s, (m/s²)² (before the (b·ṙ)² the caller adds)."""
        return STEADY_SIGMA * STEADY_SIGMA * (ANCHOR_DT / min(max(elapsed, NOISE_DT), ANCHOR_GAP))

    def lateral(self, saturation: float, elapsed: float) -> float:
        """R of the a_y pseudo-measurement standing for ``elapsed`` s of anchoring (m/s²)²."""
        sig = self.tyre_model * (1.0 + SAT_GAIN * saturation)
        return (self.accel + sig * sig) * (NOISE_DT / min(max(elapsed, NOISE_DT), 0.5))


def front_axle_speed(x: list[float], cos_d: float, sin_d: float, side: float, a: float) -> tuple[float, Row]:
    """m/s along the front wheels' heading at lateral offset ``side`` (m; 0: the axle's middle).

    ``(v_x + side·r)·cos δ + (v_y + a·r)·sin δ``.
    """
    vx, vy, r = x[States.V_X], x[States.V_Y], x[States.YAW_RATE]
    return (vx + side * r) * cos_d + (vy + a * r) * sin_d, row(v_x=cos_d, v_y=sin_d,
                                                                yaw_rate=side * cos_d + a * sin_d)


def rear_axle_speed(x: list[float], side: float) -> tuple[float, Row]:
    """m/s at the rear axle at lateral offset ``side`` (m): ``v_x + side·r``."""
    return x[States.V_X] + side * x[States.YAW_RATE], row(v_x=1.0, yaw_rate=side)


def gyro(x: list[float]) -> tuple[float, Row]:
    """rad/s: ``r + b_g``."""
    return x[States.YAW_RATE] + x[States.GYRO_BIAS], _GYRO_ROW


def standstill(x: list[float], state: int) -> tuple[float, Row]:
    """The state ``state`` (V_Y or YAW_RATE), observed as 0 while all wheels are at rest."""
    return x[state], _UNIT_ROWS[state]


def vehicle_speed(x: list[float]) -> tuple[float, Row]:
    """m/s: ``v_x``."""
    return x[States.V_X], _UNIT_ROWS[States.V_X]


def lateral_acceleration(x: list[float], forces: AxleForces, cos_d: float, mass: float, k: float,
                         d_mu: bool) -> tuple[float, Row]:
    """m/s² the accelerometer reads by the tyre model: ``(1 + k)·(F_yf·cos δ + F_yr)/m``.

    ``forces`` at x with partials; ``k``: the scale error as the filter clamps it; ``d_mu``: μ is
    estimated (its column is filled).
    """
    g = 1.0 + k
    d = forces.partials
    ay_mod = (forces.front * cos_d + forces.rear) / mass
    return g * ay_mod, row(v_x=g * (d[0] * cos_d + d[3]) / mass, v_y=g * (d[1] * cos_d + d[4]) / mass,
                           yaw_rate=g * (d[2] * cos_d + d[5]) / mass, accel_scale=ay_mod,
                           friction=g * (forces.d_mu[0] * cos_d + forces.d_mu[1]) / mass if d_mu else 0.0)


def steady_lateral_acceleration(x: list[float], k: float) -> tuple[float, Row]:
    """m/s² the accelerometer reads in steady cornering (v_y' = 0): ``(1 + k)·r·v_x``.

    ``k``: the scale error as the filter clamps it.
    """
    g = 1.0 + k
    vx, r = x[States.V_X], x[States.YAW_RATE]
    return g * r * vx, row(v_x=g * r, yaw_rate=g * vx, accel_scale=r * vx)


def _gyro_variance(noise: ObservationNoise) -> float:
    return noise.yaw


def _steady_variance(noise: ObservationNoise, elapsed: float, lever: float) -> float:
    """R of the steady-cornering a_y standing for ``elapsed`` s, plus lever² (lever = b·ṙ, m/s²)."""
    return noise.steady(elapsed) + lever * lever


def _steady_admits(z: float, hx: float, var: float) -> bool:
    """One-sided: a reading more than 1σ below (1 + k)·r·v_x in magnitude is v_y moving outwards (the
    rear sliding out; roll leakage only ever adds), not steady cornering: skipped."""
    y = z - hx
    return not (y if z > 0.0 else -y) < -math.sqrt(var)


def _standstill_variance(_noise: ObservationNoise) -> float:
    return STANDSTILL_VARIANCE


def _vehicle_speed_variance(noise: ObservationNoise, given: float | None = None) -> float:
    """The sample's own variance ((m/s)²) when it carries one, else the configuration's."""
    return noise.speed if given is None else given


@dataclass(frozen=True, slots=True)
class ObservationModel:
    """One row of the table: its name, the sample kind it comes from, h(x) with its H, R from the
    noise settings, and the unit of z."""

    name: Observation
    kind: ObservationKind  # the sample it is taken from
    h: Callable[..., tuple[float, Row]]  # (x, context…) -> (h(x), H)
    variance: Callable[..., float]  # (ObservationNoise, context…) -> R
    unit: str
    admits: Callable[[float, float, float], bool] | None = None  # (z, h(x), R) -> applied at all (before the gate)


_WHEELS, _YAW, _ACC = ObservationKind.WHEELS, ObservationKind.YAW_RATE, ObservationKind.ACCELERATION

OBSERVATIONS: dict[Observation, ObservationModel] = {m.name: m for m in (
    ObservationModel(Observation.FRONT_AXLE_SPEED, _WHEELS, front_axle_speed, ObservationNoise.axle, "m/s"),
    ObservationModel(Observation.REAR_AXLE_SPEED, _WHEELS, rear_axle_speed, ObservationNoise.axle, "m/s"),
    ObservationModel(Observation.STANDSTILL, _WHEELS, standstill, _standstill_variance, "m/s | rad/s"),
    ObservationModel(Observation.GYRO, _YAW, gyro, _gyro_variance, "rad/s"),
    ObservationModel(Observation.LATERAL_ACCELERATION, _ACC, lateral_acceleration, ObservationNoise.lateral, "m/s²"),
    ObservationModel(Observation.STEADY_CORNERING, _ACC, steady_lateral_acceleration, _steady_variance, "m/s²",
                     _steady_admits),
    ObservationModel(Observation.VEHICLE_SPEED, ObservationKind.VEHICLE_SPEED, vehicle_speed,
                     _vehicle_speed_variance, "m/s"),
)}
