"""Understeer is not a skid: a plowing front axle with a gripping rear one is reported as status
``understeer`` (in the result, the CSV and the events) and never raises the skid-risk flag."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from skid_monitor.core.estimator.tyre import peak_slip_angle
from skid_monitor.core.monitor import MonitorConfig, run_offline
from skid_monitor.core.monitor.gate import FRONT_PLOW, front_sliding_threshold, front_tyre_slip, understeer
from skid_monitor.core.result import Level, Status
from skid_monitor.io.events import EventTracker, format_events
from skid_monitor.io.table import read_csv, write_csv
from skid_monitor.sim import simulator as sim

CFG = MonitorConfig.from_params({})
AR5 = math.radians(5.0)


def test_front_tyre_slip_is_the_angle_between_heading_and_velocity_of_the_front_axle():
    a = 1.2
    assert front_tyre_slip(10.0, 0.0, 0.0, 0.1, a) == pytest.approx(0.1)
    # rolling on the kinematic path (front velocity along the wheels): no slip, either direction
    d = 0.3
    for s in (1.0, -1.0):
        r = s * 10.0 * math.tan(d) / 2.5
        vy = r * (2.5 - a)
        assert front_tyre_slip(10.0, vy, r, s * d, a) == pytest.approx(0.0, abs=1e-12)


def test_front_threshold_is_past_the_peak_at_the_lower_of_phi_and_the_friction_used():
    est = CFG.estimator

    def peak(mu):
        return FRONT_PLOW * peak_slip_angle(mu, est.shape, est.c_norm)

    assert front_sliding_threshold(0.8, math.nan, CFG) == pytest.approx(peak(0.8))  # no accelerometer: φ
    assert front_sliding_threshold(0.8, 0.3, CFG) == pytest.approx(peak(0.3))  # φ told too high
    assert front_sliding_threshold(0.3, 0.8, CFG) == pytest.approx(peak(0.3))
    assert front_sliding_threshold(0.8, 0.001, CFG) == CFG.gate_slip_angle  # the floor


def test_understeer_needs_the_front_past_its_threshold_and_the_rear_gripping():
    thr_f, thr_r = 0.1, 0.05
    assert understeer(0.11, thr_f, 0.04, 0.0, thr_r, CFG)
    assert not understeer(0.09, thr_f, 0.04, 0.0, thr_r, CFG)  # front not plowing
    assert not understeer(0.11, thr_f, 0.06, 0.0, thr_r, CFG)  # the rear slides too: not understeer
    assert not understeer(0.11, thr_f, 0.04, CFG.gate_slip_ratio + 0.01, thr_r, CFG)  # rear spinning


def _turn(v: float, delta: float, mu: float, t_in: float, name: str) -> sim.Scenario:
    """Speed held at ``v`` (m/s), steering ramped to ``delta`` (rad) over ``t_in`` s from t = 1 s."""
    return sim.Scenario(name=name, kind="understeer", duration=4.0, v0=v, t_event=1.0,
                        steer=((0.0, 0.0), (1.0, 0.0), (1.0 + t_in, delta)), mu=((0.0, mu),))


@lru_cache(maxsize=4)
def _case(name: str):
    if name == "limit_understeer":  # μ 0.3, 15 m/s, turn-in to 0.2 rad over 1 s (flagged before the rule)
        run = sim.simulate(_turn(15.0, 0.2, 0.3, 1.0, name), seed=3)
    elif name == "limit_understeer_right":
        run = sim.simulate(_turn(15.0, 0.2, 0.3, 1.0, name).mirrored(""), seed=3)
    else:  # slow U-turn at the friction limit: 6 m/s, 0.45 rad, μ 0.5
        run = sim.simulate(_turn(6.0, 0.45, 0.5, 0.5, name), seed=3)
    return run, list(run_offline(run.samples, run.params()))


@pytest.mark.parametrize("name", ["limit_understeer", "limit_understeer_right", "u_turn"])
def test_a_plowing_front_axle_is_understeer_and_never_skid_risk(name, tmp_path):
    run, res = _case(name)
    T = run.truth
    assert np.max(np.abs(T.alpha_r)) < AR5  # truth: the rear axle never slides: not a skid
    assert not any(r.skid_risk for r in res)
    us = [r for r in res if r.status == Status.UNDERSTEER]
    assert len(us) > 0.5 * sum(r.t > 2.0 for r in res)  # the plow is recognised for most of the turn
    assert all(r.level == Level.OK and "understeer" in r.message for r in us)
    # the CSV and the events carry it
    path = tmp_path / "r.csv"
    write_csv(path, res)
    assert sum(row["status"] == Status.UNDERSTEER for row in read_csv(path)) == len(us)
    tracker = EventTracker()
    for r in res:
        tracker.add(r)
    assert not tracker.events and tracker.understeer
    assert sum(round((e.end - e.start) * 100) + 1 for e in tracker.understeer) == len(us)
    peak = max(e.peak_front_slip for e in tracker.understeer)
    assert math.degrees(peak) > 5.0  # the front slides far beyond what the rear does
    lines = list(format_events(tracker.events, tracker.understeer))
    assert lines[0] == "no skid-risk events" and "understeer episode" in lines[1]


def test_the_mirrored_understeer_is_the_same():
    _, left = _case("limit_understeer")
    _, right = _case("limit_understeer_right")
    n_left = sum(r.status == Status.UNDERSTEER for r in left)
    n_right = sum(r.status == Status.UNDERSTEER for r in right)
    assert abs(n_left - n_right) <= 0.05 * n_left  # mirrored noise is not identical; the case is
