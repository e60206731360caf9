"""``skid-monitor scenarios``: the simulated scenario benchmark (monitor vs ESC-style baseline)."""

from __future__ import annotations

import argparse
import fnmatch
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skid_monitor.errors import UserError, make_output_dir

if TYPE_CHECKING:
    from skid_monitor.sim.scenarios import Report, RunResult, Scenario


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
    parser.add_argument("--markdown", metavar="FILE", help="write the results as a section of the Markdown "
                        "document FILE (docs/RESULTS.md): the command, machine, date and tables; a run with "
                        "--set, --params or --sensors gets a section of its own, the others are kept")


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
    if args.markdown:
        from skid_monitor.io.generated_docs import check_writable

        check_writable(args.markdown)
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
    if args.markdown:
        key = write_results(args.markdown, report, args)
        print(f"\nwrote section {key!r} of {args.markdown}")
    return 0


# ------------------------------------------------------------------------------- --markdown FILE

RESULTS_TITLE = "Results"
PACKAGES = ("skid_monitor", "numpy", "scipy", "filterpy", "commonroad-vehicle-models")

ABOUT = """\
Each scenario is simulated on two `commonroad-vehicle-models` simulators of the same car (vehicle 2,
BMW 320i, rear drive; the road's μ scales the Pacejka peak factors `p_dx1` and `p_dy1`, above the dry
tyre's 1.05 a racing tyre on a high-grip road): `vehicle_dynamics_std` (single-track drift model,
fixed-step RK4) and `vehicle_dynamics_mb` (multi-body: roll, pitch, load transfer, four wheels each
with its own slip; `solve_ivp`, each run stopped shortly after its skid starts). **A run is a skid
when its rear axle slides**: the true |α_r| exceeds {alpha:g}° (`skid_monitor.sim.simulator.ALPHA_SKID`);
leads are measured to that moment. The catalogue (`skid-monitor scenarios --list`) holds skids —
power-on oversteer in a bend on several μ, straight-line full throttle, step steer, sine with dwell,
μ drops mid-bend, lift-off oversteer, power oversteer out of a tight turn — and everyday driving that
is no skid: U-turns, full-lock circles, parking, roundabouts, limit understeer, braking in a bend,
racing lines, lift-offs that recover, reversing, a car standing with its rear wheels spinning, bumps
and potholes. Roads that change under the car (`road change`, `ice patch`): dry → wet → ice on a
straight under throttle and in a bend, dry → wet in a bend, and an ice patch in a bend, short (ridden
out) and long (the rear lets go); each edge passes under the car in the wheelbase's transit time.
High-grip roads (μ 1.2–1.8, `high grip limit`, `high grip slide`): limit cornering and a racing line
without a rear slide, and rear slides there (power-on oversteer out of a tight bend, a sine with
dwell, a lift-off, which slides the single-track car's rear but not the multi-body car's). Every label
is the truth's on each simulator. Each scenario is simulated once per simulator and its sensors drawn
for each seed (wheel speeds, gyro with bias, steering and accelerometer with roll and pitch leakage,
each at its own rate and quantisation: `skid_monitor.sim.simulator`). The monitor gets the car's
profile as an installer sets it for a real car (`SimRun.vehicle`: mass, geometry, its tyre model
fitted to the simulated tyre, the accelerometer's roll leakage as `estimator.accel_scale_prior`), and
in the first pass the road's μ at the start as `phi`; with `--phi-unknown` a second pass leaves `phi`
at its default and drops `road_friction`, so φ is never told. The ESC-style baseline (|r − r_ss| above
a threshold, r_ss the steady-state bicycle yaw rate; `skid_monitor.sim.baseline`) runs on the same
samples and does not use φ.

Limits of this benchmark: both cars have the same tyres, whose cornering stiffness is proportional
to load (so a high-grip tyre needs larger slip angles at its limit than a real racing tyre); the
monitor is told that tyre and the roll leakage exactly (a real installation fits them to its car,
docs/ESTIMATOR.md); both models give all four tyres one μ, so a μ change is in time: there is no
split μ (left ≠ right) and no moment with the front and rear axle on different μ at a patch edge;
the multi-body model has no wheel lift, so the high-grip runs stay at ≤ 0.9 g before their slide
(beyond it its inner wheels unload and spin up unphysically); engine braking is modelled as brake
torque on the rear wheels; the driver never catches a slide. Reversing and standing are kinematic
runs on both simulators (neither model reverses or spins its wheels at standstill)."""

LEGEND = """\
A run is one scenario with one seed. MISS marks a target the run misses. "reference" is the median
lead of a detector that knew the true state and flagged the moment the slide first shows there (the
true rear slip beyond {slip:g}, or the true |α_r| {angle:g}° above its value when the manoeuvre
starts: `skid_monitor.sim.scenarios.slide_evidence`): a yardstick, not a bound; "lead / reference
lead" is each skid's lead as a share of its own reference lead (a missed skid counts as missed). RMSE
over the cycles with a true v_x above {vmin:g} m/s and |β| up to {bmax:g}°, S_x where the true |S_x| is
below {sxmax:g}. The friction estimate (the monitor's φ, `phi_std`, per cycle) is scored against the
road's true μ where the drive excites the tyres: the true |a| at least {share:g}·μ·g for {hold:g} s or
longer (inside the RMSE's scope): its error |φ − μ| {at:g} s into each such excitation, the share of
excited cycles with μ within φ ± 2σ (no σ reported counts as outside), and after each μ step the time
from its next excitation until |φ − μ| ≤ {err:g}, scored where the new μ lasts {follow:g} s or more
from that excitation on ("never": not while it lasted)."""


def command_line(args: argparse.Namespace) -> str:
    """The ``skid-monitor scenarios`` command that reproduces this run (options in a fixed order)."""
    import shlex

    parts = ["skid-monitor", "scenarios"]
    if args.jobs != 1:
        parts += ["--jobs", str(args.jobs)]
    parts += ["--sim", args.sim] if args.sim != "std" else []
    parts += ["--seeds", args.seeds] if args.seeds else (["--seed", str(args.seed)] if args.seed else [])
    parts += ["--phi-unknown"] if args.phi_unknown else []
    parts += ["--quick"] if args.quick else []
    for pat in args.only or []:
        parts += ["--only", pat]
    parts += ["--sensors", args.sensors] if args.sensors != "realistic" else []
    parts += ["--params", args.params] if args.params else []
    for item in args.set:
        parts += ["--set", item]
    parts += ["--markdown", args.markdown]
    return " ".join(shlex.quote(p) for p in parts)


def section_key(args: argparse.Namespace) -> str:
    """The document section of this run: ``scenarios``, or ``scenarios`` and the options that change
    the monitor or its inputs (a variant is a section of its own)."""
    variant = [f"--set {x}" for x in args.set]
    variant += [f"--params {args.params}"] if args.params else []
    variant += [f"--sensors {args.sensors}"] if args.sensors != "realistic" else []
    variant += ["--quick"] if args.quick else []
    variant += [f"--only {p}" for p in args.only or []]
    return " ".join(["scenarios", *variant])


def _ms(x: float | None) -> str:
    import math

    return "" if x is None or math.isnan(x) else f"{1e3 * x:.0f}".replace("-", "−")


def _median(xs: list[float]) -> float | None:
    import statistics

    return statistics.median(xs) if xs else None


def family_rows(report: Report) -> tuple[list[str], list[list[str]]]:
    """Per scenario family (kind) and simulator: runs, the skids' median leads (reference, monitor per φ
    pass, baseline) in ms, the monitor's lead as a share of the reference lead (median and minimum over
    the skids), the non-skid runs each detector flagged, and the friction estimate per φ pass."""
    from skid_monitor.sim.scenarios import PASSES, SIMULATORS, Report

    phis = [p for p in PASSES if any(r.phi == p for r in report.runs)]
    tag = {p: ", φ unknown" if p == "unknown" else "" for p in phis}
    head = (["family", "sim", "skid / non-skid runs", "reference lead, median (ms)"]
            + [f"monitor lead, median (ms){tag[p]}" for p in phis]
            + [f"lead / reference lead, median / min{tag[p]}" for p in phis]
            + ["baseline lead, median (ms)", "non-skid runs flagged: monitor"
               + (" (φ told / unknown)" if len(phis) > 1 else "") + " / baseline"]
            + [f"φ error 1 s into an excitation, max / within 2σ / μ step followed, max{tag[p]}" for p in phis])
    rows = []
    kinds = list(dict.fromkeys(r.kind for r in report.runs))
    for kind in kinds:
        for sim in SIMULATORS:
            rs = [r for r in report.runs if r.sim == sim and r.kind == kind]
            if not rs:
                continue
            first = [r for r in rs if r.phi == rs[0].phi]
            skids = [r for r in first if r.skid]
            ref = _median([x for x in (r.reference_lead() for r in skids) if x is not None])
            mon, share, flagged, phi = [], [], [], []
            for p in phis:
                sub = Report([r for r in rs if r.phi == p])
                leads = [r.lead("monitor") for r in sub.runs if r.skid]
                mon.append(_ms(_median([x for x in leads if x is not None])))
                sh = sub.lead_shares()
                share.append(f"{_pct(_median(sh))} / {_pct(min(sh))}" if sh else "")
                flagged.append(str(sum(r.flag_monitor is not None for r in sub.runs if not r.skid)))
                phi.append(_friction_cell(sub))
            base = _median([x for x in (r.lead("baseline") for r in skids) if x is not None])
            flagged.append(str(sum(r.flag_baseline is not None for r in first if not r.skid)))
            rows.append([kind.replace("_", " "), sim, f"{len(skids)} / {len(first) - len(skids)}", _ms(ref),
                         *mon, *share, _ms(base), " / ".join(flagged) if len(skids) < len(first) else "", *phi])
    return head, rows


def _pct(x: float | None) -> str:
    """A share in % ('missed' for -inf: a skid not flagged)."""
    import math

    if x is None or math.isnan(x):
        return ""
    return "missed" if x == -math.inf else f"{100 * x:.0f} %"


def _friction_cell(sub: Report) -> str:
    """'max error / within 2σ / slowest μ-step follow' of the friction estimate ('–' where nothing is scored)."""
    import math

    f = sub.friction()
    err = f"{f.err_max:.2f}" if f.n_excitations else "–"
    cover = _pct(f.cover) if f.excited else "–"
    follow = ("–" if not f.n_steps else "never" if math.isinf(f.follow_max) else f"{f.follow_max:.1f} s")
    return f"{err} / {cover} / {follow}"


def _num(x: float, fmt: str, unit: str) -> str:
    """``x`` formatted with its unit; '' when not scored (NaN)."""
    return "" if x != x else f"{x:{fmt}}{unit}"


def _worst(rs: list[RunResult], det: str) -> str:
    """Over the seeds: a skid's smallest lead (ms; 'missed' if a seed missed it); a non-skid run's
    largest flagged share ('–' never flagged)."""
    if not rs:
        return ""
    if rs[0].skid:
        leads = [r.lead(det) for r in rs]
        return "missed" if any(x is None for x in leads) else _ms(min(x for x in leads if x is not None))
    shares = [r.share_monitor if det == "monitor" else r.share_baseline for r in rs
              if (r.flag_monitor if det == "monitor" else r.flag_baseline) is not None]
    return f"{100 * max(shares):.1f} %" if shares else "–"


def scenario_rows(report: Report) -> tuple[list[str], list[list[str]]]:
    """One row per scenario and simulator (the worst over the seeds)."""
    import math

    from skid_monitor.sim.scenarios import PASSES, SIMULATORS, Report

    phis = [p for p in PASSES if any(r.phi == p for r in report.runs)]
    head = (["scenario", "sim", "truth", "t_skid (s)", "max |α_r|", "max |β|"]
            + [f"monitor{', φ unknown' if p == 'unknown' else ''}" for p in phis]
            + ["baseline", "RMSE β", "RMSE δ1", "RMSE S_x"]
            + [f"φ error 1 s into an excitation, max{', φ unknown' if p == 'unknown' else ''}" for p in phis])
    rows = []
    for sim in SIMULATORS:
        for name in dict.fromkeys(r.name for r in report.runs if r.sim == sim):
            rs = [r for r in report.runs if r.sim == sim and r.name == name]
            r0 = rs[0]
            first = [r for r in rs if r.phi == r0.phi]
            rmse = {k: Report(first).rmse(k) for k in ("beta", "delta1", "s_x")}
            rows.append([name, sim, "skid" if r0.skid else "non-skid",
                         "" if r0.t_skid is None else f"{r0.t_skid:.2f}",
                         f"{math.degrees(r0.max_alpha_r):.1f}°", f"{math.degrees(r0.max_beta):.1f}°",
                         *[_worst([r for r in rs if r.phi == p], "monitor") for p in phis],
                         _worst(first, "baseline"),
                         *(_num(math.degrees(rmse[k]), ".2f", "°") for k in ("beta", "delta1")),
                         _num(rmse["s_x"], ".4f", ""),
                         *(_num(Report([r for r in rs if r.phi == p]).friction().err_max, ".2f", "") for p in phis)])
    return head, rows


def results_markdown(report: Report, args: argparse.Namespace) -> str:
    """The document section of this run: header, what is simulated, the summary, targets, per family
    and per scenario (a variant: header, summary and targets)."""
    import math
    import re

    from skid_monitor.io.generated_docs import header, md_table, versions
    from skid_monitor.sim import scenarios as sc
    from skid_monitor.sim.simulator import ALPHA_SKID

    key = section_key(args)
    names = list(dict.fromkeys(r.name for r in report.runs))
    sims = list(dict.fromkeys(r.sim for r in report.runs))
    n_skid = {s: len({r.name for r in report.runs if r.sim == s and r.skid}) for s in sims}
    title = ("Simulated skids: the monitor against an ESC-style baseline" if key == "scenarios"
             else f"Variant: `{key}`")
    how = ("The figures are deterministic (simulation and sensor noise are seeded): the same command "
           "with these package versions gives the same tables on any machine; no timing is reported "
           "(`--out DIR` writes each run's CPU seconds to `scenarios.csv`).")
    lines = [f"## {title}", "", *header(command_line(args), versions(PACKAGES), how), ""]
    lines += [f"{len(names)} scenarios × {len(report.seeds)} noise seed(s) ({', '.join(map(str, report.seeds))}) on "
              + " and ".join(f"`{s}` ({n_skid[s]} skids, {len(names) - n_skid[s]} non-skid)" for s in sims)
              + (", each with φ told and with φ unknown" if any(r.phi == "unknown" for r in report.runs) else "")
              + ".", ""]
    if key == "scenarios":
        lines += ["### What is simulated", "", ABOUT.format(alpha=math.degrees(ALPHA_SKID)), ""]
    head, rows = report.summary_rows()
    rows = [[re.sub(r"(?<!\w)-(?=\d)", "−", c.replace("\\|", "|")) for c in r] for r in rows]
    lines += ["### Summary", "", *md_table(head, rows), ""]
    lines += [LEGEND.format(slip=sc.EVIDENCE_SLIP, angle=math.degrees(sc.EVIDENCE_ANGLE), vmin=sc.RMSE_V_MIN,
                            bmax=math.degrees(sc.RMSE_BETA_MAX), sxmax=sc.RMSE_SX_MAX, share=sc.EXCITE_SHARE,
                            hold=sc.EXCITE_HOLD, at=sc.PHI_ERR_AT, err=sc.PHI_ERR_TARGET,
                            follow=sc.PHI_FOLLOW_TARGET), ""]
    lines += ["### Targets", ""]
    for sim, phi in report.groups():
        sub = report.select(sim, phi)
        missed = [f"{name} ({val})" for name, val, ok in sub.targets() if not ok]
        lines.append(f"- `{sim}`, φ {'told' if phi == 'known' else 'unknown'}: "
                     + ("every target met" if not missed else "missed: " + "; ".join(missed)))
    lines.append("")
    if key == "scenarios":
        head, rows = family_rows(report)
        lines += ["### Per scenario family", "",
                  "Medians over the skid runs of each family (a run = scenario × seed; leads in ms); empty "
                  "where a family has no skid.", "", *md_table(head, rows), ""]
        head, rows = scenario_rows(report)
        lines += ["### Per scenario", "",
                  "Skid: the smallest lead over the seeds in ms ('missed' when a seed was not flagged). Non-skid: "
                  "the largest share of cycles flagged ('–': never flagged). RMSE over the φ-told seeds.", "",
                  "<details><summary>The table</summary>", "", *md_table(head, rows), "", "</details>", ""]
    for e in report.monitor_errors:
        lines.append(f"- monitor error: {e}")
    return "\n".join(lines)


def write_results(path: str, report: Report, args: argparse.Namespace) -> str:
    """Write this run's section of the document ``path``; returns the section's key."""
    from skid_monitor.io.generated_docs import write_section

    key = section_key(args)
    write_section(path, RESULTS_TITLE, key, results_markdown(report, args))
    return key
