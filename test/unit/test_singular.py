"""The singular model (MODEL.md, "The singular rule"): where D ≤ 0 ε_z is nan, the flag is down,
and the events never carry ±inf or nan peaks as if they were values."""

from __future__ import annotations

import math

import pytest

from skid_monitor.core.model import VehicleParams
from skid_monitor.core.monitor import run_offline
from skid_monitor.core.monitor.hysteresis import flag_blocked
from skid_monitor.core.params import validate
from skid_monitor.core.result import CycleResult, Status
from skid_monitor.core.samples import Steering, WheelSpeeds, YawRate
from skid_monitor.io.events import EventTracker, format_events
from skid_monitor.model import evaluate

RD, L, A = 0.29, 2.5, 1.2


def kinematic_circle(v: float, r: float, s_x: float, t1: float = 3.0, dt: float = 0.01):
    """Steady driving on the kinematic path (the rear axle rolls along it) with drive slip ``s_x``."""
    delta = math.atan(L * r / v)
    w = v / RD
    out = []
    for k in range(round(t1 / dt) + 1):
        t = k * dt
        out += [WheelSpeeds(t, w, w, w / (1 - s_x), w / (1 - s_x)), YawRate(t, r), Steering(t, delta)]
    return out


def test_d_is_the_yaw_radius_against_a_b_plus_the_rear_axles_drift():
    """D = (i_z² − a·b) + (V/ω)(a·tan Θ_B + Ω): with the rear axle on its path (tan Θ_B = 0) and its
    reaction all longitudinal (drive slip, cos γ_B = 0, Ω = 0), D = i_z² − a·b, singular for a car
    whose yaw radius of gyration is below sqrt(a·b) (a mid-engined race car)."""
    V, w = 6.0, 0.3
    d1 = -math.atan(L * w / V)  # tan Θ_B = tan δ1 + L·ω/V = 0
    for iz in (1.0, 1.3):
        veh = VehicleParams.from_params(validate({"vehicle.yaw_radius_of_gyration": iz}))
        ev = evaluate(V, w, 0.8, 0.15, d1, veh)
        assert ev.d == pytest.approx(iz * iz - A * (L - A), abs=1e-9)
        assert ev.singular == (iz * iz < A * (L - A))
        assert math.isnan(ev.epsilon_z) == ev.singular and ev.n > 0  # N > 0: the raw risk says unstable


def test_flag_blocked_by_a_non_finite_epsilon_z():
    assert not flag_blocked(False, True, True, True, 0.5)
    assert flag_blocked(False, True, True, True, math.nan)
    assert flag_blocked(False, True, True, True, math.inf)
    assert flag_blocked(True, True, True, True, 0.5) and flag_blocked(False, False, True, True, 0.5)


@pytest.mark.parametrize("iz", [1.0, 1.3])
def test_a_singular_cycle_is_never_flagged(iz):
    """Drive slip on the kinematic path at 6 m/s: the gate (S_x > gate_slip_ratio) and the raw risk
    (N > 0) say skid; with i_z² < a·b the model is singular there and the flag stays down."""
    res = list(run_offline(kinematic_circle(6.0, 0.3, 0.15), {"vehicle.yaw_radius_of_gyration": iz}))
    late = [r for r in res if r.t > 1.0]
    assert all(r.raw_risk for r in late)
    if iz * iz < A * (L - A):
        assert all(r.status == Status.SINGULAR and math.isnan(r.epsilon_z) for r in late)
        assert not any(r.skid_risk for r in late)
    else:  # the same drive with a finite ε_z is flagged: the rule, not the drive, keeps it down
        assert all(r.status == Status.OK and r.skid_risk and math.isfinite(r.epsilon_z) for r in late)
    assert not any(r.skid_risk and not math.isfinite(r.epsilon_z) for r in res)


def _cycle(t: float, flag: bool, eps: float, vxs: float) -> CycleResult:
    return CycleResult(t=t, v_x=10.0, omega_z=0.3, slip_ratio=0.2, front_slip_angle=0.0, rear_slip_angle=0.1,
                       sideslip_angle=0.0, phi=0.8, epsilon_z=eps, v_xstab=vxs, raw_risk=flag, skid_risk=flag)


def test_event_peaks_are_over_finite_values_and_nan_without_any():
    tr = EventTracker()
    for c in (_cycle(0.0, True, math.nan, math.inf), _cycle(0.01, True, 1.5, 9.0), _cycle(0.02, True, -math.inf, 8.0),
              _cycle(0.03, False, 0.0, 20.0), _cycle(0.04, True, math.nan, math.nan)):
        tr.add(c)
    first, second = tr.events
    assert first.peak_epsilon_z == 1.5 and first.min_margin == pytest.approx(1.0)  # 10 − 9 m/s; +inf skipped
    assert math.isnan(second.peak_epsilon_z) and math.isnan(second.min_margin)  # no finite value: nan
    text = "\n".join(format_events(tr.events))
    assert "inf" not in text and "nan" not in text and "peak ε_z = n/a" in text
    assert "peak ε_z = 1.500 rad/s²" in text
