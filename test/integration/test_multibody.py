"""The multi-body truth simulator (vehicle_dynamics_mb): consistent with the single-track one on a gentle
bend, its four wheels and its own roll in the sensors, the stop after a skid, the same labels."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from skid_monitor.core.samples import Acceleration, WheelSpeeds
from skid_monitor.sim.multibody import AFTER_SKID, simulate_mb
from skid_monitor.sim.simulator import SimRun, simulate, standard_power_oversteer, standard_steady_bend


@pytest.fixture(scope="module")
def bends() -> tuple[SimRun, SimRun]:
    sc = replace(standard_steady_bend(mu=0.5, v=15.0, radius=60.0), duration=5.0)
    return simulate(sc, seed=1), simulate_mb(sc, seed=1)


def test_gentle_bend_agrees_with_the_single_track_model(bends: tuple[SimRun, SimRun]) -> None:
    std, mb = bends
    assert mb.sim == "mb" and std.sim == "std"
    m = std.truth.t > 3.5
    for name, tol in (("r", 0.01), ("v_x", 0.1), ("a_y", 0.1)):
        assert np.allclose(getattr(mb.truth, name)[m], getattr(std.truth, name)[m], atol=tol), name
    assert not std.skid and not mb.skid
    assert abs(mb.max_alpha_r - std.max_alpha_r) < math.radians(0.3)
    assert mb.max_alpha_r < math.radians(2.0) and mb.truth.t[-1] == pytest.approx(5.0)


def test_the_sensors_see_the_four_wheels_and_the_body_roll(bends: tuple[SimRun, SimRun]) -> None:
    mb = bends[1]
    ws = np.array([[s.fl, s.fr, s.rl, s.rr] for s in mb.samples if isinstance(s, WheelSpeeds) and s.t > 3.5])
    assert np.all(ws[:, 1] > ws[:, 0]) and np.all(ws[:, 3] > ws[:, 2])  # left bend: the right (outer) wheels faster
    assert mb.notes["max_roll_deg"] > 1.0  # the body rolls ...
    ay = np.array([s.ay for s in mb.samples if isinstance(s, Acceleration) and s.t > 3.5])
    true_ay = float(np.mean(mb.truth.a_y[mb.truth.t > 3.5]))
    leak = float(np.mean(ay)) - true_ay  # ... and the accelerometer feels gravity through it, outward
    assert 9.81 * math.sin(math.radians(0.5)) < leak < 9.81 * math.sin(math.radians(mb.notes["max_roll_deg"]) * 1.2)


@pytest.mark.parametrize("which", [0, 1])
def test_the_cars_profile_tells_the_monitor_the_roll_leakage_its_accelerometer_has(
        bends: tuple[SimRun, SimRun], which: int) -> None:
    """SimRun.vehicle holds the accelerometer's roll leakage k as estimator.accel_scale_prior: the sampled
    a_y reads (1 + k)·a_y in the steady bend (the sensor model's 4°/g on std; the body's own roll on mb,
    measured once on its skidpad bend), and the fitted tyre (CommonRoad's p_ky1, p_cy1)."""
    run = bends[which]
    k = float(run.vehicle["estimator.accel_scale_prior"])
    late = [s for s in run.samples if isinstance(s, Acceleration) and s.t > 3.5]
    read = float(np.mean([s.ay for s in late]))
    true_ay = float(np.mean(np.interp([s.t for s in late], run.truth.t, run.truth.a_y)))
    assert read / true_ay - 1.0 == pytest.approx(k, abs=0.015)  # the sensor's 0.03 m/s² bias on ~3.75 m/s²
    assert (0.05 < k < 0.09) if which == 0 else (0.12 < k < 0.2)
    assert run.vehicle["estimator.cornering_stiffness"] == pytest.approx(21.92)
    assert run.vehicle["estimator.tyre_shape"] == pytest.approx(1.3507)


def test_a_skid_run_stops_after_the_slide_with_the_same_label() -> None:
    sc = standard_power_oversteer(mu=0.5)
    mb, std = simulate_mb(sc, seed=2), simulate(sc, seed=2)
    assert mb.skid and std.skid
    assert abs(mb.t_skid - std.t_skid) < 0.2
    end = mb.truth.t[-1]
    if mb.notes["hub_stop"]:  # the spinning car's wheel hub came to rest first (the model divides by its speed)
        assert mb.t_skid + 0.3 < end < mb.t_skid + AFTER_SKID
    else:
        assert end == pytest.approx(min(mb.t_skid + AFTER_SKID, sc.duration), abs=0.011)
    assert end < sc.duration - 0.5 and std.truth.t[-1] == pytest.approx(sc.duration)
    assert max(s.t for s in mb.samples) < mb.truth.t[-1] + 0.01  # the truth is at 100 Hz


def test_issue_understeer_is_no_skid_on_the_multi_body_model() -> None:
    from skid_monitor.sim.scenarios import limit_understeer

    run = simulate_mb(replace(limit_understeer(0.3, 0.2), duration=3.5), seed=0)
    assert not run.skid and run.max_alpha_r <= math.radians(1.6)
