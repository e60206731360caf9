"""One status per cycle, the first that applies wins; stale inputs; drive-slip clamping (pure)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from skid_monitor.core.result import Level, Status
from skid_monitor.core.samples import CHANNEL_NAMES, Channel

RESET_HOLD = 0.5  # s, the filter_reset status is shown this long after a reset
SPIN_CLAMP = 0.99  # S_x is clamped to this for eq. (23)
BRAKE_DEADBAND = 0.01  # S_x below −this is reported as braking (always clamped to 0 for eq. 23)
REQUIRED = (Channel.WHEELS, Channel.YAW_RATE, Channel.STEERING)
UNDERSTEER_OVER = (Status.OK, Status.BRAKING)  # the statuses that understeer replaces
_NINF = -math.inf


def stale_inputs(t: float, last: Mapping[Channel, float], timeout: float, acceleration: bool) -> tuple[str, ...]:
    """Names of the required inputs silent for longer than ``timeout`` s at ``t`` (s), from the last
    accepted stamp per channel ``last``: wheel speeds (unless a vehicle speed is fresh: it stands in
    for them, see ``speed_only``), yaw rate, steering, and the acceleration once it has been received
    if ``acceleration`` (imu.use_acceleration)."""
    get = last.get
    if (t - get(Channel.WHEELS, _NINF) <= timeout and t - get(Channel.YAW_RATE, _NINF) <= timeout
            and t - get(Channel.STEERING, _NINF) <= timeout
            and not (acceleration and t - get(Channel.ACCEL, t) > timeout)):
        return ()  # the common case, without building the list
    names = [CHANNEL_NAMES[ch] for ch in REQUIRED if t - get(ch, _NINF) > timeout
             and not (ch is Channel.WHEELS and speed_only(t, last, timeout))]
    if acceleration and Channel.ACCEL in last and t - last[Channel.ACCEL] > timeout:
        names.append(CHANNEL_NAMES[Channel.ACCEL])
    return tuple(names)


def speed_only(t: float, last: Mapping[Channel, float], timeout: float) -> bool:
    """The wheel speeds are silent for longer than ``timeout`` s at ``t`` (s) and a vehicle speed is
    fresh: V comes from it alone and the drive slip S_x is unknown (taken as 0)."""
    get = last.get
    return t - get(Channel.WHEELS, _NINF) > timeout and t - get(Channel.SPEED, _NINF) <= timeout


def clamp_slip(s_x: float) -> tuple[float, str]:
    """(S_x for eq. (23), mode): S_x < 0 clamped to 0 (mode braking below −BRAKE_DEADBAND), above
    SPIN_CLAMP clamped to it (mode wheel_spin); mode "" otherwise."""
    if s_x < 0.0:
        return 0.0, (Status.BRAKING if s_x < -BRAKE_DEADBAND else "")
    if s_x > SPIN_CLAMP:
        return SPIN_CLAMP, Status.WHEEL_SPIN
    return s_x, ""


def stale_status(stale: tuple[str, ...]) -> tuple[str, Level, str]:
    """(status, level, message) of a cycle with stale inputs."""
    return Status.STALE, Level.STALE, "stale input: " + ", ".join(stale)


def cycle_status(stale: tuple[str, ...], since_reset: float, drive: str, singular: bool, moving: bool,
                 rotating: bool, mode: str, v: float, omega_z: float, s_x: float,
                 no_wheels: bool = False) -> tuple[str, Level, str]:
    """(status, level, message) of an evaluated cycle, the first that applies:
    stale > filter_reset (``since_reset`` ≤ RESET_HOLD s) > speed_only (``no_wheels``: see
    ``speed_only``) > outside_model (``drive`` not rear) > singular (D ≤ 0) > not_moving >
    not_rotating > wheel_spin / braking (``mode`` of clamp_slip) > ok.
    ``v`` m/s, ``omega_z`` rad/s and ``s_x`` go into the message."""
    if stale:
        return stale_status(stale)
    if since_reset <= RESET_HOLD:
        return Status.FILTER_RESET, Level.WARN, "estimator was reset (diverged or time jump)"
    if no_wheels:
        return Status.SPEED_ONLY, Level.WARN, "wheel speeds stale: V from vehicle_speed, S_x unknown (0)"
    if drive != "rear":
        return Status.OUTSIDE_MODEL, Level.WARN, f"drive = {drive}: eq. (23) assumes rear-wheel drive"
    if singular:
        return Status.SINGULAR, Level.WARN, "model singular: D <= 0"
    if not moving:
        return Status.NOT_MOVING, Level.OK, f"V = {v:.2f} m/s below v_min"
    if not rotating:
        return Status.NOT_ROTATING, Level.OK, f"|ω_z| = {abs(omega_z):.3f} rad/s below omega_min"
    if mode == Status.WHEEL_SPIN:
        return mode, Level.OK, f"S_x = {s_x:.2f} clamped to {SPIN_CLAMP:g}"
    if mode == Status.BRAKING:
        return mode, Level.OK, f"braking (S_x = {s_x:.3f}) clamped to 0"
    return Status.OK, Level.OK, ""


def understeer_status(front_slip: float, front_threshold: float, rear_angle: float) -> tuple[str, Level, str]:
    """(status, level, message) of a cycle in understeer (gate.understeer; it replaces ``ok`` and
    ``braking``): level OK, since the monitor works as designed and the car is not at skid risk;
    the slip angles (rad) go into the message in degrees."""
    return (Status.UNDERSTEER, Level.OK,
            f"understeer: front slip angle {math.degrees(front_slip):.1f}° beyond "
            f"{math.degrees(front_threshold):.1f}°, rear {math.degrees(rear_angle):.1f}°: not skid risk")


def standstill_status(stale: tuple[str, ...], v: float) -> tuple[str, Level, str]:
    """(status, level, message) when the estimated V ≤ 0 m/s: stale, else not_moving."""
    if stale:
        return stale_status(stale)
    return Status.NOT_MOVING, Level.OK, f"V = {v:.2f} m/s below v_min"


def never_arrived(monitor_counts: Mapping[str, Mapping[str, int]]) -> str:
    """'' when the monitor used at least one sample of every required input (wheel speeds, yaw rate,
    steering: ``REQUIRED``; a vehicle speed stands in for the wheel speeds), else
    one line naming each input that never arrived or arrived but was never used (with the reasons)."""
    never: list[str] = []
    unused: list[str] = []
    speed = CHANNEL_NAMES[Channel.SPEED]
    for ch in REQUIRED:
        name = CHANNEL_NAMES[ch]
        c = monitor_counts.get(name, {})
        if c.get("used") or (ch == Channel.WHEELS and monitor_counts.get(speed, {}).get("used")):
            continue
        if not c.get("received"):
            never.append(name + (f" (nor {speed})" if ch == Channel.WHEELS else ""))
        else:
            why = ", ".join(f"{k} {v}" for k, v in sorted(c.items()) if v and k not in ("received", "used"))
            unused.append(f"{name} ({c['received']} received{': ' + why if why else ''})")
    parts = []
    if never:
        parts.append("required input(s) never arrived: " + ", ".join(never))
    if unused:
        parts.append("required input(s) arrived but none was used: " + "; ".join(unused))
    return "; ".join(parts)
