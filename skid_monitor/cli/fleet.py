"""``skid-monitor fleet DRIVE… --out URL``: many CAN logs and bags through the monitor on Dask.

The output is a Parquet dataset (skid_monitor.fleet.dataset): cycles/ (partitioned by vehicle and
day), events/, drives/, and with ``--report`` report/ (Markdown + PNGs). A re-run skips the drives
whose input bytes and parameters are unchanged.
"""

from __future__ import annotations

import argparse
import sys

from skid_monitor.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("drives", nargs="*", metavar="DRIVE",
                        help="CAN log (.asc .blf .log .trc .csv .mf4) or bag (.mcap .db3 .bag, rosbag2 folder): "
                             "paths, globs or fsspec URLs")
    parser.add_argument("--manifest", action="append", default=[], metavar="FILE",
                        help="YAML or CSV list of drives (path, vehicle, profile, dbc, signals, params, phi); "
                             "repeatable")
    parser.add_argument("--out", required=True, metavar="URL", help="the dataset's folder (path or fsspec URL)")
    src = parser.add_argument_group("defaults for drives that do not set them")
    src.add_argument("--vehicle", default="", metavar="ID", help="vehicle id (default: the drive's parent folder)")
    src.add_argument("--profile", default="", metavar="NAME", help="shipped CAN profile (bmw_e9x, toyota)")
    src.add_argument("--dbc", default="", metavar="FILE", help="DBC file (with --signals)")
    src.add_argument("--signals", default="", metavar="MAP", help="YAML signal map (with --dbc)")
    src.add_argument("--params", default="", metavar="FILE", help="ROS 2 parameter file")
    src.add_argument("--phi", type=float, default=None, help="grip coefficient φ of the road")
    run_g = parser.add_argument_group("scheduling")
    run_g.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of the embedded Dask cluster (default: the cores; 1: in this process)")
    run_g.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="an existing Dask cluster's scheduler, e.g. tcp://host:8786")
    run_g.add_argument("--dashboard", default=":8787", metavar="ADDR",
                       help="the embedded scheduler's dashboard address (default :8787, another port if taken)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the drives that failed, even when unchanged")
    parser.add_argument("--report", action="store_true", help="write report/report.md with its PNGs")


def run(args: argparse.Namespace) -> int:
    from skid_monitor.fleet.build import build_fleet
    from skid_monitor.fleet.manifest import Drive, expand, read_manifest

    if not args.drives and not args.manifest:
        raise UserError("no drives: give DRIVE paths or globs, or --manifest FILE")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be ≥ 1, got {args.workers}")
    if args.scheduler and args.workers is not None:
        raise UserError("--workers is for the embedded cluster; an existing one (--scheduler) has its own")
    base = Drive("", vehicle=args.vehicle, profile=args.profile, dbc=args.dbc, signals=args.signals,
                 params=args.params, phi=args.phi)
    drives = expand(args.drives, base)
    seen = {d.path for d in drives}
    for m in args.manifest:
        for d in read_manifest(m, base):
            if d.path not in seen:
                seen.add(d.path)
                drives.append(d)
    if not drives:
        raise UserError("no drives found")
    fleet = build_fleet(drives, args.out, workers=args.workers, scheduler=args.scheduler,
                        dashboard=args.dashboard or None, retry_failed=args.retry_failed)
    for line in fleet.lines():
        print(line)
    if args.report:
        from skid_monitor.fleet.report import write_report

        for path in write_report(args.out):
            print(f"  wrote {path}")
    if fleet.failed:
        print(f"skid-monitor fleet: error: {len(fleet.failed)} drive(s) failed (reasons above and in the "
              "drives table)", file=sys.stderr)
    return 1 if fleet.failed else 0
