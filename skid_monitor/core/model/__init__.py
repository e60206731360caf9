"""The skid model: eq. (23) of Klets and V_Xstab (SI units; ``delta1`` oriented, only |ω_z| enters).

- :class:`VehicleParams`: the vehicle (``.paper()``, ``.from_params(flat_dict)``), checked by the
  parameter table.
- :class:`StabilityModel`: eq. (23) (``evaluate``) and V_Xstab (``v_xstab``) for one vehicle, on
  floats (fast scalar path) or numpy arrays (broadcast); what the monitor holds.
- :func:`epsilon_z`, :func:`evaluate`, :func:`v_xstab`: the same as functions (docs/INTERFACE.md).

``equations`` is ``"corrected"`` (default) or ``"printed"``. Singular cases: see
:mod:`skid_monitor.core.model.equations` (ε_z is ``nan`` where D ≤ 0 and 0 at ω = 0).
"""

from skid_monitor.core.model.equations import EQUATIONS, Evaluation
from skid_monitor.core.model.search import XTOL
from skid_monitor.core.model.stability import StabilityModel, epsilon_z, evaluate, v_xstab
from skid_monitor.core.model.vehicle import PARAM_NAMES, VehicleParams

__all__ = [
    "EQUATIONS",
    "PARAM_NAMES",
    "XTOL",
    "Evaluation",
    "StabilityModel",
    "VehicleParams",
    "epsilon_z",
    "evaluate",
    "v_xstab",
]
