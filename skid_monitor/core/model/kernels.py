"""The compiled V_Xstab of ``estimator.backend: compiled``: the scalar path of
``StabilityModel.v_xstab`` (the terms of eq. (23), ``search.fast_path``'s checks and its Illinois
iteration) as one numba call, cached on disk as the estimator's kernels (``core/jit.py``).

The vehicle's constants (``equations.Constants``) go in one float64 array by the indices ``K_*``
(``constants``); the kernel returns ``nan`` where the fast path's premises fail, and the caller
takes ``search.fallback`` then, as the reference does. The Python functions of ``search.py`` and
``equations.py`` stay the reference: the same operations in the same order, so the same iteration.
Imported only by a ``StabilityModel`` built with ``backend="compiled"`` (numba with it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

from skid_monitor.core.jit import compiling
from skid_monitor.core.model.equations import Array, Constants

__all__ = ["CACHE", "IN_TREE", "N_CONSTANTS", "VXSTAB", "constants"]

IN_TREE = Path(__file__).parent / "__pycache__"
K_PRINTED, K_A, K_L, K_K, K_SK, K_SKA, K_AG, K_IZZ, K_G2, K_WC = range(10)
N_CONSTANTS = 10


def constants(k: Constants) -> Array:
    """The kernel's constants of ``k`` (indices ``K_*``; printed: 1.0, corrected: 0.0)."""
    c = np.zeros(N_CONSTANTS)
    c[K_PRINTED], c[K_A], c[K_L], c[K_K] = float(k.printed), k.a, k.L, k.K
    c[K_SK], c[K_SKA], c[K_AG], c[K_IZZ], c[K_G2], c[K_WC] = k.sk, k.ska, k.ag, k.izz, k.g2, k.wc
    return c


def _qmin(c0: float, c1: float, c2: float, lo: float, hi: float) -> float:
    """``search._qmin``: the minimum of c0 + c1·V + c2·V² over [lo, hi]."""
    m = min(c0 + lo * (c1 + c2 * lo), c0 + hi * (c1 + c2 * hi))
    if c2 > 0.0:
        v0 = -c1 / (2.0 * c2)
        if lo < v0 < hi:
            m = min(m, c0 - c1 * c1 / (4.0 * c2))
    return m


def _n(w: float, phi: float, p: float, one_s: float, t1: float, lw: float, aw: float, wc: float, g0: float,
       g1: float, g2: float, v: float) -> float:
    """N of ``equations.eq23`` (m²/s²) at speed v (m/s)."""
    if v != 0.0:
        qv = one_s * (t1 * v + lw)
        h = math.hypot(p * v, qv)
        c = abs(qv) / h if h > 0.0 else 1.0
    elif w > 0.0:
        c = 0.0 if one_s == 0.0 else 1.0
    else:
        qv = one_s * t1
        h = math.hypot(p, qv)
        c = abs(qv) / h if h > 0.0 else 1.0
    return v * (aw + wc * v) - phi * c * (g0 + v * (g1 + g2 * v))


def _v_xstab(k: Array, omega_z: float, phi: float, s_x: float, delta1: float, v_lo: float, v_hi: float,
             xtol: float) -> float:
    """V_Xstab (m/s) of one finite state by ``search.fast_path`` (``equations.terms`` inside); ``nan``
    where its premises fail (the caller's ``search.fallback`` then)."""
    w = abs(omega_z)
    s = 0.0 if s_x < 0.0 else (1.0 if s_x > 1.0 else s_x)
    t1 = math.tan(delta1)
    a = k[K_A]
    p = 1.0 + 0.0 * s if k[K_PRINTED] != 0.0 else s
    one_s, lw, aw, wc = 1.0 - s, k[K_L] * w, a * w, k[K_WC]
    g0, g1, g2 = k[K_AG] + k[K_SKA] * w * w, k[K_SK] * w * t1, k[K_G2]
    vstar = -lw / t1 if (t1 < 0.0 and w > 0.0 and p > 0.0 and one_s > 0.0) else math.inf
    if phi >= 0.0 and vstar > v_lo:
        seg = v_hi if vstar >= v_hi else vstar
        if (_qmin_c(g0, g1, g2, v_lo, seg) > 0.0
                and _qmin_c(aw * g0, 2.0 * wc * g0, wc * g1 - aw * g2, v_lo, seg) >= 0.0):
            f_lo = _n_c(w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, v_lo)
            if f_lo > 0.0:
                return v_lo
            f_hi = _n_c(w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, seg)
            if f_hi > 0.0:  # search._illinois
                lo, hi, half, side = v_lo, seg, 0.5 * xtol, 0
                for it in range(200):
                    if hi - lo <= xtol:
                        break
                    if it > 60:
                        x = 0.5 * (lo + hi)
                    else:
                        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
                        if x - lo < half:
                            x = lo + half
                        elif hi - x < half:
                            x = hi - half
                    qv = one_s * (t1 * x + lw)
                    h = math.hypot(p * x, qv)
                    fx = x * (aw + wc * x) - phi * (abs(qv) / h if h > 0.0 else 1.0) * (g0 + x * (g1 + g2 * x))
                    if fx > 0.0:
                        hi, f_hi = x, fx
                        if side == 1:
                            f_lo *= 0.5
                        side = 1
                    else:
                        lo, f_lo = x, fx
                        if side == -1:
                            f_hi *= 0.5
                        side = -1
                return hi
            if seg >= v_hi:
                return math.inf
    return math.nan


# What the kernel calls: the Python functions, until _compile binds the compiled ones here.
_qmin_c: Callable[[float, float, float, float, float], float] = _qmin
_n_c: Callable[[float, float, float, float, float, float, float, float, float, float, float, float], float] = _n
VXStabKernel = Callable[[Array, float, float, float, float, float, float, float], float]


def _compile() -> tuple[Path | None, VXStabKernel]:
    """The cache's folder and the V_Xstab dispatcher, compiled (or loaded from the cache) now."""
    global _qmin_c, _n_c
    with compiling(IN_TREE) as (location, jit):
        f8 = numba.float64
        _qmin_c = jit(f8(f8, f8, f8, f8, f8))(_qmin)
        _n_c = jit(f8(f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8))(_n)
        return location, jit(f8(f8[::1], f8, f8, f8, f8, f8, f8, f8))(_v_xstab)


CACHE, VXSTAB = _compile()
