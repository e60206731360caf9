"""The scenario benchmark: catalogue, metrics (checked with detectors whose answer is known), baseline, CLI."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from skid_monitor.cli import main
from skid_monitor.core.result import CycleResult
from skid_monitor.core.samples import Steering, WheelSpeeds, YawRate
from skid_monitor.sim.baseline import BaselineConfig, yaw_rate_baseline
from skid_monitor.sim.scenarios import Report, catalogue, evaluate_run
from skid_monitor.sim.simulator import SimRun, simulate, standard_power_oversteer, standard_steady_bend


def _cycle(t: float, flag: bool, beta: float = 0.0, delta1: float = 0.0, s_x: float = 0.0,
           omega: float = 0.1) -> CycleResult:
    return CycleResult(t=t, v_x=10.0, omega_z=omega, slip_ratio=s_x, front_slip_angle=delta1, rear_slip_angle=0.0,
                       sideslip_angle=beta, phi=0.5, epsilon_z=0.0, v_xstab=math.inf, raw_risk=flag,
                       skid_risk=flag)


def _flag_from(t_on: float):
    """A stand-in detector: flags from t_on on, estimates all zero."""
    def runner(samples: list, params: Mapping[str, Any]) -> Iterable[CycleResult]:
        return [_cycle(k / 100, k / 100 >= t_on) for k in range(int(samples[-1].t * 100) + 1)]
    return runner


@pytest.fixture(scope="module")
def skid_run() -> SimRun:
    return simulate(standard_power_oversteer(), seed=4)


@pytest.fixture(scope="module")
def stable_run() -> SimRun:
    sc = standard_steady_bend()
    return simulate(replace(sc, duration=5.0), seed=5)


def test_catalogue_covers_the_required_manoeuvres() -> None:
    cat = catalogue()
    assert len(cat) >= 30
    assert len({s.name for s in cat}) == len(cat)
    kinds = {s.kind for s in cat}
    assert {"power_oversteer", "straight_throttle", "near_limit", "step_steer", "sine_with_dwell",
            "mu_drop"} <= kinds
    po_mu = {s.mu0 for s in cat if s.kind == "power_oversteer"}
    assert min(po_mu) == pytest.approx(0.2) and max(po_mu) == pytest.approx(0.9)
    assert any(s.name.endswith("_right") for s in cat)


def test_catalogue_holds_real_skids_and_demanding_stable_runs() -> None:
    by_name = {s.name: s for s in catalogue()}
    skid = simulate(by_name["power_oversteer_mu0.2"])
    stable = simulate(by_name["sine_dwell_mu0.9_2deg"])  # fast sine with dwell, small amplitude
    assert skid.skid and skid.max_beta > math.radians(5.0)
    assert not stable.skid and stable.max_beta < math.radians(5.0)
    assert np.max(np.abs(stable.truth.a_y)) > 0.5 * 0.9 * 9.81  # demanding: over half the grip


def test_lead_time_is_t_skid_minus_first_flag(skid_run: SimRun) -> None:
    t_on = 3.1
    r = evaluate_run(skid_run, runner=_flag_from(t_on))
    assert r.skid and r.flag_monitor == pytest.approx(t_on, abs=1e-9)
    assert r.lead("monitor") == pytest.approx(skid_run.t_skid - t_on, abs=1e-9)
    assert not r.pre_event_monitor  # t_on is after the throttle (t_event = 3 s)
    late = evaluate_run(skid_run, runner=_flag_from(skid_run.t_skid + 0.2))
    assert late.lead("monitor") == pytest.approx(-0.2, abs=0.011)  # a late flag counts negative
    early = evaluate_run(skid_run, runner=_flag_from(1.0))
    assert early.pre_event_monitor


def test_false_alarms_and_flagged_share_on_stable_runs(skid_run: SimRun, stable_run: SimRun) -> None:
    quiet = evaluate_run(stable_run, runner=_flag_from(math.inf))
    noisy = evaluate_run(stable_run, runner=_flag_from(4.0))
    assert quiet.flag_monitor is None and quiet.share_monitor == 0.0
    assert noisy.share_monitor == pytest.approx(0.2, abs=0.01)  # flagged the last 1 s of 5 s
    rep = Report([quiet, noisy, evaluate_run(skid_run, runner=_flag_from(3.2))])
    s = rep.summary("monitor")
    assert (s.n_stable, s.false_alarms, s.n_skid, s.detected) == (2, 1, 1, 1)
    assert s.flagged_share == pytest.approx(0.1, abs=0.01)
    text = rep.table()
    assert "monitor" in text and "baseline" in text and "lead, median" in text


def test_the_reference_lead_is_to_the_truths_first_sign_of_the_slide(skid_run: SimRun, stable_run: SimRun) -> None:
    """t_evidence: the first moment after the throttle when the true rear slip passes 0.05 (a power
    oversteer spins the rear wheels up first); no bound on a run that is no skid."""
    from skid_monitor.sim.scenarios import EVIDENCE_SLIP, slide_evidence

    t_ev = slide_evidence(skid_run)
    T, te = skid_run.truth, skid_run.scenario.t_event
    assert t_ev is not None and te <= t_ev < skid_run.t_skid
    i = int(np.searchsorted(T.t, t_ev))
    assert abs(T.s_x[i]) > EVIDENCE_SLIP and not np.any(np.abs(T.s_x[(T.t >= te) & (T.t < t_ev)]) > EVIDENCE_SLIP)
    res = evaluate_run(skid_run, runner=_flag_from(te))
    assert res.t_evidence == t_ev and res.reference_lead() == pytest.approx(skid_run.t_skid - t_ev)
    assert slide_evidence(stable_run) is None
    rep = Report([res])
    assert rep.summary("monitor").median_reference == pytest.approx(skid_run.t_skid - t_ev)


def test_rmse_against_truth(stable_run: SimRun) -> None:
    T = stable_run.truth
    bias = 0.01  # rad

    def oracle(samples: list, params: Mapping[str, Any]) -> list[CycleResult]:
        out = []
        for k in range(len(T.t)):
            r = T.r[k]
            s = 1.0 if r >= 0 else -1.0
            d1 = -s * math.atan((T.v_y[k] + params["vehicle.a"] * r) / T.v_x[k])
            out.append(_cycle(T.t[k], False, beta=T.beta[k] + bias, delta1=d1, s_x=T.s_x[k] - 0.005, omega=r))
        return out

    r = evaluate_run(stable_run, runner=oracle)
    assert r.rmse("beta") == pytest.approx(bias, rel=1e-6)
    assert r.rmse("delta1") == pytest.approx(0.0, abs=1e-9)
    assert r.rmse("s_x") == pytest.approx(0.005, rel=1e-6)


def _const_samples(v: float, delta: float, r: float, duration: float = 1.0, R: float = 0.344) -> list:
    out: list = []
    for k in range(int(duration * 100) + 1):
        t = k / 100
        out += [WheelSpeeds(t, v / R, v / R, v / R, v / R), YawRate(t, r), Steering(t, delta)]
    return out


def test_baseline_flags_a_yaw_rate_error_after_its_persistence() -> None:
    L, v, d = 2.5, 20.0, 0.02
    r_ss = v * d / L  # K = 0
    cfg = BaselineConfig(tau=0.0)
    _, ok = yaw_rate_baseline(_const_samples(v, d, r_ss * 1.10), L, 0.344, 0.0, cfg)  # within 15 %
    assert not ok.any()
    t, bad = yaw_rate_baseline(_const_samples(v, d, r_ss * 2.0), L, 0.344, 0.0, cfg)
    assert bad.any() and t[bad][0] == pytest.approx(cfg.persistence - 0.01, abs=0.011)
    _, slow = yaw_rate_baseline(_const_samples(2.0, d, 0.5), L, 0.344, 0.0, cfg)  # below v_min
    assert not slow.any()


def test_baseline_on_simulated_runs(skid_run: SimRun, stable_run: SimRun) -> None:
    veh = skid_run.vehicle
    t, f = yaw_rate_baseline(skid_run.samples, veh["vehicle.wheelbase"], veh["vehicle.wheel_radius"])
    assert f.any() and t[f][0] > skid_run.scenario.t_event
    _, g = yaw_rate_baseline(stable_run.samples, veh["vehicle.wheelbase"], veh["vehicle.wheel_radius"])
    assert not g.any()


def test_scenarios_command_prints_its_table(tmp_path, capsys) -> None:
    rc = main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--only", "power_oversteer_mu0.9_right",
               "--jobs", "2", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "2 scenarios × 1 seed(s) 0: std: 1 skids" in out
    assert "monitor" in out and "baseline" in out and "RMSE" in out
    with open(tmp_path / "scenarios.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["name"] for r in rows] == ["power_oversteer_mu0.9_right", "sine_dwell_mu0.9_1deg"]  # catalogue order
    assert [r["truth"] for r in rows] == ["skid", "stable"]


def test_scenarios_command_refuses_bad_input(capsys) -> None:
    assert main(["scenarios", "--only", "no_such_scenario"]) == 2
    assert "no scenario matches" in capsys.readouterr().err
    assert main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--set", "no.such=1"]) == 2
    assert "unknown parameter" in capsys.readouterr().err
    # checked against the simulated car (wheelbase 2.579 m), not the default one (2.5 m)
    assert main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--set", "vehicle.a=2.6"]) == 2
    assert capsys.readouterr().err.strip().endswith("vehicle.a must be < vehicle.wheelbase (2.57891 m), got 2.6 m")
    assert main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--set", "vehicle.a=2.52",
                 "--set", "vehicle.mass=1.5e3"]) == 0
    capsys.readouterr()
    assert main(["scenarios", "--list"]) == 0
    assert "power_oversteer_mu0.2" in capsys.readouterr().out


# ----------------------------------------------------------------------------------------------------
# Issue 13: the everyday-driving families are no skids, the new skid families are (truth |α_r| > 5°)


def _short(sc, duration: float):
    return replace(sc, duration=min(sc.duration, duration))


def test_catalogue_has_the_everyday_families() -> None:
    from skid_monitor.sim.scenarios import everyday_driving, rear_skids

    cat = catalogue()
    kinds = {s.kind for s in cat}
    assert {"tight_turn", "limit_understeer", "braking_in_bend", "racing_line", "lift_off_recovers", "reversing",
            "standing_spin", "bumps", "lift_off_oversteer", "tight_power_oversteer"} <= kinds
    assert len(cat) >= 80 and len(everyday_driving()) >= 20
    names = {s.name for s in cat}
    assert {s.name for s in everyday_driving() + rear_skids()} <= names
    mus = {s.mu0 for s in cat if s.kind == "limit_understeer"}
    assert min(mus) == pytest.approx(0.2) and max(mus) == pytest.approx(0.9)


@pytest.mark.parametrize("name, duration", [
    ("u_turn_v6_mu0.5", 5.0), ("parking_S_mu0.4", 7.5), ("understeer_brisk_mu0.3", 3.5),
    ("understeer_slow_mu0.9", 4.0), ("braking_in_bend_mu0.9", 5.0), ("racing_line_mu0.9_0.95g", 5.0),
    ("lift_off_recovers_mu0.9_0.7g", 5.0), ("reverse_full_lock", 4.0), ("stuck_one_wheel_on_ice", 4.0),
    ("bumps_in_bend_mu0.6", 4.5)])
def test_everyday_driving_is_no_skid(name: str, duration: float) -> None:
    sc = next(s for s in catalogue() if s.name == name)
    run = simulate(_short(sc, duration))
    assert not run.skid and run.max_alpha_r < math.radians(5.0)
    if name == "u_turn_v6_mu0.5":  # issue 13's U-turn: big sideslip by geometry, the rear axle ≤ 1.8°
        assert run.max_beta > math.radians(5.0) and run.max_alpha_r <= math.radians(1.8)
    if name == "understeer_brisk_mu0.3":  # issue 13's plowing front: the front axle far past the rear
        T = run.truth
        front_slip = np.abs(T.delta - np.arctan((T.v_y + 1.156 * T.r) / T.v_x))
        assert np.max(front_slip) > 3 * run.max_alpha_r and run.max_alpha_r <= math.radians(1.6)


@pytest.mark.parametrize("seed", [0, 2])
def test_a_long_bend_near_the_limit_on_ice_keeps_the_rear_slip_angle_and_stays_quiet(seed: int) -> None:
    """Issue 13's near-limit run (benchmark seeds 0 and 2): 7 s at 0.87 of μ 0.3 (φ told, the car's
    profile). Near the limit the tyre model's anchor stops; the steady-cornering observation holds v_y
    against the gyro's bias (0.3°/s), so the estimated rear slip angle stays near the true 0.96° and the
    flag stays down. (With
    the observation stopped at half the rear axle's saturation the estimate drifted 1° above the truth
    and the flag rose at 2.7–3.6 s.)"""
    from skid_monitor.core.monitor import run_offline
    from skid_monitor.sim.scenarios import scenario_seed
    from skid_monitor.sim.simulator import rear_slip_angle

    sc = next(s for s in catalogue() if s.name == "near_limit_mu0.3")
    base = simulate(sc, seed=scenario_seed(sc))
    run = base if seed == 0 else base.reseeded(scenario_seed(sc, seed))  # the benchmark's run of that seed
    assert not run.skid
    # φ told and kept (friction.learn off): the estimator's own anchor (learned, the side curve's loop
    # through the tyre model reads μ 0.284 here and the rear slip angle comes 0.503° off)
    res = list(run_offline(run.samples, {**run.params(), "friction.learn": False}))
    t = np.array([r.t for r in res])
    late = t > 2.5  # the bend is steady from 2 s on
    est = np.array([r.rear_slip_angle for r in res])[late]
    T = run.truth
    b = float(run.vehicle["vehicle.wheelbase"]) - float(run.vehicle["vehicle.a"])
    true = np.abs(rear_slip_angle(T.at("v_x", t[late]), T.at("v_y", t[late]), T.at("r", t[late]), b))
    assert np.max(np.abs(est - true)) < math.radians(0.5)  # 0.78° (seed 0) and 1.9° (seed 2) before
    assert not any(r.skid_risk for r in res)


@pytest.mark.parametrize("name", ["lift_off_oversteer_mu0.6_0.9g_v15", "tight_power_oversteer_mu0.5_v7"])
def test_new_skid_families_slide_at_the_rear(name: str) -> None:
    sc = next(s for s in catalogue() if s.name == name)
    run = simulate(_short(sc, sc.t_event + 1.5))
    assert run.skid and sc.t_event < run.t_skid < sc.t_event + 1.5
    assert run.max_alpha_r > math.radians(5.0)


def test_scenarios_command_sims_seeds_and_phi_pass(tmp_path, capsys) -> None:
    rc = main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--only", "reverse_straight", "--sim", "both",
               "--seeds", "0,1", "--phi-unknown", "--jobs", "1", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "2 scenarios × 2 seed(s) 0,1: std: 0 skids" in out and "mb: 0 skids" in out
    for col in ("std monitor", "std monitor, φ unknown", "std ESC baseline", "mb monitor", "mb monitor, φ unknown",
                "mb ESC baseline"):
        assert col in out
    with open(tmp_path / "scenarios.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    got = {(r["name"], r["sim"], r["seed"], r["phi"]) for r in rows}
    assert len(rows) == len(got) == 2 * 2 * 2 * 2
    assert ("reverse_straight", "mb", "1", "unknown") in got
    # the seeds differ in the sensors only: the truth is the same, the noise is not
    sd = [r for r in rows if r["name"] == "sine_dwell_mu0.9_1deg" and r["sim"] == "std" and r["phi"] == "known"]
    assert sd[0]["max_alpha_r_deg"] == sd[1]["max_alpha_r_deg"] and sd[0]["rmse_beta_deg"] != sd[1]["rmse_beta_deg"]


def test_phi_unknown_pass_leaves_phi_at_its_default(stable_run: SimRun) -> None:
    seen: list[float] = []

    def spy(samples: list, params: Mapping[str, Any]) -> list[CycleResult]:
        seen.append(params["phi"])
        return [_cycle(0.0, False)]

    evaluate_run(stable_run, runner=spy)
    evaluate_run(stable_run, runner=spy, phi_known=False)
    assert seen == [pytest.approx(stable_run.mu), pytest.approx(0.8)]
    assert stable_run.mu != pytest.approx(0.8)


def test_scenarios_command_refuses_bad_seeds(capsys) -> None:
    assert main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--seeds", "0,x"]) == 2
    assert "--seeds expects integers" in capsys.readouterr().err
    assert main(["scenarios", "--only", "sine_dwell_mu0.9_1deg", "--seeds", "1,1"]) == 2
    assert "distinct" in capsys.readouterr().err


def test_targets_are_marked_missed_where_they_are(skid_run: SimRun, stable_run: SimRun) -> None:
    late = evaluate_run(skid_run, runner=_flag_from(skid_run.t_skid + 0.1))
    early = evaluate_run(skid_run, runner=_flag_from(skid_run.t_skid - 0.4))
    noisy = evaluate_run(stable_run, runner=_flag_from(4.0))
    bad, good = Report([late, noisy]), Report([early, evaluate_run(stable_run, runner=_flag_from(math.inf))])
    met = {name: ok for name, _, ok in bad.targets()}
    assert not met["every skid flagged before |α_r| = 5°"] and not met["no non-skid run flagged"]
    assert not met["minimum lead > 0"]
    assert all(ok for _, _, ok in good.targets()[:4])
    assert good.summary("monitor").median_lead == pytest.approx(0.4, abs=0.011)  # flags on a 10 ms grid
    md = bad.summary_markdown().splitlines()
    row = next(r for r in md if r.startswith("| flagged before"))
    assert "0/1 MISS" in row
    assert "MISS" not in next(r for r in good.summary_markdown().splitlines() if r.startswith("| non-skid"))
