"""``skid-monitor fig2``: the paper's Fig. 2 (a–f) and V_Xstab curves from the model, as PNG."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from skid_monitor.errors import UserError, make_output_dir

# Values the paper does not give for each panel (stated in every panel's title).
PHI = 0.2  # slippery road, as in the paper's V_Xstab = 0…24 km/h remark
SX = 0.2
DELTAS_DEG = (0.0, 1.0, 2.0, 3.0, 5.0)  # ε_z panels: the paper's region δ1 ≥ 0 (see v_xstab.png for < 0)
SPEEDS = (5.0, 20.0, 35.0)  # m/s, the paper's line styles for c–e
STYLES = ("-", "--", ":")
LEGEND = {"c": "lower left", "f": "lower right"}  # fixed legend places (loc="best" is slow)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default=".", metavar="DIR", help="directory for the PNG files (default: .)")
    parser.add_argument("--equations", choices=("corrected", "printed"), default="corrected",
                        help="eq. (4)/(23) as corrected in MODEL.md (default) or as printed")
    parser.add_argument("--params", metavar="FILE", help="ROS 2 parameter file with the vehicle (default: paper's)")
    parser.add_argument("--phi", type=float, default=PHI,
                        help=f"grip coefficient for panels a, b, d, e, f (default {PHI})")
    parser.add_argument("--dpi", type=int, default=110, help="resolution of the PNG files (default 110)")


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from skid_monitor.core.model import VehicleParams, epsilon_z, v_xstab
    from skid_monitor.io.param_files import load_params_file

    if not (math.isfinite(args.phi) and 0.0 < args.phi <= 2.0):
        raise UserError(f"--phi must be in (0, 2], got {args.phi:g}")
    if not 20 <= args.dpi <= 600:
        raise UserError(f"--dpi must be between 20 and 600, got {args.dpi}")
    car = VehicleParams.from_params(load_params_file(args.params)) if args.params else VehicleParams.paper()
    out = make_output_dir(args.out)
    eq = args.equations
    phi = args.phi
    rad = np.radians
    eps_label = "ε_z = dω_z/dt (rad/s²)"
    written: list[Path] = []

    def eps(v, w, ph, sx, d1):
        return epsilon_z(v, w, ph, sx, d1, car, eq)

    def panel_v(ax, w: float, title: str) -> None:
        v = np.linspace(0.5, 40.0, 400)
        for d in DELTAS_DEG:
            ax.plot(v, eps(v, w, phi, SX, rad(d)), label=f"δ1 = {d:g}°")
        ax.set_xlabel("V_X1 (m/s)")
        ax.set_title(f"{title}: ε_z(V) at ω_z = {w:g} 1/s\nφ = {phi:g}, S_x = {SX:g}", fontsize=9)

    def panel_a(ax):
        panel_v(ax, 0.1, "a")

    def panel_b(ax):
        panel_v(ax, 0.01, "b")

    def panel_c(ax):
        ph = np.linspace(0.1, 1.0, 300)
        for v, ls in zip(SPEEDS, STYLES, strict=True):
            ax.plot(ph, eps(v, 0.2, ph, SX, rad(2.0)), ls, color="k", label=f"V = {v:g} m/s")
        ax.set_xlabel("grip coefficient φ")
        ax.set_title(f"c: ε_z(φ) at ω_z = 0.2 1/s\nS_x = {SX:g}, δ1 = 2°", fontsize=9)

    def panel_d(ax):
        panel_v(ax, 0.5, "d")

    def panel_e(ax):
        w = np.linspace(0.01, 1.0, 300)
        for d, color in zip((0.0, 2.0, 5.0), ("C0", "C1", "C2"), strict=True):
            for v, ls in zip(SPEEDS, STYLES, strict=True):
                ax.plot(w, eps(v, w, phi, SX, rad(d)), ls, color=color, label=f"δ1 = {d:g}°, V = {v:g} m/s")
        ax.set_xlabel("yaw rate ω_z (1/s)")
        ax.set_title(f"e: ε_z(ω_z), V = 5 (—), 20 (--), 35 (··) m/s\nφ = {phi:g}, S_x = {SX:g}", fontsize=9)

    def panel_f(ax):
        s = np.linspace(0.0, 0.95, 300)
        for d in DELTAS_DEG:
            ax.plot(s, eps(20.0, 0.2, phi, s, rad(d)), label=f"δ1 = {d:g}°")
        ax.set_xlabel("drive slip S_x")
        ax.set_title(f"f: ε_z(S_x) at V = 20 m/s, ω_z = 0.2 1/s\nφ = {phi:g}", fontsize=9)

    panels = {"a": panel_a, "b": panel_b, "c": panel_c, "d": panel_d, "e": panel_e, "f": panel_f}
    note = f"{eq} equations; gaps: D ≤ 0 (model singular)"

    def finish(ax, name: str) -> None:
        ys = np.concatenate([np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()])
        ys = ys[np.isfinite(ys)]
        if ys.size:  # robust limits: a blow-up next to D = 0 must not flatten the other curves
            lo, hi = np.percentile(ys, [0.5, 99.5])
            pad = 0.08 * max(hi - lo, 1e-6)
            ax.set_ylim(min(lo, 0.0) - pad, max(hi, 0.0) + pad)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_ylabel(eps_label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6 if len(ax.get_lines()) > 7 else 7, loc=LEGEND.get(name, "upper left"))

    for name, draw in panels.items():
        fig, ax = plt.subplots(figsize=(6.0, 4.2))
        draw(ax)
        finish(ax, name)
        fig.text(0.99, 0.01, note, ha="right", va="bottom", fontsize=6, color="0.4")
        fig.subplots_adjust(left=0.14, right=0.97, bottom=0.14, top=0.86)
        path = out / f"fig2{name}.png"
        fig.savefig(path, dpi=args.dpi)
        plt.close(fig)
        written.append(path)

    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    for ax, (name, draw) in zip(axes.flat, panels.items(), strict=True):
        draw(ax)
        finish(ax, name)
    fig.suptitle(f"Fig. 2 from eq. (23) — angular acceleration in the plane of the road ({note})", fontsize=11)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.07, top=0.88, wspace=0.28, hspace=0.42)
    path = out / "fig2.png"
    fig.savefig(path, dpi=args.dpi)
    plt.close(fig)
    written.append(path)

    # V_Xstab against δ1 for several yaw rates, on a slippery and a dry road
    d = np.linspace(-5.0, 10.0, 301)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, ph in zip(axes, (0.2, 0.8), strict=True):
        for w in (0.05, 0.1, 0.2, 0.5):
            vs = v_xstab(w, ph, SX, rad(d), car, eq) * 3.6
            ax.plot(d, np.where(np.isfinite(vs), vs, np.nan), label=f"ω_z = {w:g} 1/s")
        ax.set_xlabel("front-axle slip angle δ1 (deg)")
        ax.set_title(f"V_Xstab(δ1), φ = {ph:g}, S_x = {SX:g}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        ax.set_ylim(0, 360)
    axes[0].set_ylabel("V_Xstab (km/h); above it a starting skid grows")
    fig.text(0.99, 0.01, f"{eq} equations; search range 0.1…100 m/s, missing: no V_Xstab (stable up to 360 km/h)",
             ha="right", va="bottom", fontsize=6, color="0.4")
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.13, top=0.92, wspace=0.06)
    path = out / "v_xstab.png"
    fig.savefig(path, dpi=args.dpi)
    plt.close(fig)
    written.append(path)

    for p in written:
        print(p)
    return 0
