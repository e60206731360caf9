"""The road's friction learned from simulated drives, φ never told (the parameter left at its default)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skid_monitor.core.monitor import run_offline
from skid_monitor.core.params import PARAMS
from skid_monitor.core.result import PhiSource
from skid_monitor.core.samples import RoadFriction
from skid_monitor.sim.scenarios import catalogue, power_oversteer, racing_line, simulate_with

PHI_DEFAULT = float(next(p.default for p in PARAMS if p.name == "phi"))  # type: ignore[arg-type]


def _drive(run, **params):
    """The monitor over ``run`` with φ left at its default and no road_friction (the φ-unknown pass)."""
    samples = [s for s in run.samples if not isinstance(s, RoadFriction)]
    return list(run_offline(samples, {**run.vehicle, **params}))


@pytest.fixture(scope="module")
def racing():
    """Esses at 0.9 g on μ 1.3 (true |α_r| ≤ 3.8°: no skid): a grippy road the monitor is not told."""
    run = simulate_with("std", racing_line(1.3, 0.9), seed=1)
    assert not run.skid and run.max_alpha_r < np.radians(4.0)
    return run


def test_limit_cornering_on_a_grippy_road_raises_the_learned_friction_and_stays_quiet(racing):
    res = _drive(racing)
    assert not any(r.skid_risk for r in res)  # φ left at 0.8 flagged this road's limit cornering
    t = np.array([r.t for r in res])
    phi = np.array([r.phi for r in res])
    bends = (t > 3.0) & (t < 10.0)
    assert phi[bends].min() > 1.05  # the car uses about 1.05 without sliding: the road has at least that
    assert all(r.phi_source == PhiSource.LEARNED for r, b in zip(res, bends, strict=True) if b)
    assert np.all(phi[bends] <= 1.3 + 2 * np.array([r.phi_std for r in res])[bends])  # truth within 2σ


def test_a_rear_axle_still_gaining_grip_at_4_degrees_is_not_at_the_top_of_its_curve():
    """A bend at 0.9 of μ 1.5 (true |α_r| up to 4.1°, no skid), φ left at 0.8: at the turn-in the rear
    slip angle looked ahead passes 5°, which reads as the top of a μ 1.1 tyre's curve, but the friction
    the axle uses still grows with it. The φ in use is not lowered to it and the flag stays down."""
    from skid_monitor.sim.simulator import G, standard_steady_bend

    v = 20.0
    run = simulate_with("std", standard_steady_bend(mu=1.5, v=v, radius=v * v / (0.9 * 1.5 * G)), seed=1)
    assert not run.skid and run.max_alpha_r < np.radians(4.5)
    res = _drive(run)
    assert not any(r.skid_risk for r in res)
    assert min(r.phi for r in res if r.t > 3.0) > 1.2  # the car uses about 1.3 without sliding


def test_a_rear_slide_on_a_slippery_road_lowers_it_and_is_flagged_before_the_skid():
    run = simulate_with("std", power_oversteer(0.5), seed=1)
    res = _drive(run)
    t_flag = next(r.t for r in res if r.skid_risk)
    assert run.t_skid is not None and t_flag < run.t_skid - 0.1
    after = [r for r in res if t_flag + 0.2 <= r.t <= t_flag + 1.5]
    assert max(r.phi for r in after) < 0.6  # the sliding rear axle says μ 0.5, not the prior 0.8
    assert all(r.phi_source == PhiSource.LEARNED for r in after)
    assert all(abs(r.phi - 0.5) <= max(0.1, 2 * r.phi_std) for r in after)


def test_the_source_goes_told_then_learned_then_back_to_the_prior(racing):
    """road_friction for the first 2 s (told), then the bends (learned), then 1 s straight with a short
    memory (0.5 s, shorter than the gaps between the bends: the dips between them are flagged, as with φ
    left at the prior; the default is 30 s): nothing to learn from, the estimate relaxes to the prior and
    its σ grows back."""
    run = replace(racing, scenario=replace(racing.scenario, friction_topic=True))
    run = run.reseeded(1)
    samples = [s for s in run.samples if not isinstance(s, RoadFriction) or s.t < 2.0]
    assert any(isinstance(s, RoadFriction) for s in samples)
    res = list(run_offline(samples, {**run.vehicle, "friction.memory": 0.5}))
    at = {round(r.t, 2): r for r in res}
    assert at[1.5].phi_source == PhiSource.TOLD and at[1.5].phi == pytest.approx(1.3) and at[1.5].phi_std == 0.0
    assert at[9.0].phi_source == PhiSource.LEARNED and at[9.0].phi > 1.05  # the third bend
    end = res[-1]  # straight since 10.5 s: two memories later
    assert end.t > 11.4 and end.phi_source == PhiSource.PRIOR
    assert end.phi == pytest.approx(PHI_DEFAULT, abs=0.05)
    assert end.phi_std == pytest.approx(0.5 * PHI_DEFAULT, rel=0.05)  # estimator.friction_prior_std · φ
    # learned, and the road within its 2σ; that σ is not below the prior's here: in a steady bend what
    # raises the estimate above the bound is the side force along the filter's own tyre curve, whose
    # slip angle the filter computes with the φ in use (not counted in σ: grip.FrictionEstimator.read)
    assert abs(at[9.0].phi - 1.3) <= 2.0 * at[9.0].phi_std <= 2.0 * end.phi_std * 1.001


REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "toyota_rav4_2020_city_drive.log"


def test_the_real_rav4_city_drive_keeps_the_learned_friction_sane_and_the_monitor_quiet():
    """115 s of city driving, φ left at its default: the estimate stays within [prior − 2σ₀, 1.2]."""
    if not REAL.is_file():
        pytest.skip("the real RAV4 log is not present")
    from skid_monitor.can.config import resolve
    from skid_monitor.can.offline import process_log

    run = process_log(REAL, resolve(profile="toyota"))
    phi = np.array([r.phi for r in run.results])
    assert len(phi) > 11000 and not run.events and not any(r.skid_risk for r in run.results)
    prior_std = 0.5 * PHI_DEFAULT  # estimator.friction_prior_std · φ
    assert phi.min() >= PHI_DEFAULT - 2 * prior_std and phi.max() <= 1.2
    assert phi.min() >= 0.5 * PHI_DEFAULT  # (prior − 2σ₀ is 0) a dry city road read as ice is a misreading
    assert all(r.phi_source in (PhiSource.LEARNED, PhiSource.PRIOR) for r in run.results)


def test_limit_cornering_on_mu_1_5_keeps_the_road_within_the_reported_2_sigma():
    """A bend at 0.86 g on μ 1.5 (the catalogue's high_grip_limit_mu1.5), φ never told: the estimate
    rises from the prior to what the car uses (about 1.0–1.15) and cannot tell 1.5 from that, so its
    σ must say so: the road within φ ± 2σ on at least 90 % of the bend's cycles (with the rear side
    force along the filter's own tyre curve counted as information, σ fell to 0.1 and covered none)."""
    sc = next(s for s in catalogue() if s.name == "high_grip_limit_mu1.5")
    res = _drive(simulate_with("std", sc, seed=1))
    t = np.array([r.t for r in res])
    phi, std = np.array([r.phi for r in res]), np.array([r.phi_std for r in res])
    bend = (t > 2.0) & (t < 6.5)
    assert phi[bend].min() > 0.9 and not any(r.skid_risk for r in res)
    assert np.mean(np.abs(1.5 - phi[bend]) <= 2.0 * std[bend]) >= 0.9
