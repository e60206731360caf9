"""The catalogue's roads that change under the car and its high-grip roads, labelled by the truth
(the rear axle sliding, |α_r| > 5°), and the report's friction-estimate and lead-share metrics,
checked on constructed cases whose answer is known."""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from skid_monitor.core.result import CycleResult
from skid_monitor.sim.scenarios import (
    EXCITE_HOLD,
    PHI_ERR_AT,
    Report,
    RunResult,
    catalogue,
    evaluate_run,
    excitations,
    friction_score,
    high_grip,
    mu_steps,
    road_changes,
)
from skid_monitor.sim.simulator import ALPHA_SKID, G, simulate

NEW_KINDS = {"road_change", "ice_patch", "high_grip_limit", "high_grip_slide"}


def _sc(name: str):
    return next(s for s in catalogue() if s.name == name)


def test_the_new_families_are_in_the_catalogue_and_in_quick() -> None:
    from skid_monitor.cli.scenarios import _select

    cat = catalogue()
    names = {s.name for s in cat}
    assert {s.name for s in road_changes() + high_grip()} <= names
    assert {s.kind for s in cat} >= NEW_KINDS
    quick = _select(cat, argparse.Namespace(only=None, quick=True))
    assert {s.kind for s in quick} >= NEW_KINDS
    hg = [s for s in cat if s.kind.startswith("high_grip")]
    assert min(s.mu0 for s in hg) == pytest.approx(1.2) and max(s.mu0 for s in hg) == pytest.approx(1.8)
    dry_wet_ice = _sc("road_change_bend_1_0.7_0.3")
    assert [m for _, m in dry_wet_ice.mu][::2] == [1.0, 0.7, 0.3]  # knots: start, then (edge start, edge end)


def test_the_truth_mu_is_the_roads_under_the_car_at_every_sample() -> None:
    """Truth.mu follows the scenario's road: dry, the edge passing under the car over the wheelbase's
    transit time, then the wet and the icy stretch."""
    sc = _sc("road_change_bend_1_0.7_0.3")
    run = simulate(sc)
    T = run.truth
    at = {t: float(np.interp(t, T.t, T.mu)) for t in (2.9, 3.0 + 2.5789 / 15.0 + 0.01, 4.9, 6.0)}
    assert list(at.values()) == pytest.approx([1.0, 0.7, 0.7, 0.3])
    ramp = T.mu[(T.t > 3.0) & (T.t < 3.0 + 2.5789 / 15.0 - 0.01)]
    assert ramp.size >= 10 and np.all((ramp < 1.0) & (ramp > 0.7))  # the edge takes L / v, not a jump


@pytest.mark.parametrize("name, skid", [
    ("high_grip_limit_mu1.5", False), ("racing_line_mu1.5_0.55g", False), ("high_grip_lift_off_mu1.5", True),
    ("high_grip_power_oversteer_mu1.2", True), ("ice_patch_bend_short", False), ("ice_patch_bend_long", True),
    ("road_change_bend_1_0.7", False), ("road_change_straight_1_0.6_0.15", True)])
def test_the_new_families_are_labelled_by_the_rear_axle_on_the_single_track_model(name: str, skid: bool) -> None:
    sc = _sc(name)
    run = simulate(sc)
    assert run.skid is skid
    if skid:  # the rear axle lets go after the road changed or the driver acted, not before
        assert run.max_alpha_r > ALPHA_SKID and run.t_skid is not None and run.t_skid > sc.t_event
    else:  # limit cornering on racing tyres, the patch ridden out: the rear keeps its grip
        assert run.max_alpha_r < math.radians(4.0)
    if sc.kind == "high_grip_limit":  # at the limit: over half the grip of a high-grip road
        assert np.max(np.abs(run.truth.a_y)) > 0.5 * sc.mu0 * G > 0.5 * 1.1 * G


@pytest.mark.parametrize("name, skid", [("high_grip_limit_mu1.8", False), ("high_grip_lift_off_mu1.5", False),
                                        ("ice_patch_bend_long", True)])
def test_the_new_families_on_the_multi_body_model(name: str, skid: bool) -> None:
    """The lift-off on μ 1.5 slides the single-track car's rear, not the multi-body car's (its load
    transfer): the label is the truth's on each simulator. High-grip runs stay inside the model: no
    front wheel spun up by an unloaded tyre before the run's skid (or end)."""
    from skid_monitor.sim.multibody import simulate_mb

    run = simulate_mb(_sc(name))
    assert run.skid is skid and (run.max_alpha_r > ALPHA_SKID) is skid
    assert math.isnan(run.notes["t_front_overspeed"])


# ----------------------------------------------------------------------------------------------------
# The friction estimate's metrics, on a constructed drive: μ 1.0, then 0.5 from t = 5 s (0.1 s edge);
# |a| = 6 m/s² (0.61·μg on the dry road) from 1 to 3 s, nothing from 3 to 6 s, 4 m/s² (0.82·μg on
# the wet) from 6 to 9 s.

DT = 0.01
T_GRID = np.round(np.arange(0.0, 10.0 + DT / 2, DT), 6)
MU = np.interp(T_GRID, [0.0, 5.0, 5.1, 10.0], [1.0, 1.0, 0.5, 0.5])
A = np.where((T_GRID >= 1.0) & (T_GRID < 3.0), 6.0, 0.0) + np.where((T_GRID >= 6.0) & (T_GRID < 9.0), 4.0, 0.0)


def test_excitations_and_mu_steps_on_a_constructed_drive() -> None:
    assert excitations(T_GRID, A, MU) == [(1.0, pytest.approx(2.99)), (6.0, pytest.approx(8.99))]
    short = np.where((T_GRID >= 1.0) & (T_GRID < 1.0 + EXCITE_HOLD - 0.02), 6.0, 0.0)  # 0.48 s: too short
    assert excitations(T_GRID, short, MU) == []
    weak = np.where(T_GRID >= 1.0, 0.45 * 1.0 * G, 0.0)  # below half of μg on the dry road
    (start, end), = excitations(T_GRID, weak, MU)  # only once the road turns wet
    assert 5.0 < start < 5.1 and end == 10.0
    assert mu_steps(T_GRID, MU) == [(5.0, pytest.approx(5.1))]
    assert mu_steps(T_GRID, np.where(T_GRID > 5.0, 1.05, 1.0)) == []  # 0.05: no μ step


def test_friction_score_on_known_phi_series() -> None:
    """φ: 0.8 (the prior) until 1.6 s, then 0.95; after the step 0.95 until 7.2 s, then 0.55.
    σ: 0.12. So 1 s into the first excitation the error is 0.05, into the second 0.45; the step is
    followed 1.2 s after its next excitation (6.0 s) starts; within 2σ: the first excitation's cycles
    (errors 0.2, then 0.05) and the second's from 7.2 s on (0.45 before)."""
    tc = np.round(np.arange(0.0, 10.0 + 1e-9, 0.02), 6)  # the monitor's 50 Hz cycles
    phi = np.where(tc < 1.6, 0.8, 0.95)
    phi = np.where(tc >= 7.2, 0.55, phi)
    sd = np.full(tc.size, 0.12)
    f = friction_score(tc, phi, sd, T_GRID, A, MU)
    assert f.err_1s == pytest.approx((0.05, 0.45))
    assert f.follow == pytest.approx((1.2,))
    inside = ((tc >= 1.0) & (tc <= 2.99)) | ((tc >= 6.0) & (tc <= 8.99))
    good = ((tc >= 1.0) & (tc <= 2.99)) | ((tc >= 7.2) & (tc <= 8.99))
    assert (f.excited, f.covered) == (int(inside.sum()), int(good.sum()))
    # no σ reported: nothing is covered; a φ that never comes within 0.1 of the new μ: never followed
    never = friction_score(tc, np.where(tc < 1.6, 0.8, 0.95), np.full(tc.size, np.nan), T_GRID, A, MU)
    assert never.covered == 0 and never.follow == (math.inf,)
    # a patch of 0.9 s (μ 0.5 from 5.1 to 6.0 s), the tyres excited all along: the step onto the patch
    # is not scored (its μ lasts < 1.5 s), for any φ; the step off it is, followed or not
    patch = np.interp(T_GRID, [0.0, 5.0, 5.1, 6.0, 6.1, 10.0], [1.0, 1.0, 0.5, 0.5, 1.0, 1.0])
    busy = np.full(T_GRID.size, 6.0)
    assert len(mu_steps(T_GRID, patch)) == 2
    exact = friction_score(tc, np.interp(tc, T_GRID, patch), sd, T_GRID, busy, patch)
    stuck = friction_score(tc, np.full(tc.size, 0.8), sd, T_GRID, busy, patch)
    assert (exact.follow, stuck.follow) == ((0.0,), (math.inf,))


def _cycle(t: float, phi: float, phi_std: float) -> CycleResult:
    return CycleResult(t=t, v_x=15.0, omega_z=0.0, slip_ratio=0.0, front_slip_angle=0.0, rear_slip_angle=0.0,
                       sideslip_angle=0.0, phi=phi, epsilon_z=0.0, v_xstab=math.inf, raw_risk=False,
                       skid_risk=False, phi_std=phi_std)


def test_evaluate_run_scores_the_phi_of_the_cycles_against_the_truth_mu() -> None:
    """A stand-in monitor reporting φ = the true μ + 0.05 (σ 0.03) on the dry → wet bend: every error
    1 s into an excitation is 0.05, every excited cycle within 2σ, the μ step followed at once; the
    report marks those targets met and misses them for φ = μ + 0.15."""
    run = simulate(_sc("road_change_bend_1_0.7"))
    T = run.truth

    def oracle(offset: float):
        def runner(samples: list, params: Mapping[str, Any]) -> list[CycleResult]:
            return [_cycle(float(t), float(m) + offset, 0.03) for t, m in zip(T.t, T.mu, strict=True)]
        return runner

    good = evaluate_run(run, runner=oracle(0.05), phi_known=False)
    f = good.friction
    assert f.err_1s and f.err_1s == pytest.approx((0.05,) * len(f.err_1s))
    assert f.excited > 300 and f.covered == f.excited
    assert f.follow == pytest.approx((0.0,))  # the bend's excitation goes on over the step
    met = {name: ok for name, _, ok in Report([good]).friction_targets()}
    assert all(met.values()), met
    bad = evaluate_run(run, runner=oracle(0.15), phi_known=False)
    assert bad.friction.covered == 0 and bad.friction.follow == (math.inf,)
    met = {name.split(",")[0]: ok for name, _, ok in Report([bad]).friction_targets()}
    assert not met[f"φ error ≤ 0.1 {PHI_ERR_AT:g} s into an excitation"]
    assert not met["truth within φ ± 2σ"] and not met["after a μ step"]


def _skid(lead: float | None, ref: float, phi: str = "unknown") -> RunResult:
    t_skid = 5.0
    return RunResult(name="x", kind="k", skid=True, t_event=3.0, t_beta5=None, max_beta=0.1,
                     flag_monitor=None if lead is None else t_skid - lead, flag_baseline=None, share_monitor=0.0,
                     share_baseline=0.0, pre_event_monitor=False, pre_event_baseline=False, t_skid=t_skid,
                     t_evidence=t_skid - ref, phi=phi)


def test_lead_share_of_the_reference_lead() -> None:
    runs = [_skid(0.46, 0.5), _skid(0.2, 0.5), _skid(0.5, 0.5)]
    assert [r.lead_share() for r in runs] == pytest.approx([0.92, 0.4, 1.0])
    assert _skid(None, 0.5).lead_share() == -math.inf  # a missed skid
    met = {name: (val, ok) for name, val, ok in Report(runs).friction_targets()}
    assert met["lead ≥ 90 % of the reference lead, median"] == ("92 %", True)
    assert met["lead ≥ 50 % of the reference lead, every skid"] == ("40 %", False)
    told = [_skid(x, 0.5, phi="known") for x in (0.5, 0.5, 0.5)]
    assert Report(runs + told).lead_drop() == pytest.approx(0.04)  # median 0.5 told, 0.46 unknown
    row = next(r for r in Report(runs + told).summary_rows()[1] if r[0] == "median lead below the φ-told one")
    assert row[1:3] == ["", "40 ms MISS"]  # in the φ-unknown column: 40 ms > 30 ms
