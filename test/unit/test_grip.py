"""The road's friction learned from the drive (core/monitor/grip.py): the pure parts."""

from __future__ import annotations

import math

import pytest
from scipy.stats import truncnorm

from skid_monitor.core.monitor.grip import (
    FrictionEstimator,
    PeakSlip,
    slip_friction,
    truncated_normal,
)


@pytest.mark.parametrize(("mean", "std", "bound"), [(0.8, 0.4, 0.2), (0.8, 0.4, 0.8), (0.8, 0.4, 1.7),
                                                    (1.0, 0.1, 0.5), (0.3, 0.05, 0.35)])
def test_truncated_normal_is_scipys(mean, std, bound):
    ref = truncnorm((bound - mean) / std, math.inf, loc=mean, scale=std)
    m, s = truncated_normal(mean, std, bound)
    assert m == pytest.approx(ref.mean(), rel=1e-6)
    assert s == pytest.approx(ref.std(), rel=1e-4)


def test_truncated_normal_far_below_its_bound_is_the_bound_plus_a_little():
    m, s = truncated_normal(0.8, 0.05, 1.7)  # 18 σ above the belief: the bound wins
    assert 1.7 < m < 1.71 and 0.0 < s < 0.01


def _pacejka(kappa: float, d: float, k: float = 20.0, c: float = 1.65, e: float = 0.0) -> float:
    """The longitudinal magic formula written out: D·sin(C·atan(Bκ − E(Bκ − atan Bκ))), B = K/(C·D)."""
    bk = k / (c * d) * kappa
    return d * math.sin(c * math.atan(bk - e * (bk - math.atan(bk))))


@pytest.mark.parametrize("mu", [0.3, 0.5, 0.9, 1.4])
def test_the_slip_slope_reads_the_peak_of_the_curve_the_axle_is_on(mu):
    kappa = 0.8 * math.tan(math.pi / (2 * 1.65)) * 1.65 * mu / 20.0  # 80 % of the peak's slip
    z, sd = slip_friction(kappa, _pacejka(kappa, mu), 0.0, 20.0, 1.65, 0.0, 0.02, 0.002)
    assert z == pytest.approx(mu, rel=1e-3)
    assert 0.0 < sd < 0.5 * mu


def test_the_slip_slope_reads_nothing_past_the_peak_of_a_spinning_axle():
    kappa = 3.0 * math.tan(math.pi / (2 * 1.65)) * 1.65 * 0.5 / 20.0  # three times the peak's slip
    assert math.isnan(slip_friction(kappa, _pacejka(kappa, 0.5), 0.0, 20.0, 1.65, 0.0, 0.02, 0.002)[0])


def test_the_slip_slope_counts_the_side_force_in_the_friction_circle():
    kappa = 0.03
    z, _ = slip_friction(kappa, _pacejka(kappa, 0.4), 0.3, 20.0, 1.65, 0.0, 0.02, 0.002)
    assert z == pytest.approx(0.5, rel=1e-3)  # hypot(0.4, 0.3)


def test_the_slip_slope_says_nothing_in_the_linear_range_or_without_slip():
    assert math.isnan(slip_friction(0.005, 0.1, 0.0, 20.0, 1.65, 0.0, 0.02, 0.002)[0])  # below SLIP_MIN
    assert math.isnan(slip_friction(0.02, 0.45, 0.0, 20.0, 1.65, 0.0, 0.05, 0.005)[0])  # K·κ = 0.4 < force
    z, sd = slip_friction(0.015, _pacejka(0.015, 1.5), 0.0, 20.0, 1.65, 0.0, 0.05, 0.005)
    assert math.isnan(z) or sd > 0.3  # 0.3 of a μ 1.5 tyre's force: hardly bent, hardly a reading


def test_the_friction_used_without_sliding_raises_the_estimate_and_never_lowers_it():
    est = FrictionEstimator(0.8, 0.4, 30.0)
    for k in range(100):  # 1 s at 1.7 g
        est.advance(k * 0.01, 0.8, 0.4)
        est.utilise(k * 0.01, 1.7, 0.2)
    r = est.reading(0.9)
    assert r.value >= 0.99 * 1.7 / 0.9 and r.learned  # the low-pass has 1 % left after 5 τ
    for k in range(100, 200):  # then gentle driving: a bound that only ever raises
        est.advance(k * 0.01, 0.8, 0.4)
        est.utilise(k * 0.01, 0.2, 0.2)
    assert est.reading(0.9).value > 1.8


def test_without_information_the_estimate_relaxes_toward_the_prior_and_its_sigma_grows():
    est = FrictionEstimator(0.8, 0.4, 10.0)
    est.advance(0.0, 0.8, 0.4)
    for k in range(1, 50):
        est.advance(k * 0.01, 0.8, 0.4)
        est.read(0.3, 0.05, 0.01, at_peak=True)  # a slide on ice
    learned = est.reading()
    assert learned.value < 0.35 and learned.std < 0.1 and learned.learned
    est.advance(10.0, 0.8, 0.4)  # 10 s (one memory) without a reading
    mid = est.reading()
    assert 0.35 < mid.value < 0.8 and mid.std > 2 * learned.std
    est.advance(100.0, 0.8, 0.4)
    late = est.reading()
    assert late.value == pytest.approx(0.8, abs=1e-3) and late.std == pytest.approx(0.4, rel=1e-3)
    assert not late.learned


def test_a_slide_lowers_the_estimate_below_a_bound_from_an_earlier_road():
    est = FrictionEstimator(0.8, 0.4, 30.0)
    for k in range(50):
        est.advance(k * 0.01, 0.8, 0.4)
        est.utilise(k * 0.01, 0.9, 0.2)  # a dry bend at 0.9 g
    for k in range(50, 100):
        est.advance(k * 0.01, 0.8, 0.4)
        est.read(0.3, 0.05, 0.01, at_peak=True)  # then the rear slides on μ 0.3
    assert est.bound <= 0.3 and est.reading(0.9).value < 0.4


def test_the_peak_slip_angle_is_learned_from_a_steady_hold_only():
    peak = PeakSlip(0.1, 0.5)
    for k in range(40):  # 0.4 s at 0.08 rad on μ 0.5: too short
        peak.update(k * 0.01, 0.08, True, 0.5)
    assert peak.update(0.4, 0.08, False, 0.5) == 0.1  # the hold ends before hold_time
    for k in range(60):
        peak.update(1.0 + k * 0.01, 0.08, True, 0.5)
    assert peak.per_mu == pytest.approx(0.16)  # the peak per μ is at least α/μ
    for k in range(100):
        peak.update(2.0 + k * 0.01, 0.02, True, 0.5)  # a smaller hold never lowers it
    assert peak.per_mu == pytest.approx(0.16)


def test_a_value_at_the_floor_reports_how_far_the_road_may_lie_above_it():
    """Prior 0.8 ± 0.4, a car using 0.9 without sliding: the value is the floor 0.9/0.9 = 1.0 (the belief's
    cautious low side), and its σ is the belief's root-mean-square distance from that value (the Gaussian
    truncated at the bound 0.9, scipy's), so that a road of 1.5 lies within the value ± 2σ."""
    est = FrictionEstimator(0.8, 0.4, 30.0)
    for k in range(200):  # 2 s at 0.9 g: the low-pass has settled
        est.advance(k * 0.01, 0.8, 0.4)
        est.utilise(k * 0.01, 0.9, 0.2)
    r = est.reading(0.9)
    ref = truncnorm((est.bound - 0.8) / 0.4, math.inf, loc=0.8, scale=0.4)
    assert r.value == pytest.approx(est.bound / 0.9)
    assert r.std == pytest.approx(math.sqrt(ref.var() + (ref.mean() - r.value) ** 2), rel=1e-4)
    assert abs(1.5 - r.value) <= 2.0 * r.std


def test_a_reading_fed_back_from_the_estimate_moves_it_but_is_not_counted_in_its_sigma():
    """The rear side force along the filter's tyre curve (read with counted=False) moves the mean as a
    counted reading does, but the σ reported stays the prior's: the filter's slip angle is computed with
    the φ in use, so the reading is partly the estimate's own value. The source is learned either way."""
    counted, fed_back = FrictionEstimator(0.8, 0.4, 30.0), FrictionEstimator(0.8, 0.4, 30.0)
    for k in range(1, 50):  # 0.5 s of readings of 1.1 ± 0.05
        for est, c in ((counted, True), (fed_back, False)):
            est.advance(k * 0.01, 0.8, 0.4)
            est.read(1.1, 0.05, 0.01, counted=c)
    a, b = counted.reading(), fed_back.reading()
    assert a.value == pytest.approx(b.value) and b.value > 1.0  # the same mean
    assert a.std < 0.1  # counted: learned
    assert b.std == pytest.approx(0.4, rel=1e-6)  # not counted: the prior's σ
    assert a.learned and b.learned  # the drive has moved the estimate either way (the source says so)
