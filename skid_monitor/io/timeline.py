"""PNG timeline of a run: speed vs V_Xstab, ε_z, slip, and the skid-risk flag (matplotlib Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from skid_monitor.core.result import CycleResult
from skid_monitor.errors import UserError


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


def plot_timeline(results: Sequence[CycleResult], path: str | Path, title: str = "") -> None:
    """Write a 4-panel PNG: V and V_Xstab (km/h), ε_z (rad/s²), S_x and δ1, the published and raw flags.

    Time is seconds from the first cycle; flagged spans are shaded in every panel. V_Xstab = +inf
    is drawn at the top edge of the speed panel.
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

    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(10, 8), height_ratios=(3, 2, 2, 1))
    ax = axes[0]
    ax.plot(t, v, label="V (km/h)", color="C0")
    ax.plot(t, vs, label="V_Xstab (km/h, clipped)", color="C3")
    ax.set_ylim(0, top)
    ax.set_ylabel("km/h")
    ax.legend(loc="upper right", fontsize=8)
    axes[1].plot(t, [r.epsilon_z for r in results], color="C2")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("ε_z (rad/s²)")
    axes[2].plot(t, [r.slip_ratio for r in results], label="S_x", color="C1")
    axes[2].plot(t, [r.front_slip_angle for r in results], label="δ1 (rad)", color="C4")
    axes[2].set_ylabel("slip")
    axes[2].legend(loc="upper right", fontsize=8)
    axes[3].step(t, [1 if f else 0 for f in raw], where="post", color="0.6", label="raw (V > V_Xstab)")
    axes[3].step(t, [1 if f else 0 for f in flag], where="post", color="C3", label="skid_risk")
    axes[3].set_ylim(-0.1, 1.2)
    axes[3].set_yticks([0, 1])
    axes[3].set_ylabel("flag")
    axes[3].legend(loc="upper right", fontsize=8)
    axes[3].set_xlabel(f"t (s) from {t0:.3f}")
    for a in axes:
        for s, e in spans:
            a.axvspan(s, e, color="C3", alpha=0.15, lw=0)
        a.grid(True, lw=0.3)
    fig.suptitle(title or "skid monitor timeline")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
