#!/usr/bin/env python3
"""Write the fleet example of docs/RESULTS.md: 12 simulated CAN drives of three vans, the sample bag, a corrupt log.

Each van drives four times the power oversteer of ``skid_monitor.sim.can_drive.simulated_drive``
(BMW E9x profile, candump ``.log``; seeds 1–4 van-01, 5–8 van-02, 9–12 van-03) on its own road
(φ 0.3 / 0.5 / 0.9 in the manifest); the bundled sample bag is a fourth vehicle (car-07); 2000
random bytes named ``logs/van-02/drive13.blf`` are the drive that fails. Deterministic except those
bytes. Then:

    PYTHONPATH=. python tools/make_fleet_example.py /tmp/flr
    cd /tmp/flr && skid-monitor fleet --manifest fleet.csv --profile bmw_e9x --out fleet-out --report

With ``--markdown FILE`` (docs/RESULTS.md) it also runs those commands (and the unchanged re-run)
and the DuckDB queries of ``QUERIES`` on the dataset, and writes what they print as the section
``fleet example`` of FILE, headed by this command, the machine and the date.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

import can

from skid_monitor.sim.can_drive import simulated_drive

VANS = (("van-01", 0.3), ("van-02", 0.5), ("van-03", 0.9))  # vehicle, φ of its road
DRIVES_PER_VAN = 4
SAMPLE_BAG = Path(__file__).resolve().parents[1] / "skid_monitor" / "data" / "sample_drive.mcap"
FLEET = ["fleet", "--manifest", "fleet.csv", "--profile", "bmw_e9x", "--out", "fleet-out"]
QUERIES = (
    ("which vehicles had skid-risk events on roads below μ 0.4 (φ in use during the event)",
     "SELECT vehicle, count(*) AS events, round(min(phi), 2) AS phi, round(min(min_margin), 2) AS worst_margin\n"
     "FROM 'fleet-out/events/*.parquet' WHERE phi < 0.4 GROUP BY vehicle ORDER BY vehicle;"),
    ("events per 1000 km per vehicle (the simulated drives are short: hence the large rates)",
     "WITH km AS (SELECT vehicle, sum(distance_km) AS km FROM 'fleet-out/drives/*.parquet'\n"
     "            WHERE status = 'ok' GROUP BY vehicle),\n"
     "     ev AS (SELECT vehicle, count(*) AS events FROM 'fleet-out/events/*.parquet' GROUP BY vehicle)\n"
     "SELECT vehicle, round(km, 3) AS km, coalesce(events, 0) AS events,\n"
     "       round(coalesce(events, 0) / km * 1000) AS per_1000_km\n"
     "FROM km LEFT JOIN ev USING (vehicle) ORDER BY vehicle;"),
    ("the drives that failed, and why",
     "SELECT path, reason FROM 'fleet-out/drives/*.parquet' WHERE status <> 'ok';"),
    ("per vehicle and day (hive partitions of cycles/): cycles, and the share with V above V_Xstab",
     "SELECT vehicle, day, count(*) AS cycles, round(100 * avg((v_x > v_xstab)::INT), 1) AS pct_above_v_xstab\n"
     "FROM read_parquet('fleet-out/cycles/**/*.parquet', hive_partitioning = true)\n"
     "GROUP BY ALL ORDER BY ALL;"),
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder to write (logs/ and fleet.csv; replaced if there)")
    ap.add_argument("--markdown", metavar="FILE", help="also run the example and write the 'fleet example' "
                    "section of this document (docs/RESULTS.md)")
    ns = ap.parse_args(argv)
    out = ns.out
    shutil.rmtree(out / "logs", ignore_errors=True)
    rows = ["path,vehicle,phi"]
    for k, (van, phi) in enumerate(VANS):
        for j in range(DRIVES_PER_VAN):
            seed = DRIVES_PER_VAN * k + j + 1
            rel = f"logs/{van}/drive{seed:02d}.log"
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            with can.Logger(str(out / rel)) as log:
                for msg in simulated_drive("bmw_e9x", seed=seed)[2]:
                    log.on_message_received(msg)
            rows.append(f"{rel},{van},{phi}")
    (out / "logs" / "van-02" / "drive13.blf").write_bytes(os.urandom(2000))
    rows.append("logs/van-02/drive13.blf,van-02,0.5")
    shutil.copy(SAMPLE_BAG, out / "logs" / "sample_drive.mcap")
    rows.append("logs/sample_drive.mcap,car-07,")
    (out / "fleet.csv").write_text("\n".join(rows) + "\n")
    print(f"wrote {len(rows) - 1} drives and {out / 'fleet.csv'}")
    if ns.markdown:
        write_markdown(Path(ns.markdown), out, argv if argv is not None else sys.argv[1:])
        print(f"wrote section 'fleet example' of {ns.markdown}")
    return 0


def _fleet(out: Path, extra: list[str]) -> str:
    """``skid-monitor fleet`` on the example (its folder as working directory): what it prints, the
    example's folder shown as '.'."""
    if "--report" in extra:  # the first run: a fresh dataset
        shutil.rmtree(out / "fleet-out", ignore_errors=True)
    p = subprocess.run([sys.executable, "-m", "skid_monitor", *FLEET, *extra], cwd=out, capture_output=True,
                       text=True, check=False)
    text = (p.stdout + p.stderr).replace(str(out.resolve()), ".").rstrip()
    return f"$ skid-monitor {' '.join(FLEET + extra)}\n{text}\n(exit status {p.returncode})"


def _query(out: Path, sql: str) -> list[str]:
    """The rows of ``sql`` on the example's dataset as a Markdown table."""
    import duckdb

    from skid_monitor.io.generated_docs import md_table

    here = Path.cwd()
    os.chdir(out)
    try:
        rel = duckdb.sql(sql)
        head, rows = list(rel.columns), rel.fetchall()
    finally:
        os.chdir(here)
    return md_table(head, [[str(c).replace(str(out.resolve()), ".") for c in row] for row in rows])


def write_markdown(path: Path, out: Path, argv: list[str]) -> None:
    """Run the example and write its section of the document ``path``."""
    from skid_monitor.io.generated_docs import header, versions, write_section

    first = _fleet(out, ["--report"])
    again = _fleet(out, [])
    how = ("What the commands print, and the queries' rows, are deterministic (the simulated drives are "
           "seeded); the Dask port and the order of some lines are not. No timing is reported.")
    cmd = "PYTHONPATH=. python tools/make_fleet_example.py " + " ".join(argv)
    lines = ["## The fleet example", "", *header(cmd, versions(("skid_monitor", "dask", "distributed", "pyarrow",
                                                                "duckdb")), how), "",
             f"{DRIVES_PER_VAN * len(VANS)} simulated CAN drives of {len(VANS)} vans (the power oversteer of "
             "`skid_monitor.sim.can_drive.simulated_drive`, one seed per drive, φ "
             + " / ".join(f"{phi:g}" for _, phi in VANS) + " per van), the bundled sample bag as a fourth "
             "vehicle (car-07) and 2000 random bytes named `drive13.blf` (the drive that fails); "
             "`tools/make_fleet_example.py` writes them and `fleet.csv`. The first run, then the unchanged "
             "re-run (which skips every drive and writes nothing):", "",
             "```", first, again, "```", "",
             "DuckDB reads the dataset as it is (`duckdb.sql(\"…\")` in Python, or the `duckdb` shell):", ""]
    for what, sql in QUERIES:
        lines += ["```sql", f"-- {what}", sql, "```", "", *_query(out, sql), ""]
    write_section(path, "Results", "fleet example", "\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
