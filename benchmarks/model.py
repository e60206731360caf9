"""Speed and agreement of V_Xstab against a plain baseline (2000-point grid + brentq).

States are drawn from the paper's region: |ω_z| ∈ [0.02, 0.5] 1/s, φ ∈ [0.1, 1], S_x ∈ [0, 0.5],
δ1 ∈ [−5°, 5°] (seeded, so every run measures the same states).
Run alone: ``python -m benchmarks.model [--quick]``.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from benchmarks import BenchRow, machine, median_us, print_rows, time_call

AREA = "model"
GRID_NODES = 2000


def states(n: int, seed: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n states (ω, φ, S_x, δ1) from the paper's region."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.02, 0.5, n), rng.uniform(0.1, 1.0, n), rng.uniform(0.0, 0.5, n),
            np.radians(rng.uniform(-5.0, 5.0, n)))


class Baseline:
    """The plain method: N on a 2000-node linear grid, brentq on the first sign change."""

    def __init__(self, params=None, equations: str = "corrected", v_lo: float = 0.1, v_hi: float = 100.0):
        from skid_monitor.core.model import VehicleParams
        from skid_monitor.core.model.equations import Constants

        self.k = Constants(params or VehicleParams.paper(), equations)
        self.v_lo, self.v_hi = v_lo, v_hi
        self.grid = np.linspace(v_lo, v_hi, GRID_NODES)

    def v_xstab(self, omega_z: float, phi: float, s_x: float, delta1: float) -> float:
        from scipy.optimize import brentq

        from skid_monitor.core.model.equations import eq23, eq23_vec, terms

        t = terms(self.k, abs(omega_z), phi, min(max(s_x, 0.0), 1.0), math.tan(delta1))
        n = eq23_vec(t, self.grid)[0]
        pos = np.flatnonzero(n > 0.0)
        if pos.size == 0:
            return math.inf
        j = int(pos[0])
        if j == 0:
            return self.v_lo
        return brentq(lambda v: eq23(t, v)[0], self.grid[j - 1], self.grid[j], xtol=1e-6)

    def batch(self, w, phi, s_x, delta1, chunk: int = 500) -> np.ndarray:
        """The same per state, with the grid evaluated for ``chunk`` states at once."""
        from scipy.optimize import brentq

        from skid_monitor.core.model.equations import eq23, eq23_vec, terms

        out = np.empty(len(w))
        g = self.grid[None, :]
        sc = np.clip(s_x, 0.0, 1.0)
        t1 = np.tan(delta1)
        k = self.k
        for i0 in range(0, len(w), chunk):
            sl = slice(i0, i0 + chunk)
            pos = eq23_vec(terms(k, np.abs(w[sl, None]), phi[sl, None], sc[sl, None], t1[sl, None]), g)[0] > 0
            anyp, j = np.asarray(pos.any(axis=1)), np.argmax(pos, axis=1)
            for r in range(pos.shape[0]):
                i = i0 + r
                if not anyp[r]:
                    out[i] = math.inf
                elif j[r] == 0:
                    out[i] = self.v_lo
                else:
                    ti = terms(k, abs(w[i]), phi[i], sc[i], t1[i])
                    out[i] = brentq(lambda v, ti=ti: eq23(ti, v)[0], self.grid[j[r] - 1], self.grid[j[r]], xtol=1e-6)
        return out


def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| with inf − inf counted as 0 (both say: never unstable)."""
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
    return np.where(np.isinf(a) & np.isinf(b), 0.0, d)


def _baseline_missed(ours, base, w, phi, s_x, delta1) -> np.ndarray:
    """States where the baseline answers higher than ours although N > 0 at our V_Xstab (verified here
    with the vectorised eq. (23)): its 2000-node grid stepped over a narrow band near tan Θ_B = 0."""
    from skid_monitor.core.model import evaluate

    with np.errstate(invalid="ignore"):
        lower = (ours < base - 1e-3) & np.isfinite(ours)
    n_at = evaluate(np.where(np.isfinite(ours), ours, 1.0), w, phi, s_x, delta1).n
    return lower & (n_at > 0)


def run(quick: bool = False) -> list[BenchRow]:
    """Scalar and batch timings of V_Xstab, the baseline beside them, and their agreement."""
    from skid_monitor.core.model import StabilityModel, epsilon_z, v_xstab

    rows: list[BenchRow] = []
    n_scalar = 300 if quick else 2000
    w, phi, sx, d1 = states(n_scalar)
    model = StabilityModel()
    base = Baseline()
    items = list(zip(w.tolist(), phi.tolist(), sx.tolist(), d1.tolist(), strict=True))

    def cycle(fn):
        it = iter(items * 4)
        return lambda: fn(*next(it))

    ours = median_us(time_call(cycle(model.v_xstab), repeat=n_scalar * 3, warmup=n_scalar // 2))
    theirs = median_us(time_call(cycle(base.v_xstab), repeat=n_scalar, warmup=20))
    rows.append(BenchRow(AREA, "v_xstab scalar (StabilitySolver), median", ours, "µs",
                         "2000-grid + brentq", theirs, "≤ 20 µs, ≥ 5× faster"))
    compiled = StabilityModel(backend="compiled")  # numba's kernel (estimator.backend: compiled)
    comp = median_us(time_call(cycle(compiled.v_xstab), repeat=n_scalar * 3, warmup=n_scalar // 2))
    rows.append(BenchRow(AREA, "v_xstab scalar, compiled (StabilityModel backend compiled), median", comp, "µs",
                         "Python reference (StabilitySolver)", ours))
    api = median_us(time_call(cycle(v_xstab), repeat=n_scalar * 3, warmup=n_scalar // 2))
    rows.append(BenchRow(AREA, "v_xstab scalar (module function), median", api, "µs"))
    it = iter(items * 4)
    ev = median_us(time_call(lambda: model.evaluate(15.0, *next(it)), repeat=n_scalar * 3))
    rows.append(BenchRow(AREA, "eq. (23) evaluate scalar, median", ev, "µs"))

    n_batch = 100_000
    bw, bphi, bsx, bd1 = states(n_batch, seed=3)
    t0 = time.perf_counter()
    ours_b = np.asarray(v_xstab(bw, bphi, bsx, bd1))
    t_ours = time.perf_counter() - t0
    n_base = 5_000 if quick else n_batch
    t0 = time.perf_counter()
    base_b = base.batch(bw[:n_base], bphi[:n_base], bsx[:n_base], bd1[:n_base])
    t_base = (time.perf_counter() - t0) * n_batch / n_base
    label = "2000-grid + brentq" + ("" if n_base == n_batch else f" ({n_base} states, scaled)")
    rows.append(BenchRow(AREA, "v_xstab batch of 100 000 states", t_ours, "s", label, t_base, "≤ 0.5 s"))
    t0 = time.perf_counter()
    epsilon_z(np.full(n_batch, 15.0), bw, bphi, bsx, bd1)
    rows.append(BenchRow(AREA, "epsilon_z batch of 100 000 states", time.perf_counter() - t0, "s"))

    d = _diff(ours_b[:n_base], base_b)
    missed = _baseline_missed(ours_b[:n_base], base_b, bw[:n_base], bphi[:n_base], bsx[:n_base], bd1[:n_base])
    rows.append(BenchRow(AREA, "max |ours − baseline| where the grid sees the band", float(np.max(d[~missed]))
                         * 1e3, "mm/s", target="≤ 1 mm/s"))
    rows.append(BenchRow(AREA, "states where baseline grid misses an N > 0 band", float(missed.sum()),
                         "states", target=f"of {n_base}; ours verified N(V_Xstab) > 0"))
    rows.append(BenchRow(AREA, "other states differing by > 1 mm/s", float(np.sum((d > 1e-3) & ~missed)),
                         "states", target="0"))
    sw, sphi, ssx, sd1 = (np.array(c) for c in zip(*items, strict=True))
    ours_s = np.array([model.v_xstab(*x) for x in items])
    base_s = np.array([base.v_xstab(*x) for x in items])
    ds = _diff(ours_s, base_s)
    ms = _baseline_missed(ours_s, base_s, sw, sphi, ssx, sd1)
    rows.append(BenchRow(AREA, "max |scalar − baseline| where the grid sees the band", float(np.max(ds[~ms]))
                         * 1e3, "mm/s", target=f"≤ 1 mm/s; {int(ms.sum())} of {len(items)} missed by grid"))
    dv = _diff(ours_b[:n_scalar], np.array([model.v_xstab(*x) for x in zip(
        bw[:n_scalar].tolist(), bphi[:n_scalar].tolist(), bsx[:n_scalar].tolist(), bd1[:n_scalar].tolist(),
        strict=True)]))
    rows.append(BenchRow(AREA, "max |batch − scalar|", float(np.max(dv)) * 1e3, "mm/s"))
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(machine())
    print_rows(run(quick="--quick" in argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
