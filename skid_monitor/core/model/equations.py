"""Eq. (23) of Klets (ε_z = N / D) as fixed in shared/docs/MODEL.md, scalar and vectorised.

Conventions (all SI): ``v`` = V = V_X1 (m/s), ``omega_z`` yaw rate (rad/s, only |ω_z| enters),
``phi`` grip coefficient, ``s_x`` drive slip (clamped to [0, 1]), ``delta1`` front-axle drift angle
(rad, already oriented, MODEL.md). ``equations`` is ``"corrected"`` (default) or ``"printed"``
(eq. (4) without the S_x factor and eq. (23) with the printed +Ω(...) sign).

Singular cases give defined values, never exceptions or floating-point warnings:

- cos γ_B = |q| / hypot(p, q) with p = S_x (printed: 1), q = (1 − S_x)·tan Θ_B, and 1 when p = q = 0;
  it is computed from p·V and q·V, so V → 0 and tan Θ_B = 0 need no division.
- V = 0 uses the limit V → 0+: cos γ_B = 1 for ω > 0 (0 when S_x = 1); tan Θ_B = tan δ1 when ω = 0.
- ε_z is computed as ω·N / (ω·D), so ω → 0 is harmless; at ω = 0 exactly ε_z = 0 (the limit).
- D ≤ 0 (the model is singular there): ``singular`` is true and ε_z is ``nan``; N and D stay
  available from :func:`evaluate`. At ω = 0, D is ±inf (the sign of V·(a·tan δ1 + Ω)).
- Non-finite inputs give ``nan``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from skid_monitor.core.model.vehicle import VehicleParams
from skid_monitor.errors import ParameterError

EQUATIONS = ("corrected", "printed")


class Evaluation(NamedTuple):
    """Eq. (23) at one state (floats) or many (arrays)."""

    n: float | np.ndarray  # numerator N, m/s²·m (its sign decides: N ≤ 0 ⇒ skid damps)
    d: float | np.ndarray  # denominator D, m²
    epsilon_z: float | np.ndarray  # N / D, rad/s²; nan where singular
    singular: bool | np.ndarray  # D ≤ 0


class Constants:
    """Vehicle constants of eq. (23) for one (params, equations) pair, as plain floats."""

    __slots__ = ("K", "L", "a", "ag", "izz", "kfm", "params", "printed", "sgn", "wc")

    def __init__(self, params: VehicleParams, equations: str = "corrected") -> None:
        if equations not in EQUATIONS:
            raise ParameterError(f"model.equations must be one of {', '.join(EQUATIONS)}, got {equations!r}")
        self.params = params
        self.printed = equations == "printed"
        self.sgn = -1.0 if self.printed else 1.0  # sign of the Ω·(...) load-transfer term inside G
        self.a = params.a
        self.L = params.wheelbase
        self.K = params.cg_height - params.wheel_radius  # h − r_d, m
        self.ag = params.a * params.gravity
        self.izz = params.a**2 + params.yaw_radius_of_gyration**2
        self.kfm = params.kF / params.mass
        # a·P_WY1/m_a = wc·V², eq. (25)
        self.wc = params.a * params.c_y * 0.5 * params.air_density * params.frontal_area / params.mass


def clamp_slip(s_x: float) -> float:
    """S_x clamped to [0, 1] (braking → 0, beyond full spin → 1)."""
    return 0.0 if s_x < 0.0 else (1.0 if s_x > 1.0 else s_x)


def cos_gamma(k: Constants, v: float, w: float, s: float, t1: float) -> float:
    """cos γ_B for speed v, |ω| = w, clamped slip s, t1 = tan δ1 (scalar)."""
    p = 1.0 if k.printed else s
    one_s = 1.0 - s
    if v != 0.0:
        pv = p * v
        qv = one_s * (t1 * v + k.L * w)
    elif w > 0.0:  # limit V → 0+: tan Θ_B → +inf
        return 0.0 if one_s == 0.0 else 1.0
    else:  # ω = 0: tan Θ_B = tan δ1
        pv = p
        qv = one_s * t1
    h = math.hypot(pv, qv)
    return abs(qv) / h if h > 0.0 else 1.0


def numerator(k: Constants, v: float, w: float, phi: float, s: float, t1: float) -> float:
    """N of eq. (23) (scalar, inputs already |ω|, clamped S_x and tan δ1)."""
    c = cos_gamma(k, v, w, s, t1)
    g = k.ag + k.sgn * k.K * (k.a * w * w + w * v * t1 + k.kfm * v * v)
    return k.a * w * v + k.wc * v * v - phi * c * g


def evaluate_scalar(k: Constants, v: float, omega_z: float, phi: float, s_x: float,
                    delta1: float) -> Evaluation:
    """Eq. (23) at one state, pure Python floats."""
    if not (math.isfinite(v) and math.isfinite(omega_z) and math.isfinite(phi)
            and math.isfinite(s_x) and math.isfinite(delta1)):
        nan = math.nan
        return Evaluation(nan, nan, nan, False)
    w = abs(omega_z)
    s = clamp_slip(s_x)
    t1 = math.tan(delta1)
    c = cos_gamma(k, v, w, s, t1)
    g = k.ag + k.sgn * k.K * (k.a * w * w + w * v * t1 + k.kfm * v * v)
    n = k.a * w * v + k.wc * v * v - phi * c * g
    big = v * (k.a * t1 + phi * c * k.K)  # V·(a·tan δ1 + Ω)
    dw = w * k.izz + big  # ω·D
    if w > 0.0:
        d = dw / w
        if dw > 0.0:
            return Evaluation(n, d, w * n / dw, False)
        return Evaluation(n, d, math.nan, True)
    if big == 0.0:
        return Evaluation(n, k.izz, 0.0, False)
    d = math.copysign(math.inf, big)
    return (Evaluation(n, d, 0.0, False) if big > 0.0 else Evaluation(n, d, math.nan, True))


# ---------------------------------------------------------------- vectorised


def cos_gamma_vec(k: Constants, v: np.ndarray, w: np.ndarray, s: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """cos γ_B, vectorised (inputs broadcast; |ω|, clamped S_x, tan δ1)."""
    with np.errstate(all="ignore"):
        p = np.ones_like(s) if k.printed else s
        one_s = 1.0 - s
        v0 = v == 0.0
        still = v0 & (w == 0.0)
        pv = np.where(still, p, p * v)
        qv = np.where(still, one_s * t1, one_s * (t1 * v + k.L * w))
        h = np.hypot(pv, qv)
        c = np.where(h > 0.0, np.abs(qv) / h, 1.0)
        # V → 0+ with ω > 0: tan Θ_B → inf, so cos γ_B → 1 (0 at full spin)
        c = np.where(v0 & (w > 0.0), np.where(one_s == 0.0, 0.0, 1.0), c)
    return c


def numerator_vec(k: Constants, v: np.ndarray, w: np.ndarray, phi: np.ndarray, s: np.ndarray,
                  t1: np.ndarray) -> np.ndarray:
    """N of eq. (23), vectorised (|ω|, clamped S_x, tan δ1)."""
    c = cos_gamma_vec(k, v, w, s, t1)
    with np.errstate(all="ignore"):
        g = k.ag + k.sgn * k.K * (k.a * w * w + w * v * t1 + k.kfm * v * v)
        return k.a * w * v + k.wc * v * v - phi * c * g


def prepare(omega_z, phi, s_x, delta1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """|ω|, φ, clamped S_x and tan δ1 as float arrays (not broadcast)."""
    with np.errstate(all="ignore"):
        w = np.abs(np.asarray(omega_z, dtype=float))
        s = np.clip(np.asarray(s_x, dtype=float), 0.0, 1.0)
        t1 = np.tan(np.asarray(delta1, dtype=float))
    return w, np.asarray(phi, dtype=float), s, t1


def evaluate_vec(k: Constants, v, omega_z, phi, s_x, delta1) -> Evaluation:
    """Eq. (23) on arrays (broadcasting); see the module docstring for the singular cases."""
    v = np.asarray(v, dtype=float)
    w, phi, s, t1 = prepare(omega_z, phi, s_x, delta1)
    v, w, phi, s, t1 = np.broadcast_arrays(v, w, phi, s, t1)
    finite = np.isfinite(v) & np.isfinite(w) & np.isfinite(phi) & np.isfinite(s) & np.isfinite(t1)
    with np.errstate(all="ignore"):
        c = cos_gamma_vec(k, v, w, s, t1)
        g = k.ag + k.sgn * k.K * (k.a * w * w + w * v * t1 + k.kfm * v * v)
        n = k.a * w * v + k.wc * v * v - phi * c * g
        big = v * (k.a * t1 + phi * c * k.K)
        dw = w * k.izz + big
        rot = w > 0.0
        d = np.where(rot, dw / w, np.where(big == 0.0, k.izz, np.copysign(np.inf, big)))
        singular = np.where(rot, ~(dw > 0.0), big < 0.0) & finite
        eps = np.where(rot, w * n / dw, 0.0)
        eps = np.where(singular | ~finite, np.nan, eps)
        n = np.where(finite, n, np.nan)
        d = np.where(finite, d, np.nan)
    return Evaluation(n, d, eps, singular)
