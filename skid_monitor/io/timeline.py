"""PNG timeline of a run: speed vs V_Xstab, ε_z, slip, the angles β, δ1, α_r, the φ in use with its
±2σ band and source, and the flag (matplotlib Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from skid_monitor.core.result import CycleResult
from skid_monitor.errors import UserError

SKID_ANGLE_DEG = 5.0  # |α_r| above this is a skid (the project's definition, docs/MODEL.md)

PHI_SOURCE_COLORS = {"told": "C2", "learned": "C1", "prior": "0.6"}  # φ panel: the shading of each source
PHI_PANEL = "φ in use"  # the φ panel's y-label (its key in Drawn)

# What was drawn: {panel y-label: {line label: y values}}, read back from the axes; the φ panel also
# has, per source shaded, "source <name>": the shaded spans' edges [start, end, start, end, ...] (s).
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


def _runs(t: list[float], keys: list[str]) -> list[tuple[str, float, float]]:
    """(key, start, end) of each run of equal ``keys``; a run ends where the next one starts (the last at t[-1])."""
    out: list[tuple[str, float, float]] = []
    for i, k in enumerate(keys):
        if out and out[-1][0] == k:
            continue
        if out:
            out[-1] = (out[-1][0], out[-1][1], t[i])
        out.append((k, t[i], t[i]))
    if out:
        out[-1] = (out[-1][0], out[-1][1], t[-1])
    return out


def _phi_panel(ax: Any, t: list[float], results: Sequence[CycleResult]) -> None:
    """φ in use, its ±2σ band (where σ is known: none while nan), each source's spans as a strip of
    colour along the bottom."""
    import math

    phi = [r.phi for r in results]
    std = [r.phi_std if math.isfinite(r.phi_std) else math.nan for r in results]
    lo = [p - 2.0 * s for p, s in zip(phi, std, strict=True)]
    hi = [p + 2.0 * s for p, s in zip(phi, std, strict=True)]
    for source, s, e in _runs(t, [r.phi_source for r in results]):
        ax.axvspan(s, e, ymin=0.0, ymax=0.12, color=PHI_SOURCE_COLORS.get(source, "0.9"), alpha=0.8, lw=0,
                   label=f"source {source}")
    ax.fill_between(t, lo, hi, where=[x == x for x in std], color="C0", alpha=0.2, lw=0, label="φ ± 2σ")
    ax.plot(t, phi, label="φ", color="C0")
    ax.plot(t, lo, color="C0", lw=0.5, ls=":", label="φ − 2σ")
    ax.plot(t, hi, color="C0", lw=0.5, ls=":", label="φ + 2σ")
    finite = [x for x in [*phi, *hi] if math.isfinite(x)]
    ax.set_ylim(0.0, max([*finite, 1.0]) * 1.1)
    ax.set_ylabel(PHI_PANEL)
    handles, labels = ax.get_legend_handles_labels()
    entries = {k: h for k, h in zip(labels, handles, strict=True)  # one entry per source, however many spans
               if k not in ("φ − 2σ", "φ + 2σ")}
    ax.legend(list(entries.values()), [k.removeprefix("source ") for k in entries], loc="upper right",
              fontsize=8, ncol=5)


def _drawn_spans(ax: Any) -> dict[str, list[float]]:
    """The φ panel's source spans read back from its patches: {"source <name>": [start, end, ...]}."""
    out: dict[str, list[float]] = {}
    for p in ax.patches:
        label = str(p.get_label())
        if label.startswith("source "):
            x0, x1 = (float(x) for x in p.get_path().get_extents(p.get_patch_transform()).intervalx)
            out.setdefault(label, []).extend((x0, x1))
    return out


def plot_timeline(results: Sequence[CycleResult], path: str | Path, title: str = "") -> Drawn:
    """Write a 6-panel PNG: V and V_Xstab (km/h), ε_z (rad/s²), S_x, the angles β, δ1 and α_r (°)
    with the ±5° skid line of α_r, the φ in use with its ±2σ band (where σ is known) over the spans
    of its source (told, learned, prior) shaded, the published and raw flags; returns what each panel
    shows.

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

    fig, axes = plt.subplots(6, 1, sharex=True, figsize=(10, 11.5), height_ratios=(3, 2, 2, 2, 1.5, 1))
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
    _phi_panel(axes[4], t, results)
    fl = axes[5]
    fl.step(t, [1 if f else 0 for f in raw], where="post", color="0.6", label="raw (V > V_Xstab)")
    fl.step(t, [1 if f else 0 for f in flag], where="post", color="C3", label="skid_risk")
    fl.set_ylim(-0.1, 1.2)
    fl.set_yticks([0, 1])
    fl.set_ylabel("flag")
    fl.legend(loc="upper right", fontsize=8)
    fl.set_xlabel(f"t (s) from {t0:.3f}")
    for a in axes:
        for s, e in spans:
            a.axvspan(s, e, color="C3", alpha=0.15, lw=0)
        a.grid(True, lw=0.3)
    fig.suptitle(title or "skid monitor timeline")
    fig.tight_layout()
    drawn: Drawn = {a.get_ylabel(): {str(line.get_label()): [float(y) for y in line.get_ydata()]
                                     for line in a.get_lines()} for a in axes}
    drawn[PHI_PANEL].update(_drawn_spans(axes[4]))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return drawn
