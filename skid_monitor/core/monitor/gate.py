"""The rear-sliding gate: eq. (23) assumes the rear axle slides at the friction limit (eq. 21), so with
``monitor.gate = rear_sliding`` the raw risk raises the flag only while the gate says the rear axle
slides. The gate is one object (``Gate``) and one ordered table of named rules (``RULES``), each a
small function of the cycle's ``GateView`` with the physics it stands for; the result is a
``GateDecision`` (sliding, holding, reason). docs/MODEL.md, "The gate", describes the table.

Order: the *raise* rules in turn — the first that holds says the rear axle slides; then, if one
did, the *vetoes* in turn — the first that holds clears the rise (understeer in the making); then
the *hold* rules — what keeps a raised flag up: any raise rule (a veto stops a rise, never a hold)
or the rear at GATE_KEEP of its thresholds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from skid_monitor.core.estimator import Estimator
from skid_monitor.core.estimator.tyre import peak_slip_angle
from skid_monitor.core.kinematics import brake_slip, front_tyre_slip
from skid_monitor.core.monitor.config import MonitorConfig
from skid_monitor.core.monitor.rates import RateFilter, look_ahead

__all__ = [
    "CIRCLE_MAX", "FRONT_PEAK", "FRONT_PLOW", "GATE_KEEP", "LOOK_ONSET", "RATE_TAU", "ROTATE_OUT",
    "RULES", "SIDESLIP_GROWTH", "SLIP_PERSIST", "STEER_TAU", "STEER_WINDING", "Gate", "GateDecision",
    "GateView", "Rule", "circle_slip", "decide", "front_at_peak", "front_sliding_threshold",
    "front_tyre_slip", "rear_slip", "rotating_out", "sliding_threshold", "understeer",
]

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

_INF = math.inf


class GateDecision(NamedTuple):
    """What the gate says this cycle."""

    sliding: bool  # a raise rule holds and no veto cleared it: the raw risk may raise the flag
    holding: bool  # a raised flag holds (a raise rule, vetoed or not, or a hold rule)
    reason: str  # the rule that raised (sliding), else the one that holds (holding); '' none
    veto: str = ""  # the veto that cleared a rise ('' none)


@dataclass(slots=True)
class GateView:
    """What the rules read, one cycle (SI units). ``Gate.decide`` fills it; tests build their own."""

    angle: float = 0.0  # rad, the rear slip angle δ2 where > 0 (outwards), 0 inwards or below model_speed
    rate: float = 0.0  # rad/s, its low-passed rate (0 without gate_lead_time)
    threshold: float = 0.0  # rad, the rear sliding threshold (sliding_threshold)
    slip: float = 0.0  # -, the rear slip (rear_slip), weighed by the friction circle (circle_slip)
    slip_rate: float = 0.0  # 1/s, its low-passed rate (0 without gate_lead_time)
    slip_held: float = -_INF  # s, how long the slip has been past GATE_KEEP of its ratio (-inf: not)
    ratio: float = 0.0  # -, monitor.gate_slip_ratio
    lead: float = 0.0  # s, monitor.gate_lead_time
    kinematic: bool = False  # v_x below estimator.model_speed: the slip angles are the geometry's
    can_forecast: bool = False  # monitor.gate_forecast with a fresh accelerometer
    forecast: Callable[[], float] = float  # () → the largest rear slip angle ahead (rad), asked lazily
    plowing: bool = False  # the front axle slides while the rear grips (understeer)
    yaw_excess: float = 0.0  # m/s², |ω_z|·v_x − |a_y| (> 0: the body's sideslip grows)
    front_slip: float = 0.0  # rad, |α_f|
    front_threshold: float = _INF  # rad, where the front axle plows (front_sliding_threshold)
    steer_rate: float = 0.0  # rad/s, the low-passed rate of |δ|


class Rule(NamedTuple):
    """One named rule of the gate: ``kind`` raise | veto | hold, ``test`` of the cycle's view."""

    name: str
    kind: str
    test: Callable[[GateView], bool]


# ---- the rules: each one line of physics (its docstring; MODEL.md, "The gate", lists them in order)
def _slip_angle(v: GateView) -> bool:
    """The rear axle is past the top of its tyre curve: more slip angle buys no more side force."""
    return v.angle > v.threshold


def _slip_angle_ahead(v: GateView) -> bool:
    """A rising slip angle, past LOOK_ONSET of its threshold, crosses it within gate_lead_time."""
    return v.angle > LOOK_ONSET * v.threshold and look_ahead(v.angle, v.rate, v.lead) > v.threshold


def _rear_slip(v: GateView) -> bool:
    """The rear wheels spin or lock (drive or brake slip beyond gate_slip_ratio, within the friction
    circle): their force is at its limit, and their side grip goes with it."""
    return v.slip > v.ratio


def _rear_slip_ahead(v: GateView) -> bool:
    """A rear slip past GATE_KEEP of its ratio for SLIP_PERSIST (no bump's spike), above model_speed,
    rising across the ratio within gate_lead_time: an axle spinning up or locking."""
    return (v.slip > GATE_KEEP * v.ratio and not v.kinematic and v.slip_held >= SLIP_PERSIST
            and look_ahead(v.slip, v.slip_rate, v.lead) > v.ratio)


def _forecast(v: GateView) -> bool:
    """The filter's tyre model, run gate_lead_time ahead from the present state with the load
    transfer and the car's present lateral acceleration, takes the rear slip angle past its threshold."""
    return v.can_forecast and not v.kinematic and v.angle > 0.0 and v.forecast() > v.threshold


def _understeer(v: GateView) -> bool:
    """The front axle plows while the rear grips: the yaw moment is capped, the rear's rise is the
    approach to the bend's steady state — unless the car rotates out all the same (rotating_out)."""
    return v.plowing and not rotating_out(v.yaw_excess)


def _front_at_peak(v: GateView) -> bool:
    """Only a look-ahead said sliding while the front is at the top of its curve in a turn-in and the
    car does not rotate out (front_at_peak): understeer in the making."""
    return (not v.kinematic and v.angle <= v.threshold and v.slip <= v.ratio
            and front_at_peak(v.front_slip, v.front_threshold, v.yaw_excess, v.steer_rate))


def _keep_slip_angle(v: GateView) -> bool:
    """The rear slip angle still past GATE_KEEP of its threshold: the slide has not ended."""
    return v.angle > GATE_KEEP * v.threshold


def _keep_rear_slip(v: GateView) -> bool:
    """The rear slip still past GATE_KEEP of its ratio: the wheels have not caught up."""
    return v.slip > GATE_KEEP * v.ratio


RULES: tuple[Rule, ...] = (
    Rule("slip_angle", "raise", _slip_angle),
    Rule("slip_angle_ahead", "raise", _slip_angle_ahead),
    Rule("rear_slip", "raise", _rear_slip),
    Rule("rear_slip_ahead", "raise", _rear_slip_ahead),
    Rule("forecast", "raise", _forecast),
    Rule("understeer", "veto", _understeer),
    Rule("front_at_peak", "veto", _front_at_peak),
    Rule("keep_slip_angle", "hold", _keep_slip_angle),
    Rule("keep_rear_slip", "hold", _keep_rear_slip),
)
_RAISE = tuple((r.name, r.test) for r in RULES if r.kind == "raise")
_VETO = tuple((r.name, r.test) for r in RULES if r.kind == "veto")
_HOLD = tuple((r.name, r.test) for r in RULES if r.kind == "hold")
# every decision the table can reach, made once
_SLIDING = {name: GateDecision(True, True, name) for name, _ in _RAISE}
_VETOED = {(name, veto): GateDecision(False, True, name, veto) for name, _ in _RAISE for veto, _ in _VETO}
_HELD = {name: GateDecision(False, True, name) for name, _ in _HOLD}
_QUIET = GateDecision(False, False, "")


def decide(v: GateView) -> GateDecision:
    """The gate's decision on ``v``: the table's rules in order (module docstring)."""
    for name, test in _RAISE:
        if test(v):
            for veto, vetoes in _VETO:
                if vetoes(v):
                    return _VETOED[name, veto]
            return _SLIDING[name]
    for name, test in _HOLD:
        if test(v):
            return _HELD[name]
    return _QUIET


class Gate:
    """The rear-sliding gate of one vehicle: the rates it looks ahead along, and its view per cycle.

    Per cycle: ``rear_angle`` (the slip angle the gate and the friction in use look at), then
    ``decide`` (with the φ in use). ``view`` is the last cycle's (the status reads its understeer).
    """

    __slots__ = ("_ahead", "_angle_rate", "_est", "_slip_rate", "_steer_rate", "_t_slip_up", "cfg", "peak_per_mu",
                 "view")

    def __init__(self, cfg: MonitorConfig, est: Estimator) -> None:
        self.cfg = cfg
        self._est = est
        self.peak_per_mu: float | None = None  # rad, the learned peak slip angle per μ (None: the tyre model's)
        self._angle_rate = RateFilter(RATE_TAU)  # |rear slip angle|
        self._slip_rate = RateFilter(RATE_TAU)  # the gate's rear slip
        self._steer_rate = RateFilter(STEER_TAU)  # |road-wheel angle|
        self._t_slip_up = _INF  # s, since when the gate's rear slip is past GATE_KEEP of its ratio
        self._ahead: tuple[float, float, float, float, float, float] = (0.0,) * 6  # the forecast's arguments
        self.view = GateView(forecast=self._forecast)

    def _forecast(self) -> float:
        """The largest rear slip angle (rad) the estimator's tyre model reaches within gate_lead_time."""
        return self._est.forecast_rear_angle(*self._ahead)

    def rear_angle(self, t: float, delta2: float, kinematic: bool) -> tuple[float, float]:
        """(angle, rate) at ``t`` (s): δ2 (rad) outwards only and none while ``kinematic``, and its
        low-passed rate (rad/s; 0 without gate_lead_time)."""
        angle = 0.0 if kinematic or delta2 < 0.0 else delta2
        rate = self._angle_rate.update(t, angle) if self.cfg.gate_lead_time > 0.0 else 0.0
        v = self.view
        v.angle, v.rate, v.kinematic = angle, rate, kinematic
        return angle, rate

    def decide(self, t: float, phi: float, slip: float, acc: tuple[float, float] | None,
               vx: float, vy: float, r: float) -> GateDecision:
        """The decision at ``t`` (s) after ``rear_angle``: grip ``phi``, the rear slip ``slip``
        (rear_slip), the accelerometer ``acc`` (a_x, a_y in m/s², None: not fresh) and the state
        ``vx``, ``vy``, ``r`` (m/s, m/s, rad/s)."""
        cfg, v = self.cfg, self.view
        g, ratio, lead = cfg.vehicle.gravity, cfg.gate_slip_ratio, cfg.gate_lead_time
        if acc is None:
            side, mu_front = phi * g, math.nan  # |a_y| unknown: the grip's
        else:  # within the rear tyre's friction circle a slip counts the more, the more side force
            slip = circle_slip(slip, acc[1], phi, g)
            side = abs(acc[1])
            mu_front = side / g  # the friction the front axle uses
            if cfg.gate_forecast:  # asked only where no rule before it raised
                self._ahead = (lead, phi, acc[0], acc[1], cfg.vehicle.cg_height, slip)
        threshold = sliding_threshold(phi, cfg, self.peak_per_mu)
        if lead > 0.0:
            v.slip_rate = self._slip_rate.update(t, slip)
            if not slip > GATE_KEEP * ratio:
                self._t_slip_up = _INF
            elif self._t_slip_up == _INF:
                self._t_slip_up = t
            v.slip_held = t - self._t_slip_up
        steering = self._est.steering_angle
        front_slip = front_tyre_slip(vx, vy, r, steering, cfg.vehicle.a)
        front_threshold = front_sliding_threshold(phi, mu_front, cfg)
        v.threshold, v.slip, v.ratio, v.lead = threshold, slip, ratio, lead
        v.can_forecast = cfg.gate_forecast and acc is not None
        v.front_slip, v.front_threshold = front_slip, front_threshold
        v.plowing = not v.kinematic and understeer(front_slip, front_threshold, v.angle, slip, threshold, cfg)
        v.steer_rate = self._steer_rate.update(t, abs(steering))
        v.yaw_excess = abs(r) * vx - side  # m/s², β' > 0 above 0
        return decide(v)


def sliding_threshold(phi: float, cfg: MonitorConfig, per_mu: float | None = None) -> float:
    """Rear slip angle (rad) above which the axle slides at grip ``phi``:
    max(gate_slip_angle, gate_peak_share · α_peak(phi)), at most gate_slip_angle_max, α_peak the tyre
    curve's peak slip angle (∝ φ: ``per_mu`` is gate_peak_share · α_peak(1), the one learned from the
    drive (grip.PeakSlip); None: the tyre model's, ``cfg.peak_slip_per_mu``)."""
    angle = (cfg.peak_slip_per_mu if per_mu is None else per_mu) * phi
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
    brake = brake_slip(v_x, v_circ)
    prev = brake_slip(v_x, v_circ_prev)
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
