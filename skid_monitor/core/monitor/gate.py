"""The rear-sliding gate (pure functions): eq. (23) assumes the rear axle slides at the friction
limit (eq. 21), so with ``monitor.gate = rear_sliding`` the raw risk counts only while it does."""

from __future__ import annotations

from skid_monitor.core.estimator.tyre import peak_slip_angle
from skid_monitor.core.monitor.config import MonitorConfig

RATE_TAU = 0.05  # s, low-pass time constant of the rear slip angle's rate (look-ahead)
GATE_KEEP = 0.5  # once up, the flag holds while the gate holds at this share of its thresholds


def slip_angle_rate(rate: float, angle0: float, t0: float | None, t: float, angle: float) -> float:
    """The low-passed rate (rad/s, over RATE_TAU) of the |rear slip angle| after seeing ``angle`` (rad)
    at ``t`` (s), from ``rate`` when it was ``angle0`` at ``t0`` (None: never seen)."""
    if t0 is not None and t > t0:
        dt = t - t0
        k = dt / (dt + RATE_TAU)
        return rate + k * ((angle - angle0) / dt - rate)
    return rate


def sliding_threshold(phi: float, cfg: MonitorConfig) -> float:
    """Rear slip angle (rad) above which the axle slides at grip ``phi``:
    max(gate_slip_angle, gate_peak_share · α_peak(phi)), α_peak the tyre curve's peak slip angle."""
    angle = cfg.gate_slip_angle
    share = cfg.gate_peak_share
    if share > 0.0:
        est = cfg.estimator
        angle = max(angle, share * peak_slip_angle(phi, est.shape, est.c_norm))
    return angle


def rear_sliding(angle: float, rate: float, s_x: float, threshold: float, cfg: MonitorConfig) -> tuple[bool, bool]:
    """(sliding, still sliding) of the rear axle.

    Sliding: the slip angle looked ahead by ``gate_lead_time`` s along its rate, ``angle`` +
    lead·max(``rate``, 0) (rad, rad/s), above ``threshold`` (sliding_threshold), or the drive slip
    ``s_x`` above ``gate_slip_ratio``. Still sliding (what holds a raised flag): the present
    ``angle`` or ``s_x`` above GATE_KEEP of those thresholds.
    """
    ratio = cfg.gate_slip_ratio
    return (angle + cfg.gate_lead_time * max(rate, 0.0) > threshold or s_x > ratio,
            angle > GATE_KEEP * threshold or s_x > GATE_KEEP * ratio)
