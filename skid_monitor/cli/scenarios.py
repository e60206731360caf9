"""``skid-monitor scenarios``: the simulated scenario benchmark (monitor vs ESC-style baseline)."""

from __future__ import annotations

import argparse
import fnmatch
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skid_monitor.errors import UserError, make_output_dir

if TYPE_CHECKING:
    from skid_monitor.sim.scenarios import Scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--jobs", "-j", type=int, default=1, metavar="N", help="parallel processes (default 1)")
    parser.add_argument("--out", metavar="DIR", help="write scenarios.csv (one row per scenario, simulator, seed "
                        "and φ pass) and summary.md (the summary as a Markdown table) here")
    parser.add_argument("--only", metavar="PATTERN", action="append",
                        help="run only scenarios whose name matches (glob, or a substring); repeatable")
    parser.add_argument("--quick", action="store_true", help="a small subset: one scenario of each kind")
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
    parser.add_argument("--seeds", metavar="N,N,...", help="several sensor-noise seeds, e.g. 0,1,2 (each scenario "
                        "simulated once, its sensors drawn per seed; the table pools them); replaces --seed")
    parser.add_argument("--sim", choices=("std", "mb", "both"), default="std",
                        help="simulator: std (vehicle_dynamics_std, single-track drift; default), mb "
                        "(vehicle_dynamics_mb, multi-body), or both side by side")
    parser.add_argument("--phi-unknown", action="store_true",
                        help="also a second pass with phi left at its default (not told the road's μ; "
                        "road_friction samples dropped), side by side with the first")
    parser.add_argument("--sensors", choices=("realistic", "no-roll", "ideal"), default="realistic",
                        help="sensor model: realistic (default), no-roll (no IMU gravity leakage from body "
                        "roll/pitch), ideal (no noise, bias or quantisation)")
    parser.add_argument("--params", metavar="FILE", help="monitor parameter file (ROS 2 YAML) on top of the "
                        "simulated car's vehicle parameters")
    parser.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                        help="override one monitor parameter (YAML value), e.g. --set monitor.hysteresis=0.3")


def _select(cat: list[Scenario], args: argparse.Namespace) -> list[Scenario]:
    """The scenarios of ``cat`` that --only and --quick select; UserError when none matches."""
    if args.only:
        pats = args.only
        cat = [s for s in cat if any(fnmatch.fnmatch(s.name, p) or p in s.name for p in pats)]
        if not cat:
            raise UserError(f"no scenario matches {', '.join(pats)} (see --list)")
    if args.quick:
        seen: set[str] = set()
        quick = []
        for s in cat:
            if s.kind not in seen:
                seen.add(s.kind)
                quick.append(s)
        cat = quick
    return cat


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Monitor parameters from --params, then --set (unchecked: the scenario run validates them)."""
    from skid_monitor.core.params import SPECS
    from skid_monitor.io.param_files import read_params_file, yaml_value

    out: dict[str, Any] = read_params_file(args.params) if args.params else {}
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UserError(f"--set expects NAME=VALUE, got {item!r}")
        if name not in SPECS:
            raise UserError(f"unknown parameter {name!r}")
        out[name] = yaml_value(value, f"--set {name}")
    return out


def _seeds(args: argparse.Namespace) -> list[int]:
    """--seeds N,N,... (or --seed N): the noise seeds; UserError on a bad list."""
    if not args.seeds:
        return [args.seed]
    try:
        seeds = [int(x) for x in args.seeds.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"--seeds expects integers separated by commas, got {args.seeds!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise UserError(f"--seeds expects distinct non-negative integers, got {args.seeds!r}")
    return seeds


def run(args: argparse.Namespace) -> int:
    from skid_monitor.sim.scenarios import SENSOR_MODELS, catalogue, evaluate

    if args.jobs < 1:
        raise UserError(f"--jobs must be ≥ 1, got {args.jobs}")
    cat = _select(catalogue(), args)
    if args.list:
        for s in cat:
            print(f"{s.name:40s} {s.kind:18s} {s.description}")
        return 0
    overrides = _overrides(args)
    seeds = _seeds(args)
    sims = ("std", "mb") if args.sim == "both" else (args.sim,)
    passes = ("known", "unknown") if args.phi_unknown else ("known",)
    out_dir = Path(args.out) if args.out else None
    if out_dir is not None:
        make_output_dir(out_dir)

    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(cat) * len(sims), unit="scenario", file=sys.stderr, leave=False)
    report = evaluate(cat, overrides or None, jobs=args.jobs, seed=seeds[0],
                      progress=(lambda r: bar.update(1)) if bar else None, sensors=SENSOR_MODELS[args.sensors],
                      sims=sims, seeds=seeds, passes=passes)
    if bar is not None:
        bar.close()
    if args.sensors != "realistic":
        print(f"sensor model: {args.sensors}")
    print(report.table())
    if out_dir is not None:
        path = out_dir / "scenarios.csv"
        report.write_csv(path)
        (out_dir / "summary.md").write_text(report.summary_markdown() + "\n", encoding="utf-8")
        print(f"\nwrote {path} and {out_dir / 'summary.md'}")
    return 0
