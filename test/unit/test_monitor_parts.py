"""The monitor's parts one by one: MonitorConfig and the pure gate, flag, friction and status functions."""

from __future__ import annotations

import dataclasses
import math

import pytest

from skid_monitor.core.estimator import EstimatorConfig
from skid_monitor.core.estimator.tyre import peak_slip_angle
from skid_monitor.core.model import VehicleParams
from skid_monitor.core.monitor import Monitor, MonitorConfig, run_offline
from skid_monitor.core.monitor.friction import MU_USED_MIN, friction_used, phi_from_sliding
from skid_monitor.core.monitor.gate import (
    CIRCLE_MAX,
    FRONT_PEAK,
    FRONT_PLOW,
    GATE_KEEP,
    LOOK_ONSET,
    RATE_TAU,
    ROTATE_OUT,
    SIDESLIP_GROWTH,
    STEER_TAU,
    STEER_WINDING,
    GateView,
    circle_slip,
    decide,
    front_at_peak,
    rear_slip,
    rotating_out,
    sliding_threshold,
)
from skid_monitor.core.monitor.hysteresis import FLAG_DOWN, FlagState, lowered, update_flag
from skid_monitor.core.monitor.rates import RateFilter
from skid_monitor.core.monitor.status import (
    BRAKE_DEADBAND,
    RESET_HOLD,
    SPIN_CLAMP,
    clamp_slip,
    cycle_status,
    stale_inputs,
    standstill_status,
)
from skid_monitor.core.params import defaults, validate
from skid_monitor.core.result import Level, PhiSource, Status
from skid_monitor.core.samples import Channel
from skid_monitor.errors import ParameterError


def cfg_of(**params) -> MonitorConfig:
    return MonitorConfig.from_params({k.replace("__", "."): v for k, v in params.items()})


DEFAULT = cfg_of()


def rear_sliding(angle, rate, s_x, threshold, cfg, slip_rate=0.0):
    """(sliding, holding) of the gate's raise and hold rules on the rear axle alone (no front, no forecast)."""
    d = decide(GateView(angle=angle, rate=rate, threshold=threshold, slip=s_x, slip_rate=slip_rate,
                        slip_held=math.inf, ratio=cfg.gate_slip_ratio, lead=cfg.gate_lead_time))
    return d.sliding, d.holding


def slip_angle_rate(rate, angle0, t0, t, angle, tau=RATE_TAU):
    """The gate's rate filter after one more sight, from its state (rate, angle0 at t0; None: never seen)."""
    f = RateFilter(tau)
    if t0 is not None:
        f.update(t0, angle0)
    f.rate = rate
    return f.update(t, angle)


# ---------------------------------------------------------------- MonitorConfig


def test_config_reads_the_table_once_and_derives():
    p = defaults()
    c = MonitorConfig.from_params(p)
    assert c.phi == p["phi"] and c.drive == "rear" and c.rate_hz == p["rate_hz"]
    assert c.input_timeout == p["input_timeout"] and c.friction_timeout == p["friction_timeout"]
    assert (c.v_min, c.omega_min, c.v_lo, c.v_hi) == (p["model.v_min"], p["model.omega_min"], p["model.v_lo"],
                                                      p["model.v_hi"])
    assert c.gate_slip_angle == p["monitor.gate_slip_angle"] and c.hysteresis == p["monitor.hysteresis"]
    assert c.vehicle == VehicleParams.from_params(p)  # the vehicle's keys parsed by their owner
    assert c.estimator == EstimatorConfig.from_params(p)  # and the estimator's by theirs
    assert c.rear_drive and c.gated
    assert c.max_wheel_speed == pytest.approx(150.0 / p["vehicle.wheel_radius"])
    assert c.peak_slip_per_mu == pytest.approx(
        p["monitor.gate_peak_share"] * peak_slip_angle(1.0, p["estimator.tyre_shape"],
                                                       p["estimator.cornering_stiffness"]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.phi = 0.3  # type: ignore[misc]


def test_config_validates_and_fills_defaults():
    c = MonitorConfig.from_params({"drive": "front", "monitor.gate": "none"})
    assert not c.rear_drive and not c.gated and c.phi == defaults()["phi"]
    with pytest.raises(ParameterError, match="phi"):
        MonitorConfig.from_params({"phi": -1.0})


def test_monitor_rebuilds_its_config_on_set_params_and_keeps_it_on_a_refusal():
    m = Monitor({"phi": 0.5})
    assert isinstance(m.cfg, MonitorConfig) and m.cfg.phi == 0.5
    m.set_params({"monitor.hysteresis": 1.5})
    assert m.cfg.phi == 0.5 and m.cfg.hysteresis == 1.5
    before = m.cfg
    with pytest.raises(ParameterError):
        m.set_params({"phi": 5.0})
    assert m.cfg is before


# ---------------------------------------------------------------- gate


def test_slip_angle_rate_is_low_passed_and_needs_a_previous_sight():
    assert slip_angle_rate(0.3, 0.0, None, 1.0, 0.05) == 0.3  # first sight: no rate yet
    assert slip_angle_rate(0.3, 0.05, 1.0, 1.0, 0.08) == 0.3  # same time: unchanged
    dt = 0.01
    k = dt / (dt + RATE_TAU)
    assert slip_angle_rate(0.0, 0.01, 1.0, 1.0 + dt, 0.02) == pytest.approx(k * 0.01 / dt)
    rate, angle, t = 0.0, 0.0, 0.0  # a steady ramp of 0.2 rad/s: the rate converges to it
    for _ in range(200):
        rate = slip_angle_rate(rate, angle, t, t + dt, angle + 0.2 * dt)
        angle, t = angle + 0.2 * dt, t + dt
    assert rate == pytest.approx(0.2, rel=1e-6)


def test_sliding_threshold_scales_with_grip_above_a_floor():
    assert sliding_threshold(0.8, cfg_of(monitor__gate_peak_share=0.0)) == DEFAULT.gate_slip_angle
    uncapped = cfg_of(monitor__gate_slip_angle_max=1.0)
    est = DEFAULT.estimator
    high = sliding_threshold(1.0, uncapped)
    assert high == pytest.approx(peak_slip_angle(1.0, est.shape, est.c_norm)) and high > DEFAULT.gate_slip_angle
    assert sliding_threshold(0.5, uncapped) == pytest.approx(high / 2)
    assert sliding_threshold(0.05, DEFAULT) == DEFAULT.gate_slip_angle  # ice: the floor


def test_sliding_threshold_never_above_the_skid_angle():
    """On a grippy road the tyre curve peaks beyond 5°; the rear axle sliding at 5° is a skid all the same."""
    est = DEFAULT.estimator
    assert peak_slip_angle(0.9, est.shape, est.c_norm) > math.radians(5.0)  # the case the cap is for
    assert DEFAULT.gate_slip_angle_max == pytest.approx(math.radians(5.0), abs=1e-4)
    assert sliding_threshold(0.9, DEFAULT) == DEFAULT.gate_slip_angle_max
    assert sliding_threshold(1.2, DEFAULT) == DEFAULT.gate_slip_angle_max
    low = 0.3
    assert sliding_threshold(low, DEFAULT) == pytest.approx(peak_slip_angle(low, est.shape, est.c_norm))
    assert sliding_threshold(low, cfg_of(monitor__gate_peak_share=0.7)) == pytest.approx(
        0.7 * peak_slip_angle(low, est.shape, est.c_norm))


def test_the_default_threshold_is_the_peak_of_the_fitted_tyre_curve():
    """Share 1: the rear axle slides beyond the top of its curve; a fitted tyre moves the top."""
    fitted = cfg_of(estimator__cornering_stiffness=21.92, estimator__tyre_shape=1.3507)
    est = fitted.estimator
    assert DEFAULT.gate_peak_share == 1.0
    assert sliding_threshold(0.3, fitted) == pytest.approx(peak_slip_angle(0.3, est.shape, est.c_norm))
    assert math.degrees(sliding_threshold(0.3, fitted)) == pytest.approx(2.45, abs=0.05)  # CommonRoad's μ 0.3 peak


def test_rear_slip_is_drive_or_brake_slip_and_ignores_a_one_sample_spike():
    vx = 20.0
    spin = vx / (1.0 - 0.3)  # rim speed of a drive slip of 0.3
    assert rear_slip(0.3, 0.3, vx, spin, spin) == pytest.approx(0.3)
    assert rear_slip(0.3, 0.0, vx, spin, vx) == pytest.approx(0.0)  # one sample up: a bump, not a spin
    locked = 0.6 * vx  # a braked rear axle: brake slip 1 − v_circ/v_x = 0.4
    s_x = 1.0 - vx / locked
    assert rear_slip(s_x, s_x, vx, locked, locked) == pytest.approx(0.4)
    assert rear_slip(s_x, 0.0, vx, locked, vx) == pytest.approx(0.0)  # one sample down: a pothole
    assert rear_slip(0.01, math.nan, vx, vx / 0.99, math.nan) == pytest.approx(0.01)  # no previous sample


def test_gate_looks_ahead_along_the_rear_slip_rate():
    thr, ratio, lead = 0.05, DEFAULT.gate_slip_ratio, DEFAULT.gate_lead_time
    s = 0.6 * ratio
    assert rear_sliding(0.0, 0.0, s, thr, DEFAULT, 0.0)[0] is False
    assert rear_sliding(0.0, 0.0, s, thr, DEFAULT, 0.5 * ratio / lead)[0] is True  # spinning up: ahead of it
    assert rear_sliding(0.0, 0.0, 0.4 * ratio, thr, DEFAULT, 10.0)[0] is False  # below GATE_KEEP: noise
    assert rear_sliding(0.0, 0.0, s, thr, cfg_of(monitor__gate_lead_time=0.0), 10.0)[0] is False


def test_front_at_peak_holds_in_a_turn_in_while_the_car_does_not_rotate_out():
    thr = FRONT_PLOW * 0.1  # the front's plowing threshold for a tyre that peaks at 0.1 rad
    at_top = FRONT_PEAK / FRONT_PLOW * thr
    winding = 2 * STEER_WINDING
    assert front_at_peak(at_top + 0.001, thr, 0.0, winding)
    assert not front_at_peak(at_top - 0.001, thr, 0.0, winding)
    assert not front_at_peak(at_top + 0.001, thr, SIDESLIP_GROWTH + 0.1, winding)  # rotating out: the rear lets go
    assert not front_at_peak(at_top + 0.001, thr, 0.0, 0.0)  # the steering held: a rear still rising lets go
    assert not front_at_peak(at_top + 0.001, thr, 0.0, -winding)  # unwinding


def test_slip_angle_rate_takes_its_time_constant():
    fast = slip_angle_rate(0.0, 0.0, 0.0, 0.01, 0.01)
    slow = slip_angle_rate(0.0, 0.0, 0.0, 0.01, 0.01, STEER_TAU)
    assert fast == pytest.approx(0.01 / (0.01 + RATE_TAU)) and slow == pytest.approx(0.01 / (0.01 + STEER_TAU))


def test_gate_opens_on_drive_slip_above_gate_slip_ratio():
    thr = 0.05
    ratio = DEFAULT.gate_slip_ratio
    assert rear_sliding(0.0, 0.0, ratio + 0.01, thr, DEFAULT)[0]
    assert not rear_sliding(0.0, 0.0, ratio - 0.01, thr, DEFAULT)[0]


def test_gate_opens_on_the_looked_ahead_slip_angle():
    thr, lead = 0.05, DEFAULT.gate_lead_time
    assert rear_sliding(thr + 0.001, 0.0, 0.0, thr, DEFAULT) == (True, True)
    assert rear_sliding(thr - 0.01, 0.0, 0.0, thr, DEFAULT)[0] is False
    assert rear_sliding(thr - 0.01, 0.02 / lead, 0.0, thr, DEFAULT)[0] is True  # running away: ahead of it
    assert rear_sliding(thr - 0.01, -1.0, 0.0, thr, DEFAULT)[0] is False  # a falling angle is not looked back
    no_lead = cfg_of(monitor__gate_lead_time=0.0)
    assert rear_sliding(thr - 0.01, 10.0, 0.0, thr, no_lead)[0] is False
    # the look-ahead waits until the axle is LOOK_ONSET of the way up: a jump near zero is noise
    assert LOOK_ONSET < GATE_KEEP
    assert rear_sliding(0.9 * LOOK_ONSET * thr, 10.0, 0.0, thr, DEFAULT)[0] is False
    assert rear_sliding(1.1 * LOOK_ONSET * thr, 10.0, 0.0, thr, DEFAULT)[0] is True
    # a flag the look-ahead raised holds while the look-ahead does, also below GATE_KEEP (no flicker)
    assert rear_sliding(1.1 * LOOK_ONSET * thr, 10.0, 0.0, thr, DEFAULT) == (True, True)
    assert rear_sliding(1.1 * LOOK_ONSET * thr, 0.0, 0.0, thr, DEFAULT) == (False, False)


def test_circle_slip_weighs_the_rear_slip_by_the_side_force_it_carries():
    g = 9.81
    assert circle_slip(0.05, 0.0, 0.8, g) == 0.05  # a straight: as it is
    assert circle_slip(0.05, 0.6 * 0.8 * g, 0.8, g) == pytest.approx(0.05 / 0.8)  # u = 0.6: √(1 − 0.36)
    assert circle_slip(0.05, -0.6 * 0.8 * g, 0.8, g) == pytest.approx(0.05 / 0.8)  # either side
    capped = 0.05 / math.sqrt(1.0 - CIRCLE_MAX**2)
    assert circle_slip(0.05, 2.0 * 0.8 * g, 0.8, g) == pytest.approx(capped)  # beyond the grip: capped
    assert circle_slip(-0.05, 5.0, 0.8, g) == -0.05 and circle_slip(0.0, 5.0, 0.8, g) == 0.0
    assert circle_slip(0.05, 5.0, 0.0, g) == 0.05  # no grip told: no weighing
    ratio = DEFAULT.gate_slip_ratio  # a slip of 0.06 opens the gate in a bend at 0.9 of the grip, not on a straight
    assert not rear_sliding(0.0, 0.0, circle_slip(0.6 * ratio, 0.0, 0.9, g), 0.05, DEFAULT)[0]
    assert rear_sliding(0.0, 0.0, circle_slip(0.6 * ratio, 0.9 * 0.9 * g, 0.9, g), 0.05, DEFAULT)[0]


def test_rotating_out_is_a_yaw_rate_beyond_what_the_lateral_acceleration_carries():
    assert rotating_out(ROTATE_OUT + 0.1) and not rotating_out(ROTATE_OUT - 0.1)
    assert ROTATE_OUT > SIDESLIP_GROWTH and not rotating_out(-3.0)  # understeer turns less, never more


def test_gate_keeps_a_raised_flag_at_gate_keep_of_its_thresholds():
    thr, ratio = 0.05, DEFAULT.gate_slip_ratio
    assert rear_sliding(0.6 * thr, 0.0, 0.0, thr, DEFAULT) == (False, GATE_KEEP < 0.6)
    assert rear_sliding(0.4 * thr, 0.0, 0.0, thr, DEFAULT) == (False, False)
    assert rear_sliding(0.0, 0.0, 0.6 * ratio, thr, DEFAULT) == (False, True)


# ---------------------------------------------------------------- flag and hysteresis


def step(state, t, *, blocked=False, raw=True, v=20.0, vxs=15.0, sliding=True, still=True, cfg=DEFAULT):
    return update_flag(state, t, blocked, raw, v, vxs, sliding, still, cfg)


def test_flag_rises_on_the_gated_raw_risk():
    assert step(FLAG_DOWN, 1.0) == FlagState(True, 1.0)
    assert step(FLAG_DOWN, 1.0, raw=False) == FLAG_DOWN
    assert step(FLAG_DOWN, 1.0, sliding=False) == FLAG_DOWN  # V > V_Xstab, but nothing slides
    assert step(FLAG_DOWN, 1.0, sliding=False, cfg=cfg_of(monitor__gate="none")) == FlagState(True, 1.0)


def test_flag_drops_when_v_falls_below_v_xstab_minus_hysteresis():
    up = FlagState(True, 1.0)
    h = DEFAULT.hysteresis
    assert step(up, 2.0, raw=False, v=15.0 - h + 0.01, vxs=15.0) is up  # inside the hysteresis: held
    assert step(up, 2.0, raw=False, v=15.0 - h - 0.01, vxs=15.0) == FlagState(False, 1.0)
    assert step(up, 2.0, still=False) == FlagState(False, 1.0)  # the rear axle stopped sliding
    assert step(up, 2.0, still=False, cfg=cfg_of(monitor__gate="none")) is up


def test_flag_holds_for_min_on_time():
    cfg = cfg_of(monitor__min_on_time=0.5)
    up = step(FLAG_DOWN, 1.0, cfg=cfg)
    for t in (1.1, 1.3, 1.49):  # V far below V_Xstab and nothing sliding: still up
        assert step(up, t, raw=False, v=5.0, vxs=15.0, sliding=False, still=False, cfg=cfg) is up
    assert not step(up, 1.5, raw=False, v=5.0, vxs=15.0, sliding=False, still=False, cfg=cfg).on


def test_flag_is_forced_down_when_blocked():
    up = FlagState(True, 1.0)
    assert step(up, 1.1, blocked=True, cfg=cfg_of(monitor__min_on_time=5.0)) == FlagState(False, 1.0)
    assert step(FLAG_DOWN, 1.1, blocked=True) is FLAG_DOWN
    assert lowered(up) == FlagState(False, 1.0) and lowered(FLAG_DOWN) is FLAG_DOWN


# ---------------------------------------------------------------- friction in use


def used(acceleration, mu=math.nan, t_mu=None, t=1.0, cfg=DEFAULT):
    """The friction in use phi_from_sliding returns (φ high, slip angle 0: φ itself stays)."""
    phi, mu_used = phi_from_sliding(2.0, 0.0, False, acceleration, mu, t_mu, t, cfg)
    assert phi == 2.0
    return mu_used


def test_friction_in_use_is_the_rear_axles_force_over_its_load():
    v = DEFAULT.vehicle
    assert math.isnan(used(None))  # no fresh accelerometer
    assert used((0.0, 3.0)) == pytest.approx(3.0 / v.gravity)  # steady bend: a_y / g
    ax = 2.0  # traction: all the drive force, on the static load plus the transfer
    assert used((ax, 0.0)) == pytest.approx(ax * v.wheelbase / (v.gravity * v.a + ax * v.cg_height))
    assert math.isnan(used((-30.0, 0.0)))  # hard braking: not eq. (21)'s case


def test_friction_in_use_is_low_passed_and_forgotten_without_a_measurement():
    g = DEFAULT.vehicle.gravity
    assert math.isnan(used(None, 0.3, 1.0, 1.01))
    assert used((0.0, 0.4 * g), math.nan, None) == pytest.approx(0.4)  # first measurement
    assert used((0.0, 0.4 * g), 0.3, 1.0, 1.0) == pytest.approx(0.4)  # not later: restarts from it
    dt, tau = 0.01, DEFAULT.phi_sliding_tau
    assert used((0.0, 0.4 * g), 0.3, 1.0, 1.0 + dt) == pytest.approx(0.3 + dt / (dt + tau) * 0.1)
    assert used((0.0, 0.4 * g), 0.3, 1.0, 1.0 + dt, cfg_of(monitor__phi_sliding_tau=0.0)) == pytest.approx(0.4)


def in_use(phi, mu, angle, flagged=False):
    """φ in use with the friction in use exactly ``mu`` (a steady bend at a_y = mu·g, first sight)."""
    return phi_from_sliding(phi, angle, flagged, (0.0, mu * DEFAULT.vehicle.gravity), math.nan, None, 1.0,
                            DEFAULT)[0]


def test_friction_in_use_replaces_phi_only_while_the_rear_axle_slides_on_less_grip():
    mu = 0.3
    limit = max(DEFAULT.gate_slip_angle, DEFAULT.peak_slip_per_mu * mu)
    assert in_use(0.8, mu, 1.01 * limit) == pytest.approx(mu)
    assert in_use(0.8, mu, 0.99 * limit) == 0.8  # not at the top of its curve
    assert in_use(0.8, mu, 0.6 * limit, flagged=True) == pytest.approx(mu)  # flagged: GATE_KEEP of it holds
    assert in_use(0.8, mu, 0.4 * limit, flagged=True) == 0.8
    assert in_use(0.25, mu, 1.0) == 0.25  # not more slippery than φ
    assert phi_from_sliding(0.8, 1.0, False, None, math.nan, None, 1.0, DEFAULT)[0] == 0.8  # no accelerometer
    assert in_use(0.8, 0.5 * MU_USED_MIN, 1.0) == 0.8  # no force used at all (a stuck accelerometer)
    tiny = 0.01  # on ice the threshold has a floor: gate_slip_angle
    assert in_use(0.8, tiny, 0.9 * DEFAULT.gate_slip_angle) == 0.8
    assert in_use(0.8, tiny, 1.1 * DEFAULT.gate_slip_angle) == pytest.approx(tiny)


def test_friction_in_use_takes_the_yaw_inertia_off_the_rear_axle_and_no_brake_force():
    """Issue 13 (φ unknown, lift-off oversteer on μ 0.6 read as 0.77): the rear side force is
    m·(a_y·a − i_z²·ṙ)/L, and a brake force on the rear axle (engine braking) is no side grip."""
    v = DEFAULT.vehicle
    g, a, h, L, iz2 = v.gravity, v.a, v.cg_height, v.wheelbase, v.yaw_radius_of_gyration ** 2
    b = L - a
    ay, rdot = 5.6, 0.3  # a lift-off at the limit: the rear lets go, the car yaws up
    rear = (ay * a - iz2 * rdot) / (g * a)
    front = (ay * b + iz2 * rdot) / (g * b)
    assert friction_used((0.0, ay), rdot, 0.0, DEFAULT) == pytest.approx(max(rear, front))
    assert rear < ay / g  # not a_y·a/L: the yaw acceleration is the front axle's moment, not rear grip
    ax = -1.6  # engine braking on the rear axle: its load drops, its brake force does not count
    braked = friction_used((ax, ay), 0.0, 0.0, DEFAULT)
    assert braked == pytest.approx(max(ay * a / (g * a + ax * h), ay * b / (g * b - ax * h)))
    assert braked < math.hypot(ax * L, ay * a) / (g * a + ax * h)  # the old reading, brake force counted
    delta = 0.3  # drive: the rear pushes the car and the drag of the steered front axle's side force
    drive = 2.0 * L + math.tan(delta) * ay * b
    assert friction_used((2.0, ay), 0.0, delta, DEFAULT) == pytest.approx(
        max(math.hypot(drive, ay * a) / (g * a + 2.0 * h), ay * b / ((g * b - 2.0 * h) * math.cos(delta))))


def test_friction_in_use_counts_the_brake_force_of_a_rear_axle_braked_beyond_gate_slip_ratio():
    """A rear axle locked to a brake slip of 0.5 (a hard lift-off on μ 0.9) transmits mostly brake
    force: its side force alone reads a road far more slippery than the one it brakes on."""
    v = DEFAULT.vehicle
    g, a, h, L = v.gravity, v.a, v.cg_height, v.wheelbase
    b = L - a
    ax, ay = -3.0, 6.5
    light = friction_used((ax, ay), 0.0, 0.0, DEFAULT)
    braked = friction_used((ax, ay), 0.0, 0.0, DEFAULT, braked=True)
    assert braked == pytest.approx(max(math.hypot(ax * L, ay * a) / (g * a + ax * h), ay * b / (g * b - ax * h)))
    assert braked > light + 0.05
    assert braked == friction_used((ax, ay), 0.0, 0.0, DEFAULT, True)
    assert friction_used((2.0, ay), 0.0, 0.0, DEFAULT, True) == friction_used((2.0, ay), 0.0, 0.0, DEFAULT)  # drive


def test_friction_in_use_is_never_below_what_the_front_axle_uses():
    """At a steering reversal the rear side force passes through zero while the front axle carries
    the yaw: the rear's friction in use is then no measure of the road (both axles are on it)."""
    v = DEFAULT.vehicle
    g, a, L, iz2 = v.gravity, v.a, v.wheelbase, v.yaw_radius_of_gyration ** 2
    ay = 2.0
    rdot = ay * a / iz2  # F_yr = 0: the whole side force on the front axle
    mu = friction_used((0.0, ay), rdot, 0.0, DEFAULT)
    assert mu == pytest.approx((ay * (L - a) + iz2 * rdot) / (g * (L - a)))
    assert mu == pytest.approx(ay * L / (g * (L - a)))
    assert friction_used((0.0, 0.0), 5.0, 0.0, DEFAULT) == 0.0  # a stuck accelerometer: ṙ alone is no force
    assert math.isnan(friction_used(None, 0.0, 0.0, DEFAULT))


def test_friction_in_use_looks_ahead_from_half_of_its_own_curve():
    """With φ left at 0.8 on a μ 0.4 road the look-ahead starts at half the μ 0.4 threshold (at least
    gate_slip_angle), not at half of φ's: the φ in use drops as early as with φ told."""
    mu, lead = 0.4, DEFAULT.gate_lead_time
    limit = max(DEFAULT.gate_slip_angle, DEFAULT.peak_slip_per_mu * mu)
    onset = max(DEFAULT.gate_slip_angle, GATE_KEEP * limit)
    own = GATE_KEEP * sliding_threshold(0.8, DEFAULT)
    assert onset < own
    angle = 0.5 * (onset + min(own, limit))  # past the onset, below φ's half and the limit
    rate = 1.01 * (limit - angle) / lead  # reaches the limit within the look-ahead

    def phi(angle: float, rate: float) -> float:
        return phi_from_sliding(0.8, angle, False, (0.0, mu * DEFAULT.vehicle.gravity), math.nan, None, 1.0,
                                DEFAULT, rate=rate)[0]

    assert phi(angle, rate) == pytest.approx(mu)
    assert phi(angle, 0.98 * (limit - angle) / lead) == 0.8  # not within the look-ahead
    assert phi(0.99 * onset, 10.0) == 0.8  # before the onset the rate is noise
    assert phi(angle, 0.0) == 0.8


@pytest.mark.parametrize("learn", [False, True])
def test_road_friction_topic_is_the_phi_while_fresh_else_the_parameter(learn):
    """Stale, the parameter (friction.learn off) or the learned friction, which remembers the told 0.3."""
    from skid_monitor.core.samples import RoadFriction, Steering, WheelSpeeds, YawRate

    samples = []
    for k in range(300):
        t = k * 0.01
        samples += [WheelSpeeds(t, *[10.0 / 0.29] * 4), YawRate(t, 0.2), Steering(t, 0.05)]
    samples.append(RoadFriction(1.0, 0.3))
    samples.sort(key=lambda s: s.t)
    res = {round(r.t, 2): r for r in run_offline(samples, {"phi": 0.8, "friction_timeout": 1.0,
                                                           "imu.use_acceleration": False, "friction.learn": learn})}
    assert res[0.99].phi == 0.8 and res[1.0].phi == 0.3 and res[2.0].phi == 0.3  # fresh up to its timeout
    if learn:
        assert 0.3 < res[2.01].phi < 0.35 and res[2.01].phi_source == PhiSource.LEARNED
    else:
        assert res[2.01].phi == 0.8 and res[2.01].phi_source == PhiSource.PRIOR


def test_the_phi_in_use_is_handed_down_to_the_estimator():
    """The estimator sees the φ decided at a cycle (friction in use included) from the next cycle's
    samples on; with estimator.estimate_friction it gets the road's φ, and μ is its own."""
    from skid_monitor.sim import simulator as sim
    from skid_monitor.sim.scenarios import mu_drop

    run = sim.simulate(mu_drop(0.6, 0.2), seed=1)
    for estimating in (False, True):
        m = Monitor({**run.params(), "estimator.estimate_friction": estimating})
        seen = []
        for r in run_offline(run.samples, monitor=m):
            seen.append((r.phi, m.est.phi))
        if estimating:
            assert all(est_phi == pytest.approx(0.6) for _, est_phi in seen)
        else:
            assert any(phi < 0.3 for phi, _ in seen)  # the friction in use took over
            assert all(phi == est_phi for phi, est_phi in seen)


# ---------------------------------------------------------------- status


def test_clamp_slip():
    assert clamp_slip(0.5) == (0.5, "")
    assert clamp_slip(-0.5 * BRAKE_DEADBAND) == (0.0, "")
    assert clamp_slip(-2.0 * BRAKE_DEADBAND) == (0.0, Status.BRAKING)
    assert clamp_slip(0.995) == (SPIN_CLAMP, Status.WHEEL_SPIN)


def test_stale_inputs_names_the_silent_required_inputs():
    t, timeout = 10.0, 0.25
    fresh = {Channel.WHEELS: t, Channel.YAW_RATE: t, Channel.STEERING: t}
    assert stale_inputs(t, fresh, timeout, True) == ()  # no accelerometer yet: not required
    assert stale_inputs(t, {**fresh, Channel.YAW_RATE: t - 0.3}, timeout, True) == ("yaw_rate",)
    assert stale_inputs(t, {}, timeout, False) == ("wheel_speeds", "yaw_rate", "steering_angle")
    old_acc = {**fresh, Channel.ACCEL: t - 0.3}
    assert stale_inputs(t, old_acc, timeout, True) == ("acceleration",)
    assert stale_inputs(t, old_acc, timeout, False) == ()  # imu.use_acceleration false
    assert stale_inputs(t, {**fresh, Channel.FRICTION: 0.0}, timeout, True) == ()  # not a required input


ALL_WRONG = dict(stale=("yaw_rate",), since_reset=0.0, drive="front", singular=True, moving=False, rotating=False,
                 mode=Status.WHEEL_SPIN, v=0.5, omega_z=0.01, s_x=0.995)
PRECEDENCE = [  # (what to make right next, the status while it is still wrong, its level)
    ("stale", (), Status.STALE, Level.STALE),
    ("since_reset", RESET_HOLD + 0.1, Status.FILTER_RESET, Level.WARN),
    ("drive", "rear", Status.OUTSIDE_MODEL, Level.WARN),
    ("singular", False, Status.SINGULAR, Level.WARN),
    ("moving", True, Status.NOT_MOVING, Level.OK),
    ("rotating", True, Status.NOT_ROTATING, Level.OK),
    ("mode", Status.BRAKING, Status.WHEEL_SPIN, Level.OK),
    ("mode", "", Status.BRAKING, Level.OK),
]


def test_status_precedence():
    """stale > filter_reset > outside_model > singular > not_moving > not_rotating > wheel_spin >
    braking > ok: with everything wrong, fixing one thing at a time uncovers the next."""
    args = dict(ALL_WRONG)
    for key, fixed, status, level in PRECEDENCE:
        got = cycle_status(**args)
        assert got[:2] == (status, level), (key, got)
        args[key] = fixed
    assert cycle_status(**args) == (Status.OK, Level.OK, "")


def test_status_messages_say_why():
    assert cycle_status(**ALL_WRONG)[2] == "stale input: yaw_rate"
    args = {**ALL_WRONG, "stale": (), "since_reset": 1.0}
    assert "front" in cycle_status(**args)[2]
    args.update(drive="rear", singular=False)
    assert cycle_status(**args)[2] == "V = 0.50 m/s below v_min"
    args.update(moving=True, rotating=True)
    assert "clamped to 0.99" in cycle_status(**args)[2]
    assert standstill_status((), -0.1) == (Status.NOT_MOVING, Level.OK, "V = -0.10 m/s below v_min")
    assert standstill_status(("wheel_speeds",), 0.0)[:2] == (Status.STALE, Level.STALE)


def test_reset_hold_boundary():
    args = {**ALL_WRONG, "stale": ()}
    assert cycle_status(**{**args, "since_reset": RESET_HOLD})[0] == Status.FILTER_RESET
    assert cycle_status(**{**args, "since_reset": RESET_HOLD + 1e-9})[0] == Status.OUTSIDE_MODEL


def test_config_from_validated_table_is_what_the_monitor_uses():
    p = validate({"phi": 0.4, "monitor.min_on_time": 0.2})
    assert Monitor(p).cfg == MonitorConfig.from_params(p)
