"""The monitor pipeline: samples in, one CycleResult per cycle out (contract: docs/ARCHITECTURE.md).

Per cycle ``t``: the buffered samples stamped ≤ t go through the estimator in time order; the
state at the newest consumed sample gives V = v_x, ω_z = r, S_x = 1 − V / V_circ (V_circ = r_d ·
mean rear wheel speed, eq. 3), δ1 = −s·atan((v_y + a·r)/v_x) and δ2 = −s·atan((v_y − b·r)/v_x)
(s = sign ω_z, +1 at 0). The φ in use is decided once (``friction``) and handed to the estimator;
the model gives ε_z (eq. 23) and V_Xstab, ``raw_risk = V > V_Xstab``; the gate (``gate``) and
the hysteresis (``hysteresis``) make the published flag; ``status`` says which case the cycle is.

Modules: ``config`` (MonitorConfig), ``inputs`` (plausibility limits, samples → estimator),
``friction``, ``gate``, ``hysteresis``, ``status`` (pure functions), ``pipeline`` (Monitor),
``offline`` (run_offline).
"""

from skid_monitor.core.monitor.config import MonitorConfig
from skid_monitor.core.monitor.offline import OFFLINE_MAX_GAP, run_offline
from skid_monitor.core.monitor.pipeline import Monitor

__all__ = ["OFFLINE_MAX_GAP", "Monitor", "MonitorConfig", "run_offline"]
