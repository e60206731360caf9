"""The grip coefficient φ in use: the road's, or the friction the sliding rear axle uses (pure)."""

from __future__ import annotations

import math

from skid_monitor.core.kinematics import axle_loads
from skid_monitor.core.monitor.config import MonitorConfig
from skid_monitor.core.monitor.gate import GATE_KEEP, sliding_threshold
from skid_monitor.core.monitor.rates import look_ahead

MU_USED_MIN = 1e-3  # the friction in use below this is no measurement of the road
_NAN = math.nan
_hypot = math.hypot


def friction_used(acceleration: tuple[float, float] | None, yaw_acc: float, steer: float,
                  cfg: MonitorConfig, braked: bool = False) -> float:
    """The friction the car shows the road has now: the larger of the two axles' friction in use,
    |F| / F_z, from their force balance (nan: no measurement).

    ``acceleration`` = (a_x, a_y) in m/s² as the filter uses it (roll leakage removed; None: not
    fresh), ``yaw_acc`` ṙ (rad/s², low-passed) and ``steer`` the road-wheel angle δ (rad).

    - The rear axle: the yaw balance gives its side force, F_yr·L = m·(a_y·a − i_z²·ṙ) (a rear axle
      letting go yaws the car up, ṙ the sign of a_y, and a_y·a/L alone would count that as rear
      grip); its longitudinal force counts only as drive, F_xr = m·a_x + F_yf·sin δ (the front
      axle's side force drags the car back by tan δ of F_yf·cos δ): eq. (23) evaluates a braked or
      coasting rear axle with S_x = 0, its reaction all side force (cos γ_B = 1), so a brake force on
      it (engine braking in a lift-off) says nothing of the side grip the model uses — unless
      ``braked``: a rear axle braked beyond gate_slip_ratio (the gate's brake slip) is at its
      longitudinal limit, its force mostly brake force, and its side force alone would read a road
      far more slippery than the one it brakes on; then |F_xr| counts. Load F_zr = m·(g·a + a_x·h)/L.
    - The front axle, side force only: F_yf·cos δ = m·(a_y·b + i_z²·ṙ)/L on F_zf = m·(g·b − a_x·h)/L.
      Both axles are on the same road, so what the front uses is a lower bound of μ, and a rear
      axle using less than that is not at the road's limit (at a steering reversal the rear side
      force passes through zero while the front carries the yaw).

    nan braking hard (the rear load below a tenth of the static one: not eq. (21)'s traction case);
    0 while the accelerometer reads less than MU_USED_MIN·g (no force measured: a stuck signal, whose
    ṙ alone would split a side force that is not there between the axles).
    """
    if acceleration is None:
        return _NAN
    ax, ay = acceleration
    v = cfg.vehicle
    g, a, h, L = v.gravity, v.a, v.cg_height, v.wheelbase
    b = L - a
    load_f, load = axle_loads(ax, h, a, b, g)  # F_zf·L/m, F_zr·L/m
    ga = g * a
    if not load > 0.1 * ga:
        return _NAN
    if _hypot(ax, ay) < MU_USED_MIN * g:  # no force measured at all (a stuck accelerometer): ṙ alone is none
        return 0.0
    inertia = v.yaw_radius_of_gyration ** 2 * yaw_acc  # I_z·ṙ / m, m²/s²
    side = ay * a - inertia  # F_yr·L / m
    front = ay * b + inertia  # F_yf·cos δ·L / m
    drive = ax * L + math.tan(steer) * front  # F_xr·L / m
    if drive < 0.0 and not braked:
        drive = 0.0
    rear = _hypot(drive, side) / load
    if load_f > 0.0:
        c = math.cos(steer)
        mu_f = abs(front) / (load_f * c) if c > 0.1 else _NAN
        if mu_f > rear:
            return mu_f
    return rear


def phi_from_sliding(phi: float, angle: float, flagged: bool, acceleration: tuple[float, float] | None,
                     mu: float, t_mu: float | None, t: float, cfg: MonitorConfig, yaw_acc: float = 0.0,
                     steer: float = 0.0, rate: float = 0.0, braked: bool = False, *, used: float | None = None,
                     per_mu: float | None = None, gaining: bool = False) -> tuple[float, float]:
    """(φ in use, friction in use) at ``t`` (s) with monitor.phi_from_sliding (eq. 21).

    The friction in use is ``friction_used`` (the larger of the axles' force over load) of the
    accelerometer ``acceleration`` (a_x, a_y in m/s² as the filter uses it; None: not fresh), the
    yaw acceleration ``yaw_acc`` (rad/s²) and the road-wheel angle ``steer`` (rad), low-passed over
    ``phi_sliding_tau`` from ``mu`` (seen at ``t_mu``; None: never; ``braked``: the rear axle is
    braked beyond gate_slip_ratio, its brake force counts); nan without a measurement or braking
    hard (not eq. (21)'s traction case). It replaces ``phi`` when it is below it (and ≥
    MU_USED_MIN) and the rear slip angle ``angle`` (rad, ≥ 0, the gate's present one), looked ahead
    by ``gate_lead_time`` along its low-passed ``rate`` (rad/s), is beyond
    limit = max(gate_slip_angle, gate_peak_share · α_peak(μ)), at most gate_slip_angle_max — the
    axle is, or within the gate's look-ahead will be, at the top of its tyre curve on a road of that
    grip, unless it is ``gaining``: its force still grows with its slip angle (the pipeline's
    _gaining), which at the top of the curve it does not — or, ``flagged``, beyond GATE_KEEP of that.

    The look-ahead starts once the angle is past GATE_KEEP of that limit, the curve of the friction
    measured, not of ``phi`` (a φ left at 0.8 on a μ 0.4 road would hold it back until half the
    μ 0.8 curve, later than the road's own top), and not below gate_slip_angle (under it the
    estimate's noise and the hand-over from the kinematic model at estimator.model_speed make rates
    that are no slide) — but never later than GATE_KEEP of φ's own threshold, which wins where the
    two meet (a slippery road told as such).

    ``used``: friction_used already computed this cycle (None: computed here); ``per_mu``: the
    learned peak slip angle per μ (sliding_threshold; None: the tyre model's).
    """
    u = friction_used(acceleration, yaw_acc, steer, cfg, braked) if used is None else used
    if u != u:
        return phi, _NAN
    if t_mu is None or not t > t_mu:
        mu = u
    else:
        dt = t - t_mu
        mu = mu + dt / (dt + cfg.phi_sliding_tau) * (u - mu)
    if not (MU_USED_MIN <= mu < phi):  # not more slippery than φ, or no force used at all
        return phi, mu
    floor = cfg.gate_slip_angle
    limit = sliding_threshold(mu, cfg, per_mu)
    keep = GATE_KEEP * limit
    onset = keep if keep > floor else floor
    own = GATE_KEEP * sliding_threshold(phi, cfg, per_mu)  # of φ's own threshold
    if own < onset:
        onset = own
    ahead = look_ahead(angle, rate, cfg.gate_lead_time) if angle > onset else angle
    if (ahead > limit and not gaining) or (flagged and ahead > keep):
        return mu, mu
    return phi, mu


def rear_utilisation(acceleration: tuple[float, float], yaw_acc: float, steer: float,
                     cfg: MonitorConfig) -> tuple[float, float]:
    """(longitudinal, side) force per load of the rear axle (-) from the accelerometer (a_x, a_y in
    m/s²), ṙ ``yaw_acc`` (rad/s²) and δ ``steer`` (rad), the balance of ``friction_used``: F_xr =
    m·a_x + F_yf·sin δ (signed: < 0 braking), F_yr·L = m·(a_y·a − i_z²·ṙ), over F_zr; nan braking hard."""
    ax, ay = acceleration
    v = cfg.vehicle
    a, h, L = v.a, v.cg_height, v.wheelbase
    load = axle_loads(ax, h, a, L - a, v.gravity)[1]
    if not load > 0.1 * v.gravity * a:
        return _NAN, _NAN
    inertia = v.yaw_radius_of_gyration ** 2 * yaw_acc
    front = ay * (L - a) + inertia
    return (ax * L + math.tan(steer) * front) / load, (ay * a - inertia) / load
