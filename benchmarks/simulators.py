"""The two truth simulators' speed: CPU seconds per scenario run on ``vehicle_dynamics_std`` (fixed-step RK4,
1 kHz) and ``vehicle_dynamics_mb`` (``solve_ivp``), one scenario of each kind of the catalogue.

    python -m benchmarks.simulators [--all]

Prints one row per scenario (CPU s of the simulation with its sensors, simulated s, CPU s per simulated
s, the mb solver's right-hand-side evaluations) and the means. Not a test: figures for the README.
"""

from __future__ import annotations

import argparse
import statistics
import time


def main(argv: list[str] | None = None) -> int:
    from skid_monitor.sim.multibody import simulate_mb
    from skid_monitor.sim.scenarios import catalogue
    from skid_monitor.sim.simulator import simulate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="every scenario of the catalogue (default: one per kind)")
    args = ap.parse_args(argv)
    seen: set[str] = set()
    cat = []
    for sc in catalogue():
        if args.all or sc.kind not in seen:
            seen.add(sc.kind)
            cat.append(sc)
    simulate(cat[0])  # imports and caches outside the timing
    simulate_mb(cat[0])
    print(f"{'scenario':40s} {'std cpu s':>9s} {'mb cpu s':>9s} {'mb sim s':>8s} {'mb cpu/sim':>10s} {'mb nfev':>8s}")
    per: dict[str, list[float]] = {"std": [], "mb": []}
    for sc in cat:
        t0 = time.process_time()
        simulate(sc)
        t1 = time.process_time()
        run = simulate_mb(sc)
        t2 = time.process_time()
        per["std"].append(t1 - t0)
        per["mb"].append(t2 - t1)
        sim_s = float(run.truth.t[-1])
        print(f"{sc.name:40s} {t1 - t0:9.2f} {t2 - t1:9.2f} {sim_s:8.2f} {(t2 - t1) / max(sim_s, 1e-9):10.3f} "
              f"{run.notes.get('nfev', 0):8.0f}")
    print(f"{'mean':40s} {statistics.fmean(per['std']):9.2f} {statistics.fmean(per['mb']):9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
