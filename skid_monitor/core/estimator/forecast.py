"""The rear slip angle the filter's own tyre model reaches a short time ahead (the gate's forecast).

From the present state (v_x, v_y, r) the single-track model of the filter (``TyreModel``) is
integrated without the IMU: v_y' = (F_yf·cos δ + F_yr)/m + e_y − r·v_x,
r' = (a·F_yf·cos δ − b·F_yr)/I_z, v_x and the road-wheel angle δ held, in explicit Euler steps.
e_y, held over the horizon, is what the measured lateral acceleration says beyond the model's
present forces: the car is not the model (its load transfer in roll, four tyres, a tyre fit that is
not exact), and without e_y the model's own steady state, not the car's, is where the forecast
heads — a car understeering at the limit whose rear holds 1.4° in a held bend was forecast at 4°
(multi-body simulator, the filter's default tyre). The drive or brake force moves load between the
axles (a_x·h/g over the wheelbase's share), which the static model does not see: on a lift-off or
under braking the rear axle loses grip before its slip angle shows it. Each axle's force scales with
its load at an unchanged shape factor B (cornering stiffness ∝ load).
"""

from __future__ import annotations

import math

from skid_monitor.core.estimator.tyre import TyreModel
from skid_monitor.core.kinematics import axle_loads, rear_slip_angle

FORECAST_STEP = 0.02  # s, Euler step of the forecast (the front axle's slip relaxes over ≈ 0.1 s)
MIN_LOAD_SHARE = 0.1  # an axle keeps at least this share of its static load under load transfer


def load_shares(a_x: float, cg_height: float, a: float, b: float, gravity: float) -> tuple[float, float]:
    """The front and rear axle loads as shares of their static ones (-) at the longitudinal
    acceleration ``a_x`` (m/s², + forwards), CG height ``cg_height`` and CG to axle ``a``, ``b`` (m):
    (g·b − a_x·h)/(g·b) and (g·a + a_x·h)/(g·a) (``kinematics.axle_loads``), each at least
    MIN_LOAD_SHARE."""
    front, rear = axle_loads(a_x, cg_height, a, b, gravity)
    front /= gravity * b
    rear /= gravity * a
    return (front if front > MIN_LOAD_SHARE else MIN_LOAD_SHARE,
            rear if rear > MIN_LOAD_SHARE else MIN_LOAD_SHARE)


def rear_angle_ahead(tyres: TyreModel, mass: float, i_z: float, state: tuple[float, float, float],
                     delta: float, mu: float, capacity: float, loads: tuple[float, float],
                     horizon: float, sign: float, offset: float = 0.0, step: float = FORECAST_STEP,
                     present: tuple[float, float] | None = None) -> float:
    """The largest rear slip angle −sign·atan((v_y − b·r)/v_x) (rad) within ``horizon`` s, the present
    one included.

    ``state``: (v_x, v_y, r) in m/s, m/s, rad/s, v_x > 0; ``delta``: road-wheel angle (rad, held);
    ``mu``: grip (-); ``capacity``: the driven axle's share of its peak (``drive_capacity``);
    ``loads``: the axle loads' shares (``load_shares``); ``mass`` (kg), ``i_z`` (kg·m²);
    ``sign``: +1 in a left turn (r ≥ 0), −1 in a right one, so that the result is > 0 while the rear
    axle slides outwards (MODEL.md's δ2); ``offset``: (m/s²) added to v_y' in every step, the lateral
    acceleration the car has now beyond the model's; ``step`` (s); ``present``: the axle forces (N, at
    the static loads) at ``state``, where the caller has them already.
    """
    vx, vy, r = state
    a, b = tyres.a, tyres.b
    load_f = loads[0] * math.cos(delta)
    load_r = loads[1]
    lateral, peaks = tyres.lateral, tyres.peaks(mu, capacity)
    if not i_z > 0.0:  # a yaw radius so small that m·i_z² underflows: no yaw dynamics to run ahead
        return rear_slip_angle(vx, vy, r, b, sign)
    # v_x is held, so the largest slip angle is where the rear axle's outward lateral velocity
    # −sign·(v_y − b·r) is largest (the angle rises with it): the angle is taken once, at that step
    worst, vy_w, r_w = -sign * (vy - b * r), vy, r
    for k in range(max(1, round(horizon / step))):
        if k == 0 and present is not None:
            f_front, f_rear = present
        else:
            f_front, f_rear = lateral(vx, vy, r, delta, peaks)
        f_front *= load_f
        f_rear *= load_r
        vy += step * ((f_front + f_rear) / mass + offset - r * vx)
        r += step * (a * f_front - b * f_rear) / i_z
        outward = -sign * (vy - b * r)
        if outward > worst:
            worst, vy_w, r_w = outward, vy, r
    return rear_slip_angle(vx, vy_w, r_w, b, sign)
