"""The monitor pipeline: cycle contract, statuses, counts (synthetic inputs) and the simulator cases."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from skid_monitor.core.estimator import States
from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.result import Level, PhiSource, Status
from skid_monitor.core.samples import Acceleration, RoadFriction, Steering, WheelSpeeds, YawRate
from skid_monitor.sim import simulator as sim

RD = 0.29  # paper's wheel radius (default parameters)
L, A = 2.5, 1.2


def circle(t0: float, t1: float, v: float = 10.0, r: float = 0.0, s_x: float = 0.0, dt: float = 0.01,
           skip: tuple[str, ...] = ()):
    """Samples of steady driving at speed v, yaw rate r, drive slip s_x (kinematic single track)."""
    delta = math.atan(L * r / v) if v > 0 else 0.0
    out = []
    n = round((t1 - t0) / dt)
    for k in range(n + 1):
        t = t0 + k * dt
        w = v / RD
        if "wheel_speeds" not in skip:
            out.append(WheelSpeeds(t, w, w, w / (1 - s_x), w / (1 - s_x)))
        if "yaw_rate" not in skip:
            out.append(YawRate(t, r))
        if "steering_angle" not in skip:
            out.append(Steering(t, delta))
    return out


def run(samples, **params):
    return list(run_offline(samples, params))


def total(c: dict[str, int]) -> int:
    return sum(n for k, n in c.items() if k in ("used", "buffered", "standby") or k.startswith("rejected_"))


def test_straight_line_wheels_give_speed_and_slip():
    res = run(circle(0.0, 2.0, v=20.0, s_x=0.1))
    last = res[-1]
    assert last.valid
    assert last.v_x == pytest.approx(20.0, abs=0.02)
    assert last.slip_ratio == pytest.approx(0.1, abs=0.003)
    assert last.status == Status.NOT_ROTATING and not last.skid_risk
    assert abs(last.sideslip_angle) < 0.005


def test_grid_and_order_contract():
    samples = circle(0.003, 1.0)
    res = run(samples, rate_hz=50.0)
    ts = [r.t for r in res]
    assert ts[0] == pytest.approx(0.02)  # first grid point ≥ 0.003
    assert np.allclose(np.diff(ts), 0.02)
    assert ts[-1] >= samples[-1].t


def test_no_data_then_stale_names_the_silent_input():
    m = Monitor()
    assert m.cycle(0.0).status == Status.NO_DATA
    samples = circle(0.0, 1.0, r=0.3) + circle(1.01, 2.0, r=0.3, skip=("yaw_rate",))
    samples.sort(key=lambda s: s.t)
    res = list(run_offline(samples, None, m))
    at = {round(r.t, 2): r for r in res}
    assert at[0.9].status != Status.STALE
    late = at[1.5]
    assert late.status == Status.STALE and late.level == Level.STALE
    assert late.stale == ("yaw_rate",) and "yaw_rate" in late.message
    assert not late.skid_risk


def test_acceleration_required_only_once_seen():
    base = circle(0.0, 2.0, r=0.1)
    assert run(base)[-1].status != Status.STALE
    with_acc = base + [Acceleration(t / 100, 0.0, 1.0) for t in range(50)]
    with_acc.sort(key=lambda s: s.t)
    last = run(with_acc)[-1]
    assert last.status == Status.STALE and last.stale == ("acceleration",)


def test_road_friction_overrides_then_falls_back():
    samples = [*circle(0.0, 4.0, r=0.2), RoadFriction(1.0, 0.3)]
    samples.sort(key=lambda s: s.t)
    res = {round(r.t, 2): r for r in run(samples, phi=0.8, friction_timeout=1.0, **{"friction.learn": False})}
    assert res[0.5].phi == 0.8 and res[0.5].phi_source == PhiSource.PRIOR
    assert res[1.5].phi == 0.3 and res[1.5].phi_source == PhiSource.TOLD
    assert res[3.0].phi == 0.8 and res[3.0].phi_source == PhiSource.PRIOR


def test_road_friction_gone_stale_is_remembered_by_the_learned_friction():
    """friction.learn (default): the told value is a reading; stale, the estimate starts from it and
    relaxes toward the parameter over friction.memory, its σ growing."""
    samples = [*circle(0.0, 6.0, r=0.2), RoadFriction(1.0, 0.3)]
    samples.sort(key=lambda s: s.t)
    res = {round(r.t, 2): r for r in run(samples, phi=0.8, friction_timeout=1.0, **{"friction.memory": 2.0})}
    assert res[1.5].phi == 0.3 and res[1.5].phi_source == PhiSource.TOLD and res[1.5].phi_std == 0.0
    early, late = res[2.5], res[5.9]
    assert early.phi_source == PhiSource.LEARNED and 0.3 < early.phi < 0.45
    assert early.phi < late.phi < 0.8 and early.phi_std < late.phi_std < 0.4  # toward 0.8 ± 0.5·0.8


def test_braking_and_wheel_spin_statuses():
    brake = run(circle(0.0, 1.0, r=0.2, s_x=-0.1))[-1]
    assert brake.status == Status.BRAKING and brake.slip_ratio < -0.05
    assert math.isfinite(brake.epsilon_z)
    spin = run(circle(0.0, 1.0, v=1.2, r=0.2, s_x=0.992))[-1]  # rims at 150 m/s: the plausible limit
    assert spin.status == Status.WHEEL_SPIN and spin.slip_ratio > 0.99


def test_not_moving():
    last = run(circle(0.0, 1.0, v=0.5, r=0.1))[-1]
    assert last.status == Status.NOT_MOVING and not last.skid_risk


def test_front_drive_is_outside_model_but_estimated():
    last = run(circle(0.0, 1.0, v=15.0, r=0.2), drive="front")[-1]
    assert last.status == Status.OUTSIDE_MODEL and last.level == Level.WARN
    assert last.v_x == pytest.approx(15.0, abs=0.05)


def test_nan_and_out_of_order_samples_are_counted():
    m = Monitor()
    samples = circle(0.0, 1.0, r=0.1)
    for s in samples:
        m.push(s)
    m.push(YawRate(0.5, math.nan))
    m.push(WheelSpeeds(0.7, math.nan, math.nan, math.nan, math.nan))
    m.push(YawRate(math.nan, 0.1))
    r1 = m.cycle(1.0)
    assert r1.valid and math.isfinite(r1.v_x)
    m.push(YawRate(0.2, 0.1))  # 0.8 s older than the filter: beyond max_sample_age
    m.push(YawRate(0.95, 0.1))  # late, within max_sample_age: used
    m.push(YawRate(1.5, 0.1))  # future: stays buffered
    m.cycle(1.0)
    c = m.counts()
    assert c["yaw_rate"]["rejected_nonfinite"] == 2
    assert c["yaw_rate"]["rejected_too_old"] == 1
    assert c["yaw_rate"]["buffered"] == 1
    assert c["wheel_speeds"]["rejected_nonfinite"] == 1
    for name, cc in c.items():
        assert total(cc) == cc["received"], name


def test_time_jump_back_resets_filter():
    first = circle(100.0, 102.0, r=0.2)
    again = circle(0.0, 2.0, v=5.0, r=0.2)
    res = run(first + again)
    at0 = [r for r in res if r.t < 50.0]
    assert at0[0].status in (Status.FILTER_RESET, Status.STALE)
    assert any(r.status == Status.FILTER_RESET for r in at0[:20])
    assert at0[-1].v_x == pytest.approx(5.0, abs=0.05)


def test_set_params_mid_drive_keeps_state():
    m = Monitor()
    for s in circle(0.0, 1.0, v=12.0, r=0.2):
        m.push(s)
    before = m.cycle(1.0)
    m.set_params({"phi": 0.3, "monitor.hysteresis": 1.0})
    after = m.cycle(1.0)
    assert after.phi == 0.3 and after.v_x == pytest.approx(before.v_x)
    assert after.v_xstab != before.v_xstab


def test_valid_results_never_contain_nan():
    samples = circle(0.0, 2.0, r=0.2)
    samples[50] = YawRate(samples[50].t, math.inf)
    for r in run(samples):
        if r.valid:
            assert all(math.isfinite(x) for x in (r.v_x, r.omega_z, r.slip_ratio, r.front_slip_angle,
                                                  r.sideslip_angle, r.rear_slip_angle))
        else:
            assert not r.skid_risk and r.status in (Status.INVALID, Status.NO_DATA, Status.STALE)


# ---------------------------------------------------------------- with the simulator


@lru_cache(maxsize=4)
def simrun(kind: str):
    sc = sim.standard_power_oversteer() if kind == "oversteer" else sim.standard_steady_bend()
    return sim.simulate(sc, seed=1)


def params_of(run_):
    return dict(run_.params())  # the simulated car; estimator and gate at their defaults


def beta_error(res, truth, t0, t1):
    t = np.array([r.t for r in res])
    b = np.array([r.sideslip_angle for r in res])
    m = (t >= t0) & (t <= t1)
    return np.abs(b[m] - truth.at("beta", t[m]))


def test_flag_rises_before_beta5_in_power_oversteer():
    r = simrun("oversteer")
    res = run(r.samples, **params_of(r))
    flagged = [x.t for x in res if x.skid_risk]
    assert r.t_beta5 is not None
    assert flagged and r.scenario.t_event <= flagged[0] < r.t_beta5


def test_drive_slip_opens_the_gate_only_on_two_wheel_samples_in_a_row():
    """A bump's one-sample spike of the rear wheel speeds is no spinning axle; a held spin is."""
    base = circle(0.0, 3.0, v=10.0, r=0.3)
    spiked = [WheelSpeeds(s.t, s.fl, s.fr, s.rl * 1.25, s.rr * 1.25) if isinstance(s, WheelSpeeds)
              and abs(s.t - 2.0) < 1e-9 else s for s in base]
    res = run(spiked)
    assert any(r.slip_ratio > 0.15 for r in res)  # the spike shows in S_x ...
    assert not any(r.skid_risk for r in res)  # ... but does not open the gate
    spinning = run(circle(0.0, 3.0, v=10.0, r=0.3, s_x=0.2))
    assert any(r.skid_risk for r in spinning)


def test_flag_stays_down_in_steady_bend():
    r = simrun("bend")
    res = run(r.samples, **params_of(r))
    assert not any(x.skid_risk for x in res)
    assert beta_error(res, r.truth, 2.0, 8.0).max() < math.radians(0.5)


def test_converges_from_wrong_initial_state():
    r = simrun("bend")
    m = Monitor(params_of(r))
    samples = [s for s in r.samples if s.t >= 3.0]  # join mid-bend: the filter starts with v_y = 0
    m.est.x[States.YAW_RATE] = -0.3  # and a wrong yaw rate
    res = list(run_offline(samples, None, m))
    err = beta_error(res, r.truth, 4.0, 8.0)
    assert err.max() < math.radians(0.5)
    assert abs(res[-1].v_x - r.truth.at("v_x", res[-1].t)) < 0.05


@pytest.mark.parametrize("channel", ["wheel_speeds", "yaw_rate", "steering_angle", "acceleration"])
def test_survives_one_second_dropout(channel):
    from skid_monitor.core.samples import CHANNEL_NAMES

    r = simrun("bend")
    samples = [s for s in r.samples if not (CHANNEL_NAMES[s.channel] == channel and 3.0 <= s.t < 4.0)]
    res = run(samples, **params_of(r))
    during = [x for x in res if 3.4 <= x.t < 4.0]
    assert all(x.status == Status.STALE and channel in x.stale and not x.skid_risk for x in during)
    assert not any(x.skid_risk for x in res)
    assert beta_error(res, r.truth, 5.0, 8.0).max() < math.radians(0.5)
    t = np.array([x.t for x in res if x.t >= 5.0])
    vx = np.array([x.v_x for x in res if x.t >= 5.0])
    assert np.abs(vx - r.truth.at("v_x", t)).max() < 0.1


def test_cycle_result_fields_in_the_order_the_monitor_builds_them():
    """The monitor builds CycleResult positionally (speed): an inserted field must fail here."""
    from dataclasses import fields

    from skid_monitor.core.result import CycleResult

    names = [f.name for f in fields(CycleResult)]
    assert names[:22] == [
        "t", "v_x", "omega_z", "slip_ratio", "front_slip_angle", "rear_slip_angle", "sideslip_angle", "phi",
        "epsilon_z", "v_xstab", "raw_risk", "skid_risk", "status", "level", "message", "stale", "valid",
        "v_x_std", "slip_ratio_std", "front_slip_angle_std", "sideslip_angle_std", "extras"]
    r = run(circle(0.0, 1.0, v=12.0, r=0.2))[-1]
    assert r.valid is True and isinstance(r.extras, dict) and r.v_x_std > 0.0
    assert r.front_slip_angle_std > 0.0 and r.sideslip_angle_std > 0.0
    assert r.v_xstab > 0.0 and isinstance(r.status, str)


def test_gate_none_publishes_the_papers_flag():
    """Bend at half the grip with a little drive slip (5 %): V > V_Xstab, yet nothing slides —
    the gate keeps the flag down, gate 'none' raises it."""
    samples = circle(0.0, 2.0, v=15.0, r=0.15, s_x=0.05)
    gated = run(samples, phi=0.5)[-1]
    raw = run(samples, phi=0.5, **{"monitor.gate": "none"})[-1]
    assert gated.raw_risk and raw.raw_risk
    assert not gated.skid_risk and raw.skid_risk


def test_implausible_values_rejected_and_counted():
    m = Monitor()
    for s in circle(0.0, 1.0, r=0.1):
        m.push(s)
    m.push(WheelSpeeds(0.555, 1e308, 1e308, 1e308, 1e308))
    m.push(YawRate(0.555, 1e6))
    m.push(Acceleration(0.555, 0.0, -1e300))
    res = m.cycle(1.0)
    c = m.counts()
    assert c["wheel_speeds"]["rejected_implausible"] == 1
    assert c["yaw_rate"]["rejected_implausible"] == 1
    assert c["acceleration"]["rejected_implausible"] == 1
    assert res.v_x == pytest.approx(10.0, abs=0.05)


@lru_cache(maxsize=1)
def ice_patch_run():
    from skid_monitor.sim.scenarios import mu_drop

    return sim.simulate(mu_drop(0.6, 0.2), seed=1)  # φ = 0.6 says nothing of the drop to 0.2 at 3.5 s


@pytest.mark.parametrize("on", [True, False])
def test_phi_from_sliding_flags_a_road_more_slippery_than_phi(on):
    """eq. (21): once the rear axle is at the top of its tyre curve on the friction the car uses
    (|a|/g), that friction replaces a φ that is too high (monitor.phi_from_sliding)."""
    r = ice_patch_run()
    res = run(r.samples, **params_of(r), **{"monitor.phi_from_sliding": on, "friction.learn": on})
    flagged = [x for x in res if x.skid_risk]
    assert r.t_beta5 is not None
    if on:
        assert flagged and r.scenario.t_event < flagged[0].t < r.t_beta5 - 0.3
        assert flagged[0].phi < 0.3  # the friction used, not φ = 0.6
        assert all(x.phi == pytest.approx(0.6) for x in res if x.t < r.scenario.t_event)
    else:  # φ alone (nothing learned either): late (after |β| = 5°) if at all
        assert not flagged or flagged[0].t > r.t_beta5
        assert all(x.phi == pytest.approx(0.6) for x in res)


def test_phi_unknown_lift_off_oversteer_is_flagged_before_the_rear_slides():
    """Issue 13 (φ unknown): a lift-off at the limit on μ 0.6 with φ left at its default 0.8. The
    friction in use (the rear side force from the yaw balance, no engine-braking force) reads the
    road's 0.6, not 0.77, and the flag rises before |α_r| = 5°."""
    from skid_monitor.sim.scenarios import lift_off

    r = sim.simulate(lift_off(0.6, 0.9, 1.5, kind="lift_off_oversteer"), seed=0)
    assert r.t_skid is not None
    res = run(r.samples, **r.vehicle)  # no phi: the default 0.8
    flagged = [x for x in res if x.skid_risk]
    assert flagged and r.scenario.t_event < flagged[0].t < r.t_skid - 0.1
    assert flagged[0].phi == pytest.approx(0.6, abs=0.05)


def test_phi_unknown_sine_with_dwell_beyond_the_fronts_peak_is_flagged_before_the_rear_slides():
    """Issue 13 (φ unknown): a sine with dwell at 12° on μ 0.9 steers the front axle far past its peak
    (status understeer) while the rear lets go at 10°/s and the car rotates out (yaw excess 3–4 m/s²).
    A plowing front holds the gate's look-ahead back only while the car does not rotate out; with it
    held back the flag rose after |α_r| = 5°."""
    from skid_monitor.sim.scenarios import catalogue, scenario_seed

    sc = next(s for s in catalogue() if s.name == "sine_dwell_mu0.9_12deg")
    r = sim.simulate(sc, seed=scenario_seed(sc)).reseeded(scenario_seed(sc, 1))  # the benchmark's seed 1
    assert r.t_skid is not None
    res = run(r.samples, **r.vehicle)  # no phi: the default 0.8
    flagged = [x for x in res if x.skid_risk]
    assert any(x.status == Status.UNDERSTEER for x in res if sc.t_event < x.t < r.t_skid)
    assert flagged and sc.t_event < flagged[0].t < r.t_skid - 0.1


def test_a_flag_the_look_ahead_raises_does_not_flicker():
    """A sine with dwell at 6° on μ 0.9: the look-ahead raises the flag while the rear slip angle is
    still below half its threshold; the flag stays up from there through the skid (it dropped and rose
    again every other cycle while only the present angle held it)."""
    from skid_monitor.sim.scenarios import catalogue, scenario_seed

    sc = next(s for s in catalogue() if s.name == "sine_dwell_mu0.9_6deg")
    r = sim.simulate(sc, seed=scenario_seed(sc))
    assert r.t_skid is not None
    res = run(r.samples, **r.params())
    flags = [x.skid_risk for x in res if x.t <= r.t_skid + 0.2]
    rises = [res[i].t for i in range(1, len(flags)) if flags[i] and not flags[i - 1]]
    assert len(rises) == 1 and sc.t_event < rises[0] < r.t_skid - 0.1
    assert all(flags[[x.t for x in res].index(rises[0]):])


def test_flag_is_never_raised_outside_the_model():
    from skid_monitor.sim import simulator as sim

    run_ = sim.simulate(sim.standard_power_oversteer())
    rear = list(run_offline(run_.samples, run_.params()))
    assert any(r.skid_risk for r in rear)  # the skid is flagged with the paper's rear drive
    for drive in ("front", "all"):
        out = list(run_offline(run_.samples, {**run_.params(), "drive": drive}))
        assert any(r.raw_risk for r in out)  # the paper's formula still says V > V_Xstab
        assert not any(r.skid_risk for r in out)
        assert all(r.status != Status.OK and r.level != Level.OK for r in out if r.raw_risk)
        assert any(r.status == Status.OUTSIDE_MODEL for r in out)


@pytest.mark.parametrize(("name", "simulator"), [("lift_off_oversteer_mu0.6_0.9g_v15", "std"),
                                                  ("sine_dwell_mu0.9_9deg", "mb")])
def test_the_gates_forecast_flags_a_rear_letting_go_earlier(name, simulator):
    """monitor.gate_forecast: the estimator's tyre model, run gate_lead_time ahead with the axle loads the
    brake force moves, sees the rear axle pass its threshold before the slip angle's rate does (a
    lift-off at 0.9 of the grip on μ 0.6: 70 ms earlier; a sine with dwell at 9° on the multi-body
    simulator: 100 ms), and the warning comes a quarter of a second or more before the rear passes 5°."""
    from skid_monitor.sim.scenarios import catalogue, scenario_seed, simulate_with

    sc = next(s for s in catalogue() if s.name == name)
    r = simulate_with(simulator, sc, seed=scenario_seed(sc))  # the benchmark's seed 0
    assert r.t_skid is not None
    first = {}
    for on in (True, False):  # φ told as the parameter and kept (nothing learned): the forecast's own gain
        res = run(r.samples, **r.params(), **{"monitor.gate_forecast": on, "friction.learn": False})
        first[on] = next(x.t for x in res if x.skid_risk)
    assert sc.t_event < first[True] < first[False] - 0.05
    assert r.t_skid - first[True] > 0.25


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_gates_forecast_keeps_a_limit_understeer_quiet_with_an_inexact_tyre(seed):
    """A slow turn-in to the limit on μ 0.9 with φ unknown and the filter's default tyre, not the car's
    (the rear holds 4.4°, the front plows). The model's own steady state there has the rear at the top of
    its curve; the forecast starts from the lateral acceleration the car has, and stays quiet (from the
    model's forces alone it flagged every seed)."""
    from skid_monitor.sim.scenarios import catalogue, scenario_seed

    sc = next(s for s in catalogue() if s.name == "understeer_slow_mu0.9")
    r = sim.simulate(sc, seed=scenario_seed(sc)).reseeded(scenario_seed(sc, seed))
    assert r.t_skid is None and r.max_alpha_r > math.radians(4.0)
    default_tyre = {"estimator.cornering_stiffness": 20.0, "estimator.tyre_shape": 1.3,
                    "estimator.accel_scale_prior": 0.0}
    res = run(r.samples, **{**r.vehicle, **default_tyre})  # no phi: the default 0.8
    assert any(x.status == Status.UNDERSTEER for x in res)
    assert not any(x.skid_risk for x in res)
