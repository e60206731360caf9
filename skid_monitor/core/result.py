"""What one monitor cycle produces, shared by the node, the bag replay, CAN logs and the CSV."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum


class Level(IntEnum):
    """Diagnostic level; the values are those of diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class Status:
    """Short status codes (the CSV ``status`` column); one per cycle, the most important wins."""

    OK = "ok"  # model evaluated, inside its assumptions
    STALE = "stale"  # a required input has been silent for input_timeout: flag forced false
    NO_DATA = "no_data"  # nothing received yet
    NOT_MOVING = "not_moving"  # V < V_min: no risk
    NOT_ROTATING = "not_rotating"  # |ω_z| < ω_min: no risk
    BRAKING = "braking"  # S_x < 0, clamped to 0 (outside the traction model)
    WHEEL_SPIN = "wheel_spin"  # S_x clamped below 1
    UNDERSTEER = "understeer"  # the front axle slides, the rear grips: not skid risk (flag down)
    OUTSIDE_MODEL = "outside_model"  # drive is front/all: eq. (23) assumes rear drive
    SINGULAR = "singular"  # D <= 0 at the current state
    FILTER_RESET = "filter_reset"  # the estimator diverged or time jumped back, and was reset
    INVALID = "invalid"  # the state could not be evaluated (non-finite); flag false
    SPEED_ONLY = "speed_only"  # wheel speeds stale, V from the vehicle_speed input alone: S_x unknown (0)


@dataclass(slots=True)
class CycleResult:
    """One cycle of the monitor, SI units. ``delta1`` is oriented as in MODEL.md (skid sense)."""

    t: float  # s, the cycle's time on the input clock
    v_x: float  # m/s, V = V_X1
    omega_z: float  # rad/s, signed (REP-103)
    slip_ratio: float  # S_x of the drive axle as estimated (before clamping)
    front_slip_angle: float  # δ1, rad, oriented (MODEL.md)
    rear_slip_angle: float  # rad, oriented like δ1
    sideslip_angle: float  # β at the centre of mass, rad, REP-103 sign (atan(v_y / v_x))
    phi: float  # grip coefficient used this cycle
    epsilon_z: float  # eq. (23), rad/s²; the raw model value (nan when not evaluated)
    v_xstab: float  # m/s, +inf allowed (nan when not evaluated)
    raw_risk: bool  # the paper's V > V_Xstab, without gate or hysteresis
    skid_risk: bool  # the published flag: raw risk, gated, with hysteresis; false when stale/invalid
    status: str = Status.OK
    level: Level = Level.OK
    message: str = ""  # human-readable reason for the status
    stale: tuple[str, ...] = ()  # names of the inputs silent for longer than input_timeout
    valid: bool = True  # false when the outputs could not be computed; then skid_risk is false
    v_x_std: float = float("nan")
    slip_ratio_std: float = float("nan")
    front_slip_angle_std: float = float("nan")
    sideslip_angle_std: float = float("nan")
    extras: dict[str, float] = field(default_factory=dict)  # further key values for diagnostics
    reason: str = ""  # the rule that raised or holds the flag, or that keeps it down (MODEL.md, "The gate")
    phi_std: float = float("nan")  # σ of ``phi`` (0: told by road_friction and taken as exact; nan: unknown)
    phi_source: str = "prior"  # where ``phi`` comes from: PhiSource.TOLD, LEARNED or PRIOR


class PhiSource:
    """Where the φ in use comes from (the ``phi_source`` output)."""

    TOLD = "told"  # the road_friction input, fresh
    LEARNED = "learned"  # estimated from the drive
    PRIOR = "prior"  # the parameter phi, nothing learned
