"""The fleet's summary report (``fleet --report``): Markdown with two PNGs, from the whole dataset.

``report/report.md``: per vehicle the drives, km, skid-risk events and events per 1000 km, the
failed drives; ``report/events_per_vehicle.png``; ``report/margin.png``, the distribution of
V − V_Xstab over the cycles where V_Xstab is finite (positive: faster than the stability speed).
"""

from __future__ import annotations

import io
from typing import Any

from skid_monitor.fleet.dataset import CYCLES, DRIVES, EVENTS, Dataset

__all__ = ["write_report"]


def _png(ds: Dataset, rel: str, fig: Any) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    ds.fs.makedirs(ds.path("report"), exist_ok=True)
    with ds.fs.open(ds.path(rel), "wb") as f:
        f.write(buf.getvalue())


def write_report(url: str) -> list[str]:
    """Write the report of the dataset at ``url``; returns the written files' paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ds = Dataset(url)
    drives = ds.read_table(DRIVES, ["vehicle", "status", "distance_km", "path", "reason"]).to_pylist()
    evts = ds.read_table(EVENTS, ["vehicle"]).column("vehicle").to_pylist()
    cyc = ds.read_table(CYCLES, ["v_x", "v_xstab"])
    per: dict[str, dict[str, float]] = {}
    for d in drives:
        v = per.setdefault(d["vehicle"], {"drives": 0, "failed": 0, "km": 0.0, "events": 0})
        v["drives"] += 1
        v["failed"] += d["status"] != "ok"
        v["km"] += d["distance_km"] or 0.0
    for vehicle in evts:
        per.setdefault(vehicle, {"drives": 0, "failed": 0, "km": 0.0, "events": 0})["events"] += 1
    vehicles = sorted(per)
    lines = ["# Fleet report", "", f"{len(drives)} drives, {len(vehicles)} vehicles, {len(evts)} skid-risk events, "
             f"{sum(v['km'] for v in per.values()):.1f} km.", "",
             "| vehicle | drives | failed | km | events | events per 1000 km |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for name in vehicles:
        v = per[name]
        rate = f"{v['events'] / v['km'] * 1000:.1f}" if v["km"] > 0 else "–"
        lines.append(f"| {name} | {v['drives']:.0f} | {v['failed']:.0f} | {v['km']:.2f} | {v['events']:.0f} | {rate} |")
    failed = [d for d in drives if d["status"] != "ok"]
    if failed:
        lines += ["", "## Failed drives", ""] + [f"- `{d['path']}`: {d['reason']}" for d in failed]

    vx = cyc.column("v_x").to_numpy(zero_copy_only=False) if cyc.num_rows else np.zeros(0)
    vs = cyc.column("v_xstab").to_numpy(zero_copy_only=False) if cyc.num_rows else np.zeros(0)
    margin = vx - vs
    margin = margin[np.isfinite(margin)]
    lines += ["", "## V − V_Xstab", "",
              f"{margin.size} cycles with a finite V_Xstab"
              + (f"; {np.mean(margin > 0) * 100:.1f} % of them above it, median {np.median(margin):.2f} m/s."
                 if margin.size else "."), "",
              "![events per vehicle](events_per_vehicle.png)", "", "![V − V_Xstab](margin.png)", ""]

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    x = np.arange(len(vehicles))
    axes[0].bar(x, [per[n]["events"] for n in vehicles], color="tab:red")
    axes[0].set_ylabel("skid-risk events")
    axes[1].bar(x, [per[n]["events"] / per[n]["km"] * 1000 if per[n]["km"] > 0 else 0.0 for n in vehicles])
    axes[1].set_ylabel("events per 1000 km")
    for ax in axes:
        ax.set_xticks(x, vehicles, rotation=30, ha="right")
    fig.tight_layout()
    _png(ds, "report/events_per_vehicle.png", fig)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.6))
    if margin.size:
        lo, hi = np.percentile(margin, [0.5, 99.5])
        bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 60)
        ax.hist(np.clip(margin, bins[0], bins[-1]), bins=list(bins), color="tab:blue")
    ax.axvline(0.0, color="k", lw=1)
    ax.set_xlabel("V − V_Xstab (m/s)")
    ax.set_ylabel("cycles")
    fig.tight_layout()
    _png(ds, "report/margin.png", fig)
    plt.close(fig)

    with ds.fs.open(ds.path("report/report.md"), "w", encoding="utf-8") as f:
        f.write("\n".join(lines))
    return [ds.path(p) for p in ("report/report.md", "report/events_per_vehicle.png", "report/margin.png")]

