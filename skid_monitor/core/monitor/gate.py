"""The rear-sliding gate (pure functions): eq. (23) assumes the rear axle slides at the friction
limit (eq. 21), so with ``monitor.gate = rear_sliding`` the raw risk counts only while it does;
a sliding front axle with a gripping rear one is understeer, never skid risk (``understeer``)."""

from __future__ import annotations

import math

from skid_monitor.core.estimator.tyre import peak_slip_angle
from skid_monitor.core.monitor.config import MonitorConfig

RATE_TAU = 0.05  # s, low-pass time constant of the rates the gate looks ahead along
GATE_KEEP = 0.5  # once up, the flag holds while the gate holds at this share of its thresholds
FRONT_PLOW = 1.5  # the front axle plows beyond this multiple of its tyre curve's peak slip angle
FRONT_PEAK = 0.9  # the front axle is at the top of its curve beyond this multiple of the peak slip angle
SIDESLIP_GROWTH = 1.0  # m/s², |ω_z|·v_x − |a_y| above this: the body's sideslip grows (the car rotates out)
SLIP_PERSIST = 0.03  # s, the rear slip holds above GATE_KEEP of its ratio this long before it is looked ahead
LOOK_ONSET = 0.3  # the slip angle is looked ahead once it is past this share of the sliding threshold
ROTATE_OUT = 2.0  # m/s², |ω_z|·v_x − |a_y| above this: the car rotates out, a plowing front no longer caps the yaw
CIRCLE_MAX = 0.9  # the side demand weighs the rear slip up to this share of the grip (circle_slip)
STEER_TAU = 0.2  # s, low-pass time constant of the rate of the road-wheel angle's magnitude
STEER_WINDING = 0.02  # rad/s, the driver still winds the steering on above this rate of |δ| (≈ 1.1°/s)


def slip_angle_rate(rate: float, angle0: float, t0: float | None, t: float, angle: float,
                    tau: float = RATE_TAU) -> float:
    """The low-passed rate (unit/s, over ``tau`` s) of a gate quantity — the |rear slip angle| (rad),
    the rear slip (-), |δ| (rad) — after seeing ``angle`` at ``t`` (s), from ``rate`` when it was
    ``angle0`` at ``t0`` (None: never seen)."""
    if t0 is not None and t > t0:
        dt = t - t0
        k = dt / (dt + tau)
        return rate + k * ((angle - angle0) / dt - rate)
    return rate


def sliding_threshold(phi: float, cfg: MonitorConfig) -> float:
    """Rear slip angle (rad) above which the axle slides at grip ``phi``:
    max(gate_slip_angle, gate_peak_share · α_peak(phi)), at most gate_slip_angle_max, α_peak the tyre
    curve's peak slip angle (∝ φ: ``cfg.peak_slip_per_mu`` is gate_peak_share · α_peak(1))."""
    angle = cfg.peak_slip_per_mu * phi
    if angle < cfg.gate_slip_angle:
        angle = cfg.gate_slip_angle
    return angle if angle < cfg.gate_slip_angle_max else cfg.gate_slip_angle_max


def rear_slip(s_x: float, s_x_prev: float, v_x: float, v_circ: float, v_circ_prev: float) -> float:
    """The rear axle's slip as the gate sees it (-): the larger of its drive slip and its brake slip,
    each the smaller of the last two wheel samples' (a wheel-speed spike from a bump lasts one sample;
    an axle spinning up or locking cannot drop back within one).

    ``s_x``, ``s_x_prev``: drive slip 1 − v_x/v_circ of this and the previous sample (nan: none);
    the brake slip is 1 − v_circ/v_x from the rim speeds ``v_circ``, ``v_circ_prev`` (m/s, nan: none)
    and ``v_x`` (m/s, > 0). A braked rear axle (lift-off engine braking, a handbrake) slides as a
    spinning one does: its force is at the friction limit and its lateral grip goes with it.
    """
    drive = s_x if not s_x_prev < s_x else s_x_prev  # nan keeps s_x
    brake = 1.0 - v_circ / v_x
    prev = 1.0 - v_circ_prev / v_x
    if prev < brake:
        brake = prev
    return brake if brake > drive else drive


def circle_slip(slip: float, a_y: float, phi: float, gravity: float) -> float:
    """The rear slip (-) as the gate weighs it: ``slip`` over √(1 − u²), u = |``a_y``|/(``phi``·g) the
    car's side demand (m/s², -, m/s²), at most CIRCLE_MAX; a slip ≤ 0 as it is.

    A tyre's force stays within its friction circle: a drive or brake slip that takes the share
    s/s_max of the longitudinal grip leaves √(1 − (s/s_max)²) of the side grip. A rear axle that
    already carries the side force u·φ·F_z therefore runs out of grip at s/s_max = √(1 − u²): in a
    bend at 0.9 of the grip at 0.44 of the slip it takes on a straight (where u = 0 leaves it as is).
    """
    if not slip > 0.0 or not phi > 0.0:
        return slip
    u = abs(a_y) / (phi * gravity)
    if u > CIRCLE_MAX:
        u = CIRCLE_MAX
    return slip / math.sqrt(1.0 - u * u)


def rear_sliding(angle: float, rate: float, s_x: float, threshold: float, cfg: MonitorConfig,
                 slip_rate: float = 0.0) -> tuple[bool, bool]:
    """(sliding, still sliding) of the rear axle.

    Sliding: the slip angle above ``threshold`` (sliding_threshold), or, once it is past LOOK_ONSET
    of it, looked ahead by ``gate_lead_time`` s along its rate, ``angle`` + lead·max(``rate``, 0)
    (rad, rad/s), above it; or the rear slip ``s_x`` (rear_slip, weighed by circle_slip) above
    ``gate_slip_ratio``, or, past GATE_KEEP of it, looked ahead along ``slip_rate`` (1/s; the caller
    hands 0 where the slip is not to be looked ahead). (A slip angle near zero that jumps by the
    estimate's noise is no slide running away: the look-ahead waits until the axle is LOOK_ONSET of
    the way up to its threshold.) Still sliding (what holds a raised flag): sliding, or the present
    ``angle`` or ``s_x`` above GATE_KEEP of those thresholds (a flag the look-ahead raised below
    GATE_KEEP holds while the look-ahead does).
    """
    ratio = cfg.gate_slip_ratio
    lead = cfg.gate_lead_time
    keep = angle > GATE_KEEP * threshold
    keep_slip = s_x > GATE_KEEP * ratio
    onset = angle > LOOK_ONSET * threshold
    sliding = (angle > threshold or (onset and angle + lead * max(rate, 0.0) > threshold) or s_x > ratio
               or (keep_slip and s_x + lead * max(slip_rate, 0.0) > ratio))
    return sliding, sliding or keep or keep_slip


def front_at_peak(front_slip: float, front_threshold: float, yaw_excess: float, steer_rate: float) -> bool:
    """The front axle at the top of its tyre curve in a turn-in, the car not rotating out: |α_f|
    ``front_slip`` beyond FRONT_PEAK/FRONT_PLOW of ``front_threshold`` (front_sliding_threshold; rad),
    ``yaw_excess`` = |ω_z|·v_x − |a_y| (m/s²; the body's sideslip grows where it is positive,
    β' = a_y/v_x − ω_z) below SIDESLIP_GROWTH, and the driver still winding the steering on: the
    low-passed rate of |δ| ``steer_rate`` (rad/s, over STEER_TAU) above STEER_WINDING. Then the rear
    slip angle's rise is the approach to the bend's steady state with a saturated front — the yaw
    moment is capped — so the gate does not look ahead (understeer in the making). Once the car
    rotates faster than its lateral acceleration carries it round, or the steering has stopped and
    the rear still rises, the rise is a rear axle letting go and the look-ahead is back."""
    return (front_slip > FRONT_PEAK / FRONT_PLOW * front_threshold and yaw_excess < SIDESLIP_GROWTH
            and steer_rate > STEER_WINDING)


def front_tyre_slip(vx: float, vy: float, r: float, delta: float, a: float) -> float:
    """|α_f| (rad): the angle between the front wheels' heading, road-wheel angle ``delta`` (rad), and
    the front axle's velocity (v_x, v_y + a·r) (m/s, rad/s, m; v_x > 0)."""
    return abs(delta - math.atan((vy + a * r) / vx))


def front_sliding_threshold(phi: float, mu_front: float, cfg: MonitorConfig) -> float:
    """Front slip angle (rad) beyond which the front axle plows: FRONT_PLOW times the tyre curve's peak
    slip angle α_peak(min(``phi``, ``mu_front``)), at least ``gate_slip_angle``. (Between one and
    FRONT_PLOW times the peak the axle is at the flat top of its curve, at the limit with the rear in
    a neutral car; beyond it the front's force no longer follows the steering.)

    ``mu_front`` is the friction the front axle uses, |a_y|/g (nan: unknown, then φ alone). A tyre
    that delivers μ_used at a slip angle beyond α_peak(μ_used) is at or past the top of its curve on
    any road (in its linear range it needs only about a third of that angle for μ_used), so a φ
    told too high does not hide a plowing front axle.
    """
    mu = phi if not mu_front < phi else mu_front  # nan keeps φ
    est = cfg.estimator
    return max(cfg.gate_slip_angle, FRONT_PLOW * peak_slip_angle(mu, est.shape, est.c_norm))


def rotating_out(yaw_excess: float) -> bool:
    """The car rotates out of the bend: ``yaw_excess`` = |ω_z|·v_x − |a_y| (m/s²) above ROTATE_OUT.

    With the front axle plowing the yaw moment is capped and the car turns less than its lateral
    acceleration carries it round (yaw excess ≤ 0). A body whose sideslip grows at more than
    ROTATE_OUT/v_x rad/s is no understeer: the rear axle lets go as well (a sine with dwell steered
    far beyond the front's peak), and the gate looks ahead along the rear again."""
    return yaw_excess > ROTATE_OUT


def understeer(front_slip: float, front_threshold: float, rear_angle: float, s_x: float, rear_threshold: float,
               cfg: MonitorConfig) -> bool:
    """The front axle slides while the rear one grips: |α_f| ``front_slip`` beyond ``front_threshold``
    (front_sliding_threshold), and neither the present |rear slip angle| ``rear_angle`` beyond
    ``rear_threshold`` (sliding_threshold) nor the drive slip ``s_x`` beyond ``gate_slip_ratio``
    (rad, rad, rad, -, rad). While it holds the gate does not look ahead: a front axle past its peak
    limits the yaw moment, so the rear slip angle's rise is the approach to its steady state in the
    bend, not a slide running away; only the rear axle itself sliding can raise the flag."""
    return front_slip > front_threshold and rear_angle <= rear_threshold and s_x <= cfg.gate_slip_ratio
