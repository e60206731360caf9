#!/usr/bin/env python3
"""Write the README's fleet example: 12 simulated CAN drives of three vans, the sample bag, a corrupt log.

Each van drives four times the power oversteer of ``skid_monitor.can.encode.simulated_drive``
(BMW E9x profile, candump ``.log``; seeds 1–4 van-01, 5–8 van-02, 9–12 van-03) on its own road
(φ 0.3 / 0.5 / 0.9 in the manifest); the bundled sample bag is a fourth vehicle (car-07); 2000
random bytes named ``logs/van-02/drive13.blf`` are the drive that fails. Deterministic except those
bytes. Then, as in the README:

    PYTHONPATH=. python tools/make_fleet_example.py /tmp/flr
    cd /tmp/flr && skid-monitor fleet --manifest fleet.csv --profile bmw_e9x --out fleet-out --report
"""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

import can

from skid_monitor.can.encode import simulated_drive

VANS = (("van-01", 0.3), ("van-02", 0.5), ("van-03", 0.9))  # vehicle, φ of its road
DRIVES_PER_VAN = 4
SAMPLE_BAG = Path(__file__).resolve().parents[1] / "skid_monitor" / "data" / "sample_drive.mcap"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder to write (logs/ and fleet.csv; replaced if there)")
    out = ap.parse_args(argv).out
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
