"""V_Xstab: the smallest speed in [v_lo, v_hi] at which N of eq. (23) turns positive (MODEL.md).

Structure used (fast path). Write N(V) = A(V) − φ·cos γ_B(V)·G(V) with A = a·ω·V + a·P_WY1/m_a and
G = a·g ± (h − r_d)·(a·ω² + ω·V·tan δ1 + kF·V²/m_a) (+ corrected, − printed). cos γ_B depends on V
only through tan Θ_B = tan δ1 + L·ω/V, which falls with V. On a segment where tan Θ_B ≥ 0 (or where
cos γ_B is constant: S_x = 0 corrected, S_x = 1), cos γ_B does not grow with V; if moreover G > 0 and
A/G does not fall there (both checked in closed form, they are quadratics), then N > 0 ⇔
A/G > φ·cos γ_B holds on an up-set, so N has at most one sign change and a bracketing root finder
is exact. When tan δ1 < 0 the segment ends at V* = −L·ω/tan δ1, where cos γ_B = 0 and N = A(V*):
if A(V*) > 0 the answer lies in [v_lo, V*] and the part above V* never matters.

Everything else (V* ≤ v_lo, φ < 0, the quadratic checks failing, A(V*) ≤ 0) falls back to a dense
grid (8000 nodes plus V*) and bisection; all paths resolve to ``xtol`` (default 10 µm/s).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from skid_monitor.core.model.equations import (
    Constants,
    clamp_slip,
    evaluate_scalar,
    numerator,
    numerator_vec,
    prepare,
)
from skid_monitor.core.model.vehicle import VehicleParams
from skid_monitor.errors import ParameterError

XTOL = 1e-5  # m/s, V_Xstab resolution (the brief asks ≤ 1 mm/s)
FALLBACK_NODES = 4000  # geometric + as many linear nodes


def _qmin(c0: float, c1: float, c2: float, lo: float, hi: float) -> float:
    """Minimum of c0 + c1·V + c2·V² over [lo, hi]."""
    m = min(c0 + lo * (c1 + c2 * lo), c0 + hi * (c1 + c2 * hi))
    if c2 > 0.0:
        v0 = -c1 / (2.0 * c2)
        if lo < v0 < hi:
            m = min(m, c0 - c1 * c1 / (4.0 * c2))
    return m


def _numerator_pos(k: Constants, v: float, w: float, phi: float, p: float, one_s: float, t1: float) -> float:
    """``equations.numerator`` inlined for V > 0 (the same arithmetic, so the same bits): the
    fast path's bracket ends."""
    qv = one_s * (t1 * v + k.L * w)
    h = math.hypot(p * v, qv)
    c = abs(qv) / h if h > 0.0 else 1.0
    g = k.ag + k.sgn * k.K * (k.a * w * w + w * v * t1 + k.kfm * v * v)
    return k.a * w * v + k.wc * v * v - phi * c * g


def _check_range(v_lo: float, v_hi: float) -> None:
    if not (math.isfinite(v_lo) and math.isfinite(v_hi) and 0.0 <= v_lo < v_hi):
        raise ParameterError(f"V_Xstab search range must satisfy 0 ≤ v_lo < v_hi < inf, got [{v_lo}, {v_hi}]")


class StabilitySolver:
    """Eq. (23) and V_Xstab for one vehicle, with constants cached: the monitor's per-cycle scalar path.

    All methods take SI floats: ``omega_z`` rad/s (sign ignored), ``phi``, ``s_x`` (clamped to [0, 1]),
    ``delta1`` rad (oriented). ``v_xstab`` returns m/s, ``v_lo`` when N > 0 already there, ``inf`` when
    N ≤ 0 on the whole range, ``nan`` for non-finite inputs.
    """

    def __init__(self, params: VehicleParams | None = None, equations: str = "corrected",
                 v_lo: float = 0.1, v_hi: float = 100.0, xtol: float = XTOL) -> None:
        _check_range(v_lo, v_hi)
        self.params = params if params is not None else VehicleParams.paper()
        self.equations = equations
        self.k = Constants(self.params, equations)
        self.v_lo = float(v_lo)
        self.v_hi = float(v_hi)
        self.xtol = float(xtol)

    @classmethod
    def from_params(cls, values) -> StabilitySolver:
        """From the flat parameter dict of skid_monitor/params.py (vehicle.*, air_density, gravity,
        model.equations, model.v_lo, model.v_hi; missing keys keep their defaults)."""
        return cls(VehicleParams.from_params(values), str(values.get("model.equations", "corrected")),
                   float(values.get("model.v_lo", 0.1)), float(values.get("model.v_hi", 100.0)))

    # -- eq. (23)
    def evaluate(self, v: float, omega_z: float, phi: float, s_x: float, delta1: float):
        """N, D, ε_z and the D ≤ 0 flag at one state (see skid_monitor.core.model.equations)."""
        return evaluate_scalar(self.k, v, omega_z, phi, s_x, delta1)

    def epsilon_z(self, v: float, omega_z: float, phi: float, s_x: float, delta1: float) -> float:
        """ε_z = dω_z/dt of eq. (23), rad/s² (nan where D ≤ 0)."""
        return evaluate_scalar(self.k, v, omega_z, phi, s_x, delta1).epsilon_z

    def numerator(self, v: float, omega_z: float, phi: float, s_x: float, delta1: float) -> float:
        """N of eq. (23); N ≤ 0 means a skid starting now damps out."""
        return numerator(self.k, v, abs(omega_z), phi, clamp_slip(s_x), math.tan(delta1))

    # -- V_Xstab
    def v_xstab(self, omega_z: float, phi: float, s_x: float, delta1: float) -> float:
        """V_Xstab, m/s (MODEL.md)."""
        if not (math.isfinite(omega_z) and math.isfinite(phi) and math.isfinite(s_x)
                and math.isfinite(delta1)):
            return math.nan
        k = self.k
        w = abs(omega_z)
        s = clamp_slip(s_x)
        t1 = math.tan(delta1)
        lo, hi = self.v_lo, self.v_hi
        p = 1.0 if k.printed else s
        one_s = 1.0 - s
        vstar = -k.L * w / t1 if (t1 < 0.0 and w > 0.0 and p > 0.0 and one_s > 0.0) else math.inf
        if phi >= 0.0 and vstar > lo:
            seg = hi if vstar >= hi else vstar
            sk = k.sgn * k.K
            aw = k.a * w
            g0 = k.ag + sk * k.a * w * w
            g1 = sk * w * t1
            g2 = sk * k.kfm
            if (_qmin(g0, g1, g2, lo, seg) > 0.0
                    and _qmin(aw * g0, 2.0 * k.wc * g0, k.wc * g1 - aw * g2, lo, seg) >= 0.0):
                f_lo = _numerator_pos(k, lo, w, phi, p, one_s, t1) if lo > 0.0 else numerator(k, lo, w, phi, s, t1)
                if f_lo > 0.0:
                    return lo
                f_hi = _numerator_pos(k, seg, w, phi, p, one_s, t1)
                if f_hi > 0.0:
                    return self._illinois(lo, seg, f_lo, f_hi, w, phi, s, t1, p, one_s, aw, g0, g1, g2)
                if seg >= hi:
                    return math.inf
        return float(_fallback(k, lo, hi, self.xtol, np.array([w]), np.array([phi]), np.array([s]),
                               np.array([t1]))[0])

    def _illinois(self, lo: float, hi: float, f_lo: float, f_hi: float, w: float, phi: float, s: float,
                  t1: float, p: float, one_s: float, aw: float, g0: float, g1: float, g2: float) -> float:
        """Root of N on [lo, hi] with N(lo) ≤ 0 < N(hi): Illinois with a tolerance push; returns the
        positive side of the final bracket (width ≤ xtol)."""
        tol = self.xtol
        k = self.k
        Lw = k.L * w
        wc = k.wc
        hypot = math.hypot
        side = 0
        for it in range(200):
            if hi - lo <= tol:
                break
            if it > 60:  # never expected; guarantees termination
                x = 0.5 * (lo + hi)
            else:
                x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
                half = 0.5 * tol
                if x - lo < half:
                    x = lo + half
                elif hi - x < half:
                    x = hi - half
            # N(x) inline (x > 0 here): A − φ·cos γ_B·G
            qv = one_s * (t1 * x + Lw)
            h = hypot(p * x, qv)
            c = abs(qv) / h if h > 0.0 else 1.0
            fx = x * (aw + wc * x) - phi * c * (g0 + x * (g1 + g2 * x))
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


def _fallback(k: Constants, v_lo: float, v_hi: float, xtol: float, w: np.ndarray, phi: np.ndarray,
              s: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Dense-grid search for 1-D arrays of states (|ω|, φ, clamped S_x, tan δ1): the first grid node
    with N > 0 (V* is a node), refined by bisection. Used only where the fast path's premises fail."""
    base = np.union1d(
        np.geomspace(max(v_lo, 1e-3), v_hi, FALLBACK_NODES) if v_lo < v_hi else np.array([v_lo]),
        np.linspace(v_lo, v_hi, FALLBACK_NODES),
    )
    out = np.empty(w.shape)
    p = np.ones_like(s) if k.printed else s
    with np.errstate(all="ignore"):
        vstar = np.where((t1 < 0.0) & (w > 0.0) & (p > 0.0) & (s < 1.0), -k.L * w / t1, np.inf)
    vstar = np.where((vstar > v_lo) & (vstar < v_hi), vstar, v_hi)
    chunk = max(1, 1_000_000 // (base.size + 1))
    for i0 in range(0, w.size, chunk):
        sl = slice(i0, i0 + chunk)
        grid = np.sort(np.concatenate([np.broadcast_to(base, (vstar[sl].size, base.size)),
                                       vstar[sl, None]], axis=1), axis=1)
        col = (w[sl, None], phi[sl, None], s[sl, None], t1[sl, None])
        pos = numerator_vec(k, grid, *col) > 0.0
        anyp = pos.any(axis=1)
        j = np.argmax(pos, axis=1)
        res = np.where(anyp, grid[np.arange(grid.shape[0]), j], np.inf)
        res = np.where(anyp & (j == 0), v_lo, res)
        need = anyp & (j > 0)
        if need.any():
            rows = np.nonzero(need)[0]
            lo = grid[rows, j[rows] - 1]
            hi = grid[rows, j[rows]]
            cw, cp, cs, ct = (c[rows, 0] for c in col)
            res[rows] = _bisect_vec(k, lo, hi, xtol, cw, cp, cs, ct)
        out[sl] = res
    return out


def _bisect_vec(k: Constants, lo: np.ndarray, hi: np.ndarray, xtol: float, w, phi, s, t1) -> np.ndarray:
    """Bisection on arrays with N(lo) ≤ 0 < N(hi); returns the positive side (width ≤ xtol)."""
    width = float(np.max(hi - lo)) if lo.size else 0.0
    n_iter = max(0, math.ceil(math.log2(max(width, xtol) / xtol)))
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        pos = numerator_vec(k, mid, w, phi, s, t1) > 0.0
        hi = np.where(pos, mid, hi)
        lo = np.where(pos, lo, mid)
    return hi


def _illinois_vec(k: Constants, lo, hi, f_lo, f_hi, xtol: float, w, phi, p, one_s, t1, aw, g0, g1, g2):
    """Vectorised Illinois (tolerance push, as the scalar path) on brackets with N(lo) ≤ 0 < N(hi), V > 0;
    each pass works only on the brackets still wider than xtol. Returns the positive sides."""
    hi = hi.copy()
    act = np.arange(hi.size)
    lo, f_lo, f_hi = lo.copy(), f_lo.copy(), f_hi.copy()
    side = np.zeros(hi.size)
    Lw = k.L * w
    half = 0.5 * xtol
    for it in range(80):
        act = act[hi[act] - lo[act] > xtol]
        if act.size == 0:
            break
        a_lo, a_hi, a_flo, a_fhi = lo[act], hi[act], f_lo[act], f_hi[act]
        if it < 50:
            x = a_hi - a_fhi * (a_hi - a_lo) / (a_fhi - a_flo)
            x = np.minimum(np.maximum(x, a_lo + half), a_hi - half)
        else:  # never expected; guarantees termination
            x = 0.5 * (a_lo + a_hi)
        qv = one_s[act] * (t1[act] * x + Lw[act])
        h = np.hypot(p[act] * x, qv)
        with np.errstate(all="ignore"):
            c = np.where(h > 0.0, np.abs(qv) / h, 1.0)
        fx = x * (aw[act] + k.wc * x) - phi[act] * c * (g0[act] + x * (g1[act] + g2[act] * x))
        pos = fx > 0.0
        sd = side[act]
        ip, ineg = act[pos], act[~pos]
        f_lo[ip[sd[pos] == 1.0]] *= 0.5
        f_hi[ineg[sd[~pos] == -1.0]] *= 0.5
        hi[ip], f_hi[ip] = x[pos], fx[pos]
        lo[ineg], f_lo[ineg] = x[~pos], fx[~pos]
        side[ip] = 1.0
        side[ineg] = -1.0
    return hi


def v_xstab_vec(k: Constants, omega_z, phi, s_x, delta1, v_lo: float = 0.1, v_hi: float = 100.0,
                xtol: float = XTOL) -> np.ndarray:
    """V_Xstab on arrays (broadcasting), the same algorithm as StabilitySolver.v_xstab."""
    _check_range(v_lo, v_hi)
    w, phi, s, t1 = prepare(omega_z, phi, s_x, delta1)
    w, phi, s, t1 = np.broadcast_arrays(w, phi, s, t1)
    shape = w.shape
    w, phi, s, t1 = (np.ravel(x).astype(float) for x in (w, phi, s, t1))
    out = np.full(w.shape, np.nan)
    finite = np.isfinite(w) & np.isfinite(phi) & np.isfinite(s) & np.isfinite(t1)
    sk = k.sgn * k.K
    with np.errstate(all="ignore"):
        p = np.ones_like(s) if k.printed else s
        vstar = np.where((t1 < 0.0) & (w > 0.0) & (p > 0.0) & (s < 1.0), -k.L * w / t1, np.inf)
        seg = np.minimum(vstar, v_hi)
        aw = k.a * w
        g0 = k.ag + sk * k.a * w * w
        g1 = sk * w * t1
        g2 = np.full_like(w, sk * k.kfm)
        fast = finite & (phi >= 0.0) & (vstar > v_lo)
        fast &= _qmin_vec(g0, g1, g2, v_lo, seg) > 0.0
        fast &= _qmin_vec(aw * g0, 2.0 * k.wc * g0, k.wc * g1 - aw * g2, v_lo, seg) >= 0.0
        lo = np.full_like(w, v_lo)
        f_lo = numerator_vec(k, lo, w, phi, s, t1)
        f_hi = numerator_vec(k, seg, w, phi, s, t1)
    done = fast & (f_lo > 0.0)
    out[done] = v_lo
    never = fast & ~done & ~(f_hi > 0.0) & (seg >= v_hi)
    out[never] = np.inf
    root = fast & ~done & (f_hi > 0.0)
    if root.any():
        r = np.nonzero(root)[0]
        out[r] = _illinois_vec(k, lo[r], seg[r], f_lo[r], f_hi[r], xtol, w[r], phi[r], p[r], 1.0 - s[r], t1[r],
                               aw[r], g0[r], g1[r], g2[r])
    rest = finite & ~done & ~never & ~root
    if rest.any():
        r = np.nonzero(rest)[0]
        out[r] = _fallback(k, v_lo, v_hi, xtol, w[r], phi[r], s[r], t1[r])
    return out.reshape(shape)


def _qmin_vec(c0, c1, c2, lo, hi):
    """Minimum of c0 + c1·V + c2·V² over [lo, hi], element-wise."""
    m = np.minimum(c0 + lo * (c1 + c2 * lo), c0 + hi * (c1 + c2 * hi))
    with np.errstate(all="ignore"):
        v0 = -c1 / (2.0 * c2)
        inside = (c2 > 0.0) & (v0 > lo) & (v0 < hi)
        return np.where(inside, np.minimum(m, c0 - c1 * c1 / (4.0 * c2)), m)


@lru_cache(maxsize=64)
def solver(params: VehicleParams, equations: str = "corrected", v_lo: float = 0.1,
           v_hi: float = 100.0) -> StabilitySolver:
    """A cached StabilitySolver for these parameters."""
    return StabilitySolver(params, equations, v_lo, v_hi)
