"""The skid model: eq. (23) of Klets and V_Xstab, exactly as shared/docs/MODEL.md fixes them.

Public API (SI units; ``delta1`` already oriented, only |omega_z| enters):

- :class:`VehicleParams` (``.paper()``, ``.from_params(flat_dict)``)
- :func:`epsilon_z`, :func:`evaluate`, :func:`numerator`, :func:`v_xstab`: vectorised over numpy
  arrays with broadcasting; scalar inputs give Python floats (and take a pure-``math`` path).
- :class:`StabilitySolver` / :func:`solver`: constants cached, the monitor's per-cycle scalar path.

``equations`` is ``"corrected"`` (default) or ``"printed"``. Singular cases: see
:mod:`skid_monitor.core.model.equations` (ε_z is ``nan`` where D ≤ 0 and 0 at ω = 0).
"""

from __future__ import annotations

import numpy as np

from skid_monitor.core.model.equations import EQUATIONS, Constants, Evaluation, evaluate_vec, numerator_vec, prepare
from skid_monitor.core.model.stability import XTOL, StabilitySolver, solver, v_xstab_vec
from skid_monitor.core.model.vehicle import PARAM_NAMES, VehicleParams

__all__ = [
    "EQUATIONS", "PARAM_NAMES", "XTOL", "Evaluation", "StabilitySolver", "VehicleParams", "epsilon_z",
    "evaluate", "numerator", "solver", "v_xstab", "v_xstab_scalar",
]


def _scalar(*xs) -> bool:
    return all(isinstance(x, (float, int)) or np.ndim(x) == 0 for x in xs)


_PAPER = VehicleParams.paper()


def _params(params: VehicleParams | None) -> VehicleParams:
    return _PAPER if params is None else params


def evaluate(v, omega_z, phi, s_x, delta1, params: VehicleParams | None = None,
             equations: str = "corrected") -> Evaluation:
    """Eq. (23): ``Evaluation(n, d, epsilon_z, singular)``; N (m²/s²), D (m²), ε_z (rad/s²), D ≤ 0."""
    p = _params(params)
    if _scalar(v, omega_z, phi, s_x, delta1):
        return solver(p, equations).evaluate(float(v), float(omega_z), float(phi), float(s_x), float(delta1))
    return evaluate_vec(Constants(p, equations), v, omega_z, phi, s_x, delta1)


def epsilon_z(v, omega_z, phi, s_x, delta1, params: VehicleParams | None = None,
              equations: str = "corrected"):
    """ε_z = dω_z/dt of eq. (23), rad/s²; ``nan`` where D ≤ 0, 0 at ω_z = 0."""
    return evaluate(v, omega_z, phi, s_x, delta1, params, equations).epsilon_z


def numerator(v, omega_z, phi, s_x, delta1, params: VehicleParams | None = None,
              equations: str = "corrected"):
    """N of eq. (23) (m²/s²); N ≤ 0 means a skid that starts now damps out by itself."""
    p = _params(params)
    if _scalar(v, omega_z, phi, s_x, delta1):
        return solver(p, equations).numerator(float(v), float(omega_z), float(phi), float(s_x), float(delta1))
    w, ph, s, t1 = prepare(omega_z, phi, s_x, delta1)
    out = numerator_vec(Constants(p, equations), np.asarray(v, dtype=float), w, ph, s, t1)
    return np.broadcast_to(out, np.broadcast_shapes(*(np.shape(x) for x in (v, omega_z, phi, s_x, delta1))))


def v_xstab(omega_z, phi, s_x, delta1, params: VehicleParams | None = None, equations: str = "corrected",
            v_lo: float = 0.1, v_hi: float = 100.0):
    """V_Xstab, m/s: the smallest V in [v_lo, v_hi] where N turns positive (v_lo if N > 0 there,
    +inf if never; nan for non-finite input). Resolution ``XTOL`` (10 µm/s)."""
    p = _params(params)
    if _scalar(omega_z, phi, s_x, delta1):
        return solver(p, equations, float(v_lo), float(v_hi)).v_xstab(
            float(omega_z), float(phi), float(s_x), float(delta1))
    return v_xstab_vec(Constants(p, equations), omega_z, phi, s_x, delta1, v_lo, v_hi)


def v_xstab_scalar(omega_z: float, phi: float, s_x: float, delta1: float,
                   params: VehicleParams | None = None, equations: str = "corrected",
                   v_lo: float = 0.1, v_hi: float = 100.0) -> float:
    """Scalar V_Xstab (floats only, cached solver); for tight loops hold a StabilitySolver instead."""
    return solver(_params(params), equations, v_lo, v_hi).v_xstab(omega_z, phi, s_x, delta1)
