"""ESC-style baseline detector: measured yaw rate against the steady-state bicycle yaw rate.

r_ss = v·δ / (L·(1 + K·v²)) (K: understeer gradient, s²/m²), passed through a first-order lag ``tau``
(the car's yaw response is not instantaneous; ESC reference models do the same); the flag is raised
when |r_measured − r_ref| > max(``abs_threshold``, ``rel_threshold``·|r_ref|) for ``persistence`` s.
Speed v is the mean front (undriven) wheel speed times the wheel radius. Evaluated on a fixed grid
with the latest sample of each channel (zero-order hold), like a controller task.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from skid_monitor.core.samples import Sample, Steering, WheelSpeeds, YawRate


@dataclass(frozen=True)
class BaselineConfig:
    """Thresholds of the ESC-style detector (SI)."""

    abs_threshold: float = 0.05  # rad/s
    rel_threshold: float = 0.15  # of |r_ref|
    persistence: float = 0.05  # s the condition must hold before the flag rises
    tau: float = 0.1  # s, first-order lag of the reference yaw rate
    rate_hz: float = 100.0
    v_min: float = 3.0  # m/s, no flag below


def yaw_rate_baseline(samples: Iterable[Sample], wheelbase: float, wheel_radius: float, understeer: float = 0.0,
                      config: BaselineConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Run the detector over time-ordered samples; return (t, flag) on the ``rate_hz`` grid."""
    cfg = BaselineConfig() if config is None else config
    samples = list(samples)
    if not samples:
        return np.zeros(0), np.zeros(0, dtype=bool)
    dt = 1.0 / cfg.rate_hz
    t_end = samples[-1].t
    grid = np.arange(0.0, t_end + 1e-9, dt)
    flags = np.zeros(grid.size, dtype=bool)
    v = r = d = math.nan
    r_ref = 0.0
    above = 0.0
    j = 0
    alpha = dt / (cfg.tau + dt) if cfg.tau > 0 else 1.0
    for k, t in enumerate(grid):
        while j < len(samples) and samples[j].t <= t + 1e-12:
            s = samples[j]
            if isinstance(s, WheelSpeeds):
                v = 0.5 * (s.fl + s.fr) * wheel_radius
            elif isinstance(s, YawRate):
                r = s.r
            elif isinstance(s, Steering):
                d = s.angle
            j += 1
        if math.isnan(v) or math.isnan(r) or math.isnan(d):
            continue
        r_ss = v * d / (wheelbase * (1.0 + understeer * v * v))
        r_ref += alpha * (r_ss - r_ref)
        bad = v > cfg.v_min and abs(r - r_ref) > max(cfg.abs_threshold, cfg.rel_threshold * abs(r_ref))
        above = above + dt if bad else 0.0
        flags[k] = bad and above >= cfg.persistence - 1e-9
    return grid, flags
