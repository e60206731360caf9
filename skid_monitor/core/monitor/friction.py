"""The grip coefficient φ in use: the road's, or the friction the sliding rear axle uses (pure)."""

from __future__ import annotations

import math

from skid_monitor.core.monitor.config import MonitorConfig
from skid_monitor.core.monitor.gate import GATE_KEEP

MU_USED_MIN = 1e-3  # the friction in use below this is no measurement of the road
_NAN = math.nan
_hypot = math.hypot


def phi_from_sliding(phi: float, angle: float, flagged: bool, acceleration: tuple[float, float] | None,
                     mu: float, t_mu: float | None, t: float, cfg: MonitorConfig) -> tuple[float, float]:
    """(φ in use, friction in use) at ``t`` (s) with monitor.phi_from_sliding (eq. 21).

    The friction in use is the rear axle's force over its load from the accelerometer
    ``acceleration`` = (a_x, a_y) in m/s² as the filter uses it (None: not fresh),
    hypot(a_x·L, a_y·a) / (g·a + a_x·h), low-passed over ``phi_sliding_tau`` from ``mu`` (seen at
    ``t_mu``; None: never); nan without a measurement or braking hard (load below a tenth of the
    static one: not eq. (21)'s traction case). It replaces ``phi`` when it is below it (and ≥
    MU_USED_MIN) and the rear slip angle ``angle`` (rad; the monitor hands the gate's looked-ahead
    value, ≥ 0) is beyond
    max(gate_slip_angle, gate_peak_share · α_peak(μ)) — the axle is at the top of its tyre curve on a
    road of that grip — or, ``flagged``, beyond GATE_KEEP of that.
    """
    u = _NAN
    if acceleration is not None:
        ax, ay = acceleration
        v = cfg.vehicle
        ga = v.gravity * v.a
        load = ga + ax * v.cg_height
        if load > 0.1 * ga:
            u = _hypot(ax * v.wheelbase, ay * v.a) / load
    if u != u:
        return phi, _NAN
    if t_mu is None or not t > t_mu:
        mu = u
    else:
        dt = t - t_mu
        mu = mu + dt / (dt + cfg.phi_sliding_tau) * (u - mu)
    if not (MU_USED_MIN <= mu < phi):  # not more slippery than φ, or no force used at all
        return phi, mu
    limit = cfg.peak_slip_per_mu * mu
    if limit < cfg.gate_slip_angle:
        limit = cfg.gate_slip_angle
    if angle > limit or (flagged and angle > GATE_KEEP * limit):
        return mu, mu
    return phi, mu
