"""Eq. (23) of Klets, ε_z = N / D, written once: one scalar kernel and one vectorised kernel.

Inputs (SI): ``v`` = V = V_X1 (m/s), ``w`` = |ω_z| (rad/s), ``phi`` grip coefficient, ``s`` drive
slip S_x clamped to [0, 1], ``t1`` = tan δ1 (δ1 the oriented front drift angle, rad). ``equations``
is ``"corrected"`` (default) or ``"printed"`` (eq. (4) without the S_x factor, eq. (23) with the
printed sign of the Ω·(...) term).

Written as N(V) = V·(a·ω + w_c·V) − φ·cos γ_B·(g0 + V·(g1 + g2·V)) and
ω·D(V) = ω·(a² + i_z²) + V·(a·tan δ1 + φ·cos γ_B·(h − r_d)); :func:`terms` holds the parts that do
not depend on V, the kernels :func:`eq23` / :func:`eq23_vec` evaluate them at a speed.

Singular cases give defined values, never exceptions or floating-point warnings:

- cos γ_B = |q| / hypot(p, q) with p = S_x (printed: 1), q = (1 − S_x)·tan Θ_B, and 1 when p = q = 0;
  it is computed from p·V and q·V, so V → 0 and tan Θ_B = 0 need no division.
- V = 0 uses the limit V → 0+: cos γ_B = 1 for ω > 0 (0 when S_x = 1); tan Θ_B = tan δ1 when ω = 0.
- ε_z is computed as ω·N / (ω·D), so ω → 0 is harmless; at ω = 0 exactly ε_z = 0 (the limit).
- D ≤ 0 (the model is singular there): ``singular`` is true and ε_z is ``nan``; N and D stay
  available. At ω = 0, D is ±inf (the sign of V·(a·tan δ1 + Ω)).
- Non-finite inputs give ``nan``.
"""

from __future__ import annotations

from math import hypot
from typing import Literal, NamedTuple, TypeVar, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skid_monitor.core.model.vehicle import VehicleParams
from skid_monitor.errors import ParameterError

EQUATIONS = ("corrected", "printed")

Array = NDArray[np.float64]
X = TypeVar("X", float, Array)

# V-independent parts of eq. (23) for one state or an array of states, in this order:
# |ω| (rad/s), φ, p (S_x; printed: 1), 1 − S_x, tan δ1, L·ω (m/s), a·ω (m/s), w_c (1),
# g0 (m²/s²), g1 (m/s), g2 (1), ω·(a² + i_z²) (m²/s), a·tan δ1 (m), h − r_d (m).
Terms = tuple[X, X, X, X, X, X, X, float, X, X, float, X, X, float]


class Evaluation(NamedTuple):
    """Eq. (23) at one state (floats) or many (arrays)."""

    n: float | Array  # numerator N, m²/s² (its sign decides: N ≤ 0 ⇒ a starting skid damps)
    d: float | Array  # denominator D, m²
    epsilon_z: float | Array  # N / D, rad/s²; nan where singular
    singular: bool | NDArray[np.bool_]  # D ≤ 0


class Constants:
    """Vehicle constants of eq. (23) for one (vehicle, equations) pair, as plain floats."""

    __slots__ = ("K", "L", "a", "ag", "equations", "g2", "izz", "kfm", "params", "printed", "sk", "ska", "wc")

    def __init__(self, params: VehicleParams, equations: str = "corrected") -> None:
        if equations not in EQUATIONS:
            raise ParameterError(f"model.equations must be one of {', '.join(EQUATIONS)}, got {equations!r}")
        self.params = params
        self.equations = equations
        self.printed = equations == "printed"
        self.a = params.a  # m
        self.L = params.wheelbase  # m
        self.K = params.cg_height - params.wheel_radius  # h − r_d, m
        self.sk = sk = -self.K if self.printed else self.K  # m; the sign of the Ω·(...) term in G (printed: −)
        self.ska = sk * params.a  # m²
        self.ag = params.a * params.gravity  # m²/s²
        self.izz = params.a**2 + params.yaw_radius_of_gyration**2  # m²
        self.kfm = params.kF / params.mass  # 1/m
        self.g2 = sk * self.kfm  # 1
        # a·P_WY1/m_a = wc·V² (eq. (25)), 1
        self.wc = params.a * params.c_y * 0.5 * params.air_density * params.frontal_area / params.mass


def terms(k: Constants, w: X, phi: X, s: X, t1: X) -> Terms[X]:
    """The V-independent parts of eq. (23) (see ``Terms``) for |ω| = w, φ, clamped S_x = s, tan δ1 = t1;
    floats or arrays (element-wise; call it under ``np.errstate(all="ignore")`` for arrays)."""
    a = k.a
    return (w, phi, 1.0 + 0.0 * s if k.printed else s, 1.0 - s, t1, k.L * w, a * w, k.wc, k.ag + k.ska * w * w,
            k.sk * w * t1, k.g2, w * k.izz, a * t1, k.K)


def eq23(t: Terms[float], v: float) -> tuple[float, float]:
    """The scalar kernel: N (m²/s²) and ω·D (m²/s) of eq. (23) at speed v (m/s) for one state."""
    w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, wizz, at1, kk = t
    if v != 0.0:
        qv = one_s * (t1 * v + lw)
        h = hypot(p * v, qv)
        c = abs(qv) / h if h > 0.0 else 1.0
    elif w > 0.0:  # V → 0+: tan Θ_B → +inf
        c = 0.0 if one_s == 0.0 else 1.0
    else:  # ω = 0: tan Θ_B = tan δ1
        qv = one_s * t1
        h = hypot(p, qv)
        c = abs(qv) / h if h > 0.0 else 1.0
    phic = phi * c
    return v * (aw + wc * v) - phic * (g0 + v * (g1 + g2 * v)), wizz + v * (at1 + phic * kk)


@overload
def eq23_vec(t: Terms[Array] | Terms[float], v: Array) -> tuple[Array, Array]: ...


@overload
def eq23_vec(t: Terms[Array] | Terms[float], v: Array, with_d: Literal[False]) -> tuple[Array, None]: ...


def eq23_vec(t: Terms[Array] | Terms[float], v: Array, with_d: bool = True) -> tuple[Array, Array | None]:
    """The vectorised kernel: N (m²/s²) and ω·D (m²/s; None unless ``with_d``) of eq. (23) at speeds
    v ≥ 0 (m/s), element-wise (terms and v broadcast); the rules of :func:`eq23`."""
    w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, wizz, at1, kk = t
    with np.errstate(all="ignore"):
        qv = one_s * (t1 * v + lw)
        pv = p * v
        v0 = v == 0.0
        at_rest = bool(v0.any())
        if at_rest:  # V = 0: the limit V → 0+ (ω > 0), tan Θ_B = tan δ1 (ω = 0)
            still = v0 & (w == 0.0)
            pv = np.where(still, p, pv)
            qv = np.where(still, one_s * t1, qv)
        h = np.hypot(pv, qv)
        c = np.where(h > 0.0, np.abs(qv) / h, 1.0)
        if at_rest:
            c = np.where(v0 & (w > 0.0), np.where(one_s == 0.0, 0.0, 1.0), c)
        phic = phi * c
        n = v * (aw + wc * v) - phic * (g0 + v * (g1 + g2 * v))
        return n, (wizz + v * (at1 + phic * kk)) if with_d else None


def prepare(omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike, delta1: ArrayLike) -> tuple[Array, Array, Array, Array]:
    """|ω|, φ, clamped S_x and tan δ1 as float arrays (not broadcast)."""
    with np.errstate(all="ignore"):
        w = np.abs(np.asarray(omega_z, dtype=float))
        s = np.clip(np.asarray(s_x, dtype=float), 0.0, 1.0)
        t1 = np.tan(np.asarray(delta1, dtype=float))
    return w, np.asarray(phi, dtype=float), s, t1


def evaluate_vec(k: Constants, v: ArrayLike, omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike,
                 delta1: ArrayLike) -> Evaluation:
    """Eq. (23) on arrays (broadcasting): N, D, ε_z and the D ≤ 0 flag by the rules of the module
    docstring (the scalar path: :meth:`skid_monitor.core.model.StabilityModel.evaluate`)."""
    va = np.asarray(v, dtype=float)
    w, ph, s, t1 = prepare(omega_z, phi, s_x, delta1)
    va, w, ph, s, t1 = np.broadcast_arrays(va, w, ph, s, t1)
    finite = np.isfinite(va) & np.isfinite(w) & np.isfinite(ph) & np.isfinite(s) & np.isfinite(t1)
    with np.errstate(all="ignore"):
        n, wd = eq23_vec(terms(k, w, ph, s, t1), va)
        rot = w > 0.0
        d = np.where(rot, wd / w, np.where(wd == 0.0, k.izz, np.copysign(np.inf, wd)))
        singular = np.where(rot, ~(wd > 0.0), wd < 0.0) & finite
        eps = np.where(rot, w * n / wd, 0.0)
        eps = np.where(singular | ~finite, np.nan, eps)
        n = np.where(finite, n, np.nan)
        d = np.where(finite, d, np.nan)
    return Evaluation(n, d, eps, singular)
