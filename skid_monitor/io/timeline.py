"""PNG timeline of a run: speed vs V_Xstab, ε_z, slip, the angles β, δ1, α_r, and the flag (matplotlib Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from skid_monitor.core.result import CycleResult
from skid_monitor.errors import UserError

SKID_ANGLE_DEG = 5.0  # |α_r| above this is a skid (the project's definition, docs/MODEL.md)

# What was drawn: {panel y-label: {line label: y values}}, read back from the axes.
Drawn = dict[str, dict[str, list[float]]]


def _spans(t: list[float], flags: list[bool]) -> list[tuple[float, float]]:
    out, start = [], None
    for ti, f in zip(t, flags, strict=True):
        if f and start is None:
            start = ti
        elif not f and start is not None:
            out.append((start, ti))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return out


def plot_timeline(results: Sequence[CycleResult], path: str | Path, title: str = "") -> Drawn:
    """Write a 5-panel PNG: V and V_Xstab (km/h), ε_z (rad/s²), S_x, the angles β, δ1 and α_r (°)
    with the ±5° skid line of α_r, the published and raw flags; returns what each panel shows.

    Time is seconds from the first cycle; flagged spans are shaded in every panel. V_Xstab = +inf
    is drawn at the top edge of the speed panel. β is REP-103 signed; δ1 and α_r (the rear axle's
    δ2) are oriented as in MODEL.md (> 0: sliding outwards), so α_r above +5° is an oversteer skid.
    """
    import matplotlib

    matplotlib.use("Agg")
    import math

    import matplotlib.pyplot as plt

    if not results:
        raise UserError("nothing to plot: no cycle results")
    t0 = results[0].t
    t = [r.t - t0 for r in results]
    v = [r.v_x * 3.6 for r in results]
    finite_v = [x for x in v if math.isfinite(x)]
    top = max([*finite_v, 10.0]) * 1.3
    vs = [min(r.v_xstab * 3.6, top) if not math.isnan(r.v_xstab) else math.nan for r in results]
    flag = [bool(r.skid_risk) for r in results]
    raw = [bool(r.raw_risk) for r in results]
    spans = _spans(t, flag)
    deg = 180.0 / math.pi

    fig, axes = plt.subplots(5, 1, sharex=True, figsize=(10, 10), height_ratios=(3, 2, 2, 2, 1))
    ax = axes[0]
    ax.plot(t, v, label="V (km/h)", color="C0")
    ax.plot(t, vs, label="V_Xstab (km/h, clipped)", color="C3")
    ax.set_ylim(0, top)
    ax.set_ylabel("km/h")
    ax.legend(loc="upper right", fontsize=8)
    axes[1].plot(t, [r.epsilon_z for r in results], label="ε_z", color="C2")
    axes[1].axhline(0.0, color="k", lw=0.5, label="_zero")
    axes[1].set_ylabel("ε_z (rad/s²)")
    axes[2].plot(t, [r.slip_ratio for r in results], label="S_x", color="C1")
    axes[2].set_ylabel("slip ratio")
    axes[2].legend(loc="upper right", fontsize=8)
    ang = axes[3]
    ang.plot(t, [r.sideslip_angle * deg for r in results], label="β", color="C0")
    ang.plot(t, [r.front_slip_angle * deg for r in results], label="δ1", color="C4", lw=0.8)
    ang.plot(t, [r.rear_slip_angle * deg for r in results], label="α_r", color="C3")
    for sign in (1.0, -1.0):
        ang.axhline(sign * SKID_ANGLE_DEG, color="C3", ls="--", lw=0.8,
                    label=f"|α_r| = {SKID_ANGLE_DEG:g}° (skid)" if sign > 0 else "_skid_neg")
    ang.set_ylabel("angle (°)")
    ang.legend(loc="upper right", fontsize=8, ncol=4)
    axes[4].step(t, [1 if f else 0 for f in raw], where="post", color="0.6", label="raw (V > V_Xstab)")
    axes[4].step(t, [1 if f else 0 for f in flag], where="post", color="C3", label="skid_risk")
    axes[4].set_ylim(-0.1, 1.2)
    axes[4].set_yticks([0, 1])
    axes[4].set_ylabel("flag")
    axes[4].legend(loc="upper right", fontsize=8)
    axes[4].set_xlabel(f"t (s) from {t0:.3f}")
    for a in axes:
        for s, e in spans:
            a.axvspan(s, e, color="C3", alpha=0.15, lw=0)
        a.grid(True, lw=0.3)
    fig.suptitle(title or "skid monitor timeline")
    fig.tight_layout()
    drawn: Drawn = {a.get_ylabel(): {str(line.get_label()): [float(y) for y in line.get_ydata()]
                                     for line in a.get_lines()} for a in axes}
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return drawn
