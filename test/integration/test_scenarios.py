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


def test_lead_time_is_t_beta5_minus_first_flag(skid_run: SimRun) -> None:
    t_on = 3.1
    r = evaluate_run(skid_run, runner=_flag_from(t_on))
    assert r.skid and r.flag_monitor == pytest.approx(t_on, abs=1e-9)
    assert r.lead("monitor") == pytest.approx(skid_run.t_beta5 - t_on, abs=1e-9)
    assert not r.pre_event_monitor  # t_on is after the throttle (t_event = 3 s)
    late = evaluate_run(skid_run, runner=_flag_from(skid_run.t_beta5 + 0.2))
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
    assert "monitor" in text and "baseline" in text and "lead med" in text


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
    assert "2 scenarios: 1 skids" in out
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
