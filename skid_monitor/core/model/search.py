"""V_Xstab search: the smallest speed in [v_lo, v_hi] (m/s) at which N of eq. (23) turns positive.

Fast path: on the segment [v_lo, min(V*, v_hi)] (V* = −L·ω/tan δ1 where tan Θ_B = 0, when
tan δ1 < 0) N has at most one sign change when G > 0 and A/G does not fall there (closed-form checks
on quadratics), so a bracketing root finder (Illinois with a tolerance push) is exact. Everything
else falls back to a dense grid (V* a node) and bisection. All paths resolve to ``xtol`` (default
:data:`XTOL`) and return the positive side of the final bracket (docs/MODEL.md, "V_Xstab").

States are given by :func:`~skid_monitor.core.model.equations.terms`; N comes from its kernels.
"""

from __future__ import annotations

import math
from math import hypot
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skid_monitor.core.model.equations import Array, Constants, Terms, eq23, eq23_vec, prepare, terms
from skid_monitor.errors import ParameterError

XTOL = 1e-5  # m/s, V_Xstab resolution
FALLBACK_NODES = 4000  # geometric + as many linear grid nodes


def check_range(v_lo: float, v_hi: float) -> None:
    """ParameterError unless 0 ≤ v_lo < v_hi < inf (m/s)."""
    if not (math.isfinite(v_lo) and math.isfinite(v_hi) and 0.0 <= v_lo < v_hi):
        raise ParameterError(f"V_Xstab search range must satisfy 0 ≤ v_lo < v_hi < inf, got [{v_lo}, {v_hi}]")


def _qmin(c0: float, c1: float, c2: float, lo: float, hi: float) -> float:
    """Minimum of c0 + c1·V + c2·V² over [lo, hi]."""
    m = min(c0 + lo * (c1 + c2 * lo), c0 + hi * (c1 + c2 * hi))
    if c2 > 0.0:
        v0 = -c1 / (2.0 * c2)
        if lo < v0 < hi:
            m = min(m, c0 - c1 * c1 / (4.0 * c2))
    return m


def _qmin_vec(c0: Array, c1: Array, c2: Array | float, lo: float, hi: Array) -> Array:
    """Minimum of c0 + c1·V + c2·V² over [lo, hi], element-wise."""
    m = np.minimum(c0 + lo * (c1 + c2 * lo), c0 + hi * (c1 + c2 * hi))
    with np.errstate(all="ignore"):
        v0 = -c1 / (2.0 * c2)
        inside = (c2 > 0.0) & (v0 > lo) & (v0 < hi)
        out: Array = np.where(inside, np.minimum(m, c0 - c1 * c1 / (4.0 * c2)), m)
    return out


def fast_path(t: Terms[float], v_lo: float, v_hi: float, xtol: float) -> float:
    """V_Xstab (m/s) of one state by the fast path; ``nan`` when its premises fail (then use
    :func:`fallback`). ``t``: the state's :func:`~skid_monitor.core.model.equations.terms`."""
    w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, _, _, _ = t
    vstar = -lw / t1 if (t1 < 0.0 and w > 0.0 and p > 0.0 and one_s > 0.0) else math.inf
    if phi >= 0.0 and vstar > v_lo:
        seg = v_hi if vstar >= v_hi else vstar
        if _qmin(g0, g1, g2, v_lo, seg) > 0.0 and _qmin(aw * g0, 2.0 * wc * g0, wc * g1 - aw * g2, v_lo, seg) >= 0.0:
            f_lo = eq23(t, v_lo)[0]
            if f_lo > 0.0:
                return v_lo
            f_hi = eq23(t, seg)[0]
            if f_hi > 0.0:
                return _illinois(t, v_lo, seg, f_lo, f_hi, xtol)
            if seg >= v_hi:
                return math.inf
    return math.nan


def _illinois(t: Terms[float], lo: float, hi: float, f_lo: float, f_hi: float, tol: float) -> float:
    """Root of N on [lo, hi] with N(lo) ≤ 0 < N(hi): Illinois with a tolerance push; returns the
    positive side of the final bracket (width ≤ tol)."""
    _, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, _, _, _ = t
    half = 0.5 * tol
    side = 0
    for it in range(200):
        if hi - lo <= tol:
            break
        if it > 60:  # never expected; guarantees termination
            x = 0.5 * (lo + hi)
        else:
            x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
            if x - lo < half:
                x = lo + half
            elif hi - x < half:
                x = hi - half
        # N(x) of the kernel eq23 for x > 0, inlined (a call per iteration costs +20 % of V_Xstab): the
        # same arithmetic, so the same bits; test_model holds it to the kernel
        qv = one_s * (t1 * x + lw)
        h = hypot(p * x, qv)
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


def _take(t: Terms[Array], rows: NDArray[Any] | slice) -> Terms[Array]:
    """The terms of the states ``rows`` (array fields indexed, constant fields kept)."""
    w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, wizz, at1, kk = t
    return (w[rows], phi[rows], p[rows], one_s[rows], t1[rows], lw[rows], aw[rows], wc, g0[rows], g1[rows],
            g2, wizz[rows], at1[rows], kk)


def _column(t: Terms[Array]) -> Terms[Array]:
    """The terms as column vectors (to broadcast against a grid of speeds per state)."""
    w, phi, p, one_s, t1, lw, aw, wc, g0, g1, g2, wizz, at1, kk = t
    return (w[:, None], phi[:, None], p[:, None], one_s[:, None], t1[:, None], lw[:, None], aw[:, None], wc,
            g0[:, None], g1[:, None], g2, wizz[:, None], at1[:, None], kk)


def _illinois_vec(t: Terms[Array], lo: Array, hi: Array, f_lo: Array, f_hi: Array, xtol: float) -> Array:
    """Vectorised Illinois (tolerance push, as the scalar path) on brackets with N(lo) ≤ 0 < N(hi), V > 0;
    finished brackets leave the working arrays at each pass. Returns the positive sides."""
    out = np.empty(hi.size)
    idx = np.arange(hi.size)
    side = np.zeros(hi.size)
    half = 0.5 * xtol
    for it in range(80):
        wide = hi - lo > xtol
        if not wide.all():
            out[idx[~wide]] = hi[~wide]
            idx, lo, hi, f_lo, f_hi, side = idx[wide], lo[wide], hi[wide], f_lo[wide], f_hi[wide], side[wide]
            if idx.size == 0:
                break
            t = _take(t, wide)
        if it < 50:
            x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
            x = np.minimum(np.maximum(x, lo + half), hi - half)
        else:  # never expected; guarantees termination
            x = 0.5 * (lo + hi)
        fx = eq23_vec(t, x, with_d=False)[0]
        pos = fx > 0.0
        f_lo = np.where(pos, np.where(side == 1.0, 0.5 * f_lo, f_lo), fx)
        f_hi = np.where(pos, fx, np.where(side == -1.0, 0.5 * f_hi, f_hi))
        hi = np.where(pos, x, hi)
        lo = np.where(pos, lo, x)
        side = np.where(pos, 1.0, -1.0)
    out[idx] = hi
    return out


def _vstar(k: Constants, w: Array, s: Array, t1: Array) -> Array:
    """V* = −L·ω/tan δ1 (m/s) where tan Θ_B = 0 inside the speeds, else inf."""
    p = np.ones_like(s) if k.printed else s
    with np.errstate(all="ignore"):
        out: Array = np.where((t1 < 0.0) & (w > 0.0) & (p > 0.0) & (s < 1.0), -k.L * w / t1, np.inf)
    return out


def fallback(k: Constants, v_lo: float, v_hi: float, xtol: float, w: Array, phi: Array, s: Array,
              t1: Array) -> Array:
    """Dense-grid search for 1-D arrays of states (|ω|, φ, clamped S_x, tan δ1): the first grid node
    with N > 0 (V* is a node), refined by bisection. Used only where the fast path's premises fail."""
    base = np.union1d(np.geomspace(max(v_lo, 1e-3), v_hi, FALLBACK_NODES), np.linspace(v_lo, v_hi, FALLBACK_NODES))
    out = np.empty(w.shape)
    vstar = _vstar(k, w, s, t1)
    vstar = np.where((vstar > v_lo) & (vstar < v_hi), vstar, v_hi)
    with np.errstate(all="ignore"):
        t = terms(k, w, phi, s, t1)
    chunk = max(1, 1_000_000 // (base.size + 1))
    for i0 in range(0, w.size, chunk):
        sl = slice(i0, i0 + chunk)
        grid = np.sort(np.concatenate([np.broadcast_to(base, (vstar[sl].size, base.size)),
                                       vstar[sl, None]], axis=1), axis=1)
        pos = eq23_vec(_column(_take(t, sl)), grid, with_d=False)[0] > 0.0
        anyp = pos.any(axis=1)
        j = np.argmax(pos, axis=1)
        res = np.where(anyp, grid[np.arange(grid.shape[0]), j], np.inf)
        res = np.where(anyp & (j == 0), v_lo, res)
        need = anyp & (j > 0)
        if need.any():
            rows = np.nonzero(need)[0]
            res[rows] = _bisect_vec(_take(t, rows + i0), grid[rows, j[rows] - 1], grid[rows, j[rows]], xtol)
        out[sl] = res
    return out


def _bisect_vec(t: Terms[Array], lo: Array, hi: Array, xtol: float) -> Array:
    """Bisection on arrays with N(lo) ≤ 0 < N(hi); returns the positive side (width ≤ xtol)."""
    width = float(np.max(hi - lo)) if lo.size else 0.0
    n_iter = max(0, math.ceil(math.log2(max(width, xtol) / xtol)))
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        pos = eq23_vec(t, mid, with_d=False)[0] > 0.0
        hi = np.where(pos, mid, hi)
        lo = np.where(pos, lo, mid)
    return hi


def v_xstab_vec(k: Constants, omega_z: object, phi: object, s_x: object, delta1: object, v_lo: float = 0.1,
                v_hi: float = 100.0, xtol: float = XTOL) -> Array:
    """V_Xstab (m/s) on arrays (broadcasting), the same algorithm as :func:`fast_path` / :func:`fallback`."""
    check_range(v_lo, v_hi)
    w, ph, s, t1 = prepare(omega_z, phi, s_x, delta1)  # type: ignore[arg-type]
    shape = np.broadcast_shapes(w.shape, ph.shape, s.shape, t1.shape)
    w, ph, s, t1 = (np.ravel(np.broadcast_to(x, shape)).astype(float) for x in (w, ph, s, t1))
    out = np.full(w.shape, np.nan)
    finite = np.isfinite(w) & np.isfinite(ph) & np.isfinite(s) & np.isfinite(t1)
    vstar = _vstar(k, w, s, t1)
    with np.errstate(all="ignore"):
        t = terms(k, w, ph, s, t1)
        aw, wc, g0, g1, g2 = t[6], t[7], t[8], t[9], t[10]
        seg = np.minimum(vstar, v_hi)
        fast = finite & (ph >= 0.0) & (vstar > v_lo)
        fast &= _qmin_vec(g0, g1, g2, v_lo, seg) > 0.0
        fast &= _qmin_vec(aw * g0, 2.0 * wc * g0, wc * g1 - aw * g2, v_lo, seg) >= 0.0
        lo = np.full_like(w, v_lo)
        f_lo = eq23_vec(t, lo, with_d=False)[0]
        f_hi = eq23_vec(t, seg, with_d=False)[0]
    done = fast & (f_lo > 0.0)
    out[done] = v_lo
    never = fast & ~done & ~(f_hi > 0.0) & (seg >= v_hi)
    out[never] = np.inf
    root = fast & ~done & (f_hi > 0.0)
    if root.any():
        r = np.nonzero(root)[0]
        out[r] = _illinois_vec(_take(t, r), lo[r], seg[r], f_lo[r], f_hi[r], xtol)
    rest = finite & ~done & ~never & ~root
    if rest.any():
        r = np.nonzero(rest)[0]
        out[r] = fallback(k, v_lo, v_hi, xtol, w[r], ph[r], s[r], t1[r])
    return out.reshape(shape)
