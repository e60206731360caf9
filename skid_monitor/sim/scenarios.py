"""The simulated scenario benchmark: a catalogue of manoeuvres, labelled by truth, and its evaluation.

Each scenario is simulated (``skid_monitor.sim.simulator``), its samples go through the monitor
(``monitor.run_offline``) and through the ESC-style baseline (``baseline.py``). A run is a skid when the
true body sideslip exceeds 5° (``SimRun.t_beta5``); every other run is stable. Metrics:

- recall: skids with any flag; ``in time``: flagged before t_beta5;
- lead: t_beta5 − first flag (s; negative when late), median and minimum over the flagged skids;
- ``pre-event``: skid runs flagged before the manoeuvre even started (a false alarm inside a skid run);
- false alarms: stable runs with any flag; flagged share: flagged cycles / cycles on stable runs;
- RMSE of the estimates against truth interpolated at the cycle times, over cycles with truth v_x > 2 m/s
  and |β| ≤ 20° (the spin after a skid is outside every estimator's scope): β, δ1 (both compared
  un-oriented, i.e. in REP-103 sign, so that the sign convention at ω_z ≈ 0 does not count as an error)
  and S_x where truth S_x < 0.5 (outside full wheel spin).
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from skid_monitor.sim.simulator import (
    G,
    Scenario,
    SensorSpec,
    SimRun,
    simulate,
    standard_power_oversteer,
    standard_steady_bend,
    understeer_gradient,
)

L_WB = 2.5789128  # m, wheelbase of the simulated car (CommonRoad vehicle 2)
KMH = 1 / 3.6


def _bend_delta(radius: float) -> float:
    return math.atan(L_WB / radius)


def _bend(name: str, kind: str, mu: float, v: float, ay_share: float, duration: float = 8.0,
          **kw: Any) -> Scenario:
    """Constant-speed bend with lateral acceleration ay_share·μ·g (steer ramp 0.5…1.5 s)."""
    radius = v * v / (ay_share * mu * G)
    d = _bend_delta(radius)
    return Scenario(name=name, kind=kind, duration=duration, v0=v, steer=((0.0, 0.0), (0.5, 0.0), (1.5, d)),
                    mu=((0.0, mu),), t_event=0.5,
                    description=f"{v / KMH:.0f} km/h, R={radius:.0f} m, a_y≈{ay_share:.2f}·μg, μ={mu:g}", **kw)


def power_oversteer(mu: float, throttle: float | None = None, v: float = 12.0, ay_share: float = 0.5,
                    name: str | None = None) -> Scenario:
    """``sim.standard_power_oversteer``: bend at ay_share·μ·g, throttle (default full) at t = 3 s."""
    sc = standard_power_oversteer(mu=mu, v=v, ay_share=ay_share, throttle=throttle)
    return replace(sc, name=name) if name else sc


SECOND_GEAR_ACCEL = 4.3  # m/s², 320i: 200 N·m · 2.3 · 3.9 · 0.9 / 0.344 m / 1093 kg


def straight_throttle(mu: float, v: float = 8.0, wobble_deg: float = 0.0) -> Scenario:
    """Straight line, full throttle in second gear from t = 1 s for 3 s. ``wobble_deg``: the driver's
    small steering corrections (road-wheel amplitude, 0.5 Hz); 0 holds the wheel dead straight."""
    A = math.radians(wobble_deg)
    steer = tuple((t, A * math.sin(2 * math.pi * 0.5 * t)) for t in np.arange(0.0, 6.01, 0.05)) if A else ((0.0, 0.0),)
    tag = f"_wobble{wobble_deg:g}deg" if A else ""
    return Scenario(name=f"straight_throttle_mu{mu:g}{tag}", kind="straight_throttle", duration=5.0, v0=v,
                    steer=steer, mu=((0.0, mu),), accel=((1.0, 0.0), (1.2, 6.0), (4.0, 6.0), (4.2, 0.0)),
                    hold_until=1.0, t_event=1.0, a_drive_max=SECOND_GEAR_ACCEL,
                    description=f"from {v / KMH:.0f} km/h, full throttle (2nd gear) 3 s, μ={mu:g}"
                                + (f", ±{wobble_deg:g}° steering" if A else ""))


def step_steer(mu: float, amp_deg: float, v: float = 80 * KMH) -> Scenario:
    """Step steer (ISO 7401 style, 0.15 s ramp) at t = 1 s, throttle released, 5 s."""
    d = math.radians(amp_deg)
    return Scenario(name=f"step_steer_mu{mu:g}_{amp_deg:g}deg", kind="step_steer", duration=5.0, v0=v,
                    steer=((0.0, 0.0), (1.0, 0.0), (1.15, d)), mu=((0.0, mu),), hold_until=1.0, t_event=1.0,
                    description=f"{v / KMH:.0f} km/h, {amp_deg:g}° road-wheel step, μ={mu:g}")


def sine_with_dwell(amp_deg: float, mu: float = 0.9, v: float = 80 * KMH, freq: float = 0.7,
                    dwell: float = 0.5) -> Scenario:
    """FMVSS 126 sine with dwell at road-wheel amplitude amp_deg: 0.7 Hz sine, 500 ms dwell at the
    second peak, coasting (throttle released) from the start of the manoeuvre at t = 1 s."""
    A = math.radians(amp_deg)
    t0, T = 1.0, 1.0 / freq
    knots: list[tuple[float, float]] = [(0.0, 0.0)]
    for x in np.linspace(0.0, 0.75, 61):
        knots.append((t0 + x * T, A * math.sin(2 * math.pi * x)))
    t_d = t0 + 0.75 * T + dwell
    for x in np.linspace(0.75, 1.0, 21):
        knots.append((t_d + (x - 0.75) * T, A * math.sin(2 * math.pi * x)))
    desc = f"{v / KMH:.0f} km/h, {amp_deg:g}° road-wheel, {freq:g} Hz, {dwell * 1e3:.0f} ms dwell, μ={mu:g}"
    return Scenario(name=f"sine_dwell_mu{mu:g}_{amp_deg:g}deg", kind="sine_with_dwell",
                    duration=t_d + 0.25 * T + 2.0, v0=v, steer=tuple(knots), mu=((0.0, mu),), hold_until=t0,
                    t_event=t0, description=desc)


def mu_drop(mu_hi: float, mu_lo: float, v: float = 15.0, ay_share: float = 0.5, informed: bool = False) -> Scenario:
    """Bend at ay_share·μ_hi·g with the speed held; at t = 3.5 s the road drops to μ_lo over 0.05 s
    (ice patch). ``informed``: the true μ is published as road_friction (else phi = μ_hi)."""
    sc = _bend("", "mu_drop", mu_hi, v, ay_share, duration=7.0)
    t = 3.5
    tag = "_informed" if informed else ""
    return Scenario(name=f"mu_drop_{mu_hi:g}_to_{mu_lo:g}{tag}", kind="mu_drop", duration=7.0, v0=v,
                    steer=sc.steer, mu=((0.0, mu_hi), (t, mu_hi), (t + 0.05, mu_lo)), t_event=t,
                    friction_topic=informed, description=sc.description + f", μ → {mu_lo:g} at {t:g} s")


SENSOR_MODELS: dict[str, SensorSpec] = {
    "realistic": SensorSpec(),
    "no-roll": SensorSpec(roll_gradient=0.0, pitch_gradient=0.0),
    "ideal": SensorSpec.ideal(),
}


def catalogue() -> list[Scenario]:
    """The benchmark's manoeuvres (≥ 30, both classes; labels come from the simulation, not from here)."""
    out: list[Scenario] = []
    for mu in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9):
        out.append(power_oversteer(mu))
    for mu in (0.3, 0.6, 0.9):
        out.append(power_oversteer(mu).mirrored())
    for mu in (0.3, 0.6):  # gentle throttle in the bend: demanding but the rear keeps grip
        out.append(power_oversteer(mu, throttle=0.15 * mu * G, name=f"power_gentle_mu{mu:g}"))
    for mu in (0.2, 0.4, 0.6, 0.9):
        out.append(straight_throttle(mu))
    for mu in (0.2, 0.9):
        out.append(straight_throttle(mu, wobble_deg=0.3))
    for mu in (0.3, 0.5, 0.7, 0.9):
        out.append(_bend(f"near_limit_mu{mu:g}", "near_limit", mu, 15.0 if mu < 0.6 else 20.0, 0.85))
    out.append(_bend("near_limit_mu0.5_right", "near_limit", 0.5, 15.0, 0.85).mirrored(""))
    out.append(standard_steady_bend())
    for mu, amp in ((0.9, 2.0), (0.9, 6.0), (0.5, 1.5), (0.5, 5.0)):
        out.append(step_steer(mu, amp))
    for amp in (1.0, 2.0, 4.0, 6.0, 9.0, 12.0):
        out.append(sine_with_dwell(amp))
    for amp in (1.0, 4.0):
        out.append(sine_with_dwell(amp, mu=0.5))
    out.append(mu_drop(0.8, 0.3))
    out.append(mu_drop(0.8, 0.3, informed=True))
    out.append(mu_drop(0.8, 0.6))
    out.append(mu_drop(0.6, 0.2, v=12.0))
    return out


# ----------------------------------------------------------------------------------------------------
# Evaluation

Runner = Callable[[list, Mapping[str, Any]], Iterable[Any]]
RMSE_V_MIN = 2.0  # m/s, truth v_x above which estimates are scored
RMSE_BETA_MAX = math.radians(20.0)  # truth |β| up to which estimates are scored
RMSE_SX_MAX = 0.5  # truth S_x below which S_x is scored (outside full wheel spin)


@dataclass
class RunResult:
    """One scenario's outcome for the monitor and the baseline (times in s, angles in rad)."""

    name: str
    kind: str
    skid: bool
    t_event: float
    t_beta5: float | None
    max_beta: float
    flag_monitor: float | None  # first time the monitor's flag was up
    flag_baseline: float | None
    share_monitor: float  # flagged cycles / cycles
    share_baseline: float
    pre_event_monitor: bool  # flagged before the manoeuvre started
    pre_event_baseline: bool
    sq_err: dict[str, tuple[float, int]] = field(default_factory=dict)  # name → (sum of squares, n)
    monitor_error: str = ""
    sim_cpu: float = 0.0
    monitor_cpu: float = 0.0

    def lead(self, detector: str) -> float | None:
        """t_beta5 − first flag (s); None when not a skid or never flagged."""
        t = self.flag_monitor if detector == "monitor" else self.flag_baseline
        if not self.skid or t is None or self.t_beta5 is None:
            return None
        return self.t_beta5 - t

    def rmse(self, name: str) -> float:
        s, n = self.sq_err.get(name, (0.0, 0))
        return math.sqrt(s / n) if n else math.nan


@dataclass
class DetectorSummary:
    name: str
    n_skid: int
    detected: int
    in_time: int
    median_lead: float
    min_lead: float
    pre_event: int
    n_stable: int
    false_alarms: int
    flagged_share: float


@dataclass
class Report:
    """All runs of one evaluation, with the summary metrics of README's scenario table."""

    runs: list[RunResult]

    def summary(self, detector: str) -> DetectorSummary:
        skids = [r for r in self.runs if r.skid]
        stable = [r for r in self.runs if not r.skid]
        leads = [x for x in (r.lead(detector) for r in skids) if x is not None]
        flag = (lambda r: r.flag_monitor) if detector == "monitor" else (lambda r: r.flag_baseline)
        share = (lambda r: r.share_monitor) if detector == "monitor" else (lambda r: r.share_baseline)
        pre = (lambda r: r.pre_event_monitor) if detector == "monitor" else (lambda r: r.pre_event_baseline)
        return DetectorSummary(
            name=detector, n_skid=len(skids), detected=len(leads), in_time=sum(x > 0 for x in leads),
            median_lead=statistics.median(leads) if leads else math.nan,
            min_lead=min(leads) if leads else math.nan,
            pre_event=sum(bool(pre(r)) for r in skids), n_stable=len(stable),
            false_alarms=sum(flag(r) is not None for r in stable),
            flagged_share=(statistics.fmean(share(r) for r in stable) if stable else math.nan),
        )

    def rmse(self, name: str) -> float:
        """Pooled RMSE of estimate ``name`` (beta, delta1, s_x) over all scored cycles of all runs."""
        s = sum(r.sq_err.get(name, (0.0, 0))[0] for r in self.runs)
        n = sum(r.sq_err.get(name, (0.0, 0))[1] for r in self.runs)
        return math.sqrt(s / n) if n else math.nan

    def targets(self) -> list[tuple[str, str, bool]]:
        """The issue's targets for the monitor: (target, measured, met)."""
        m, b = self.summary("monitor"), self.summary("baseline")
        beta, d1, sx = (self.rmse(n) for n in ("beta", "delta1", "s_x"))
        lead_better = (not math.isnan(m.median_lead) and (math.isnan(b.median_lead) or m.median_lead > b.median_lead)
                       and m.false_alarms <= b.false_alarms)
        return [
            ("every skid flagged before |β| = 5°", f"{m.in_time}/{m.n_skid}", m.in_time == m.n_skid),
            ("median lead ≥ 300 ms", _ms(m.median_lead), m.median_lead >= 0.3),
            ("no stable run flagged", f"{m.false_alarms}/{m.n_stable}", m.false_alarms == 0),
            ("median lead > baseline at ≤ its false alarms",
             f"{_ms(m.median_lead)} vs {_ms(b.median_lead)}, {m.false_alarms} vs {b.false_alarms}", lead_better),
            ("RMSE β ≤ 0.5°", f"{math.degrees(beta):.3f}°", math.degrees(beta) <= 0.5),
            ("RMSE δ1 ≤ 0.5°", f"{math.degrees(d1):.3f}°", math.degrees(d1) <= 0.5),
            ("RMSE S_x ≤ 0.02 (truth S_x < 0.5)", f"{sx:.4f}", sx <= 0.02),
        ]

    @property
    def monitor_errors(self) -> list[str]:
        return [f"{r.name}: {r.monitor_error}" for r in self.runs if r.monitor_error]

    def table(self) -> str:
        """The benchmark table (plain text)."""
        lines = [f"{len(self.runs)} scenarios: {sum(r.skid for r in self.runs)} skids (truth |β| > 5°), "
                 f"{sum(not r.skid for r in self.runs)} stable", ""]
        head = (f"{'detector':10s} {'recall':>8s} {'in time':>8s} {'lead med':>9s} {'lead min':>9s} "
                f"{'pre-event':>9s} {'false al.':>10s} {'flag share':>10s}")
        lines += [head, "-" * len(head)]
        for det in ("monitor", "baseline"):
            s = self.summary(det)
            lines.append(
                f"{det:10s} {s.detected:>3d}/{s.n_skid:<4d} {s.in_time:>3d}/{s.n_skid:<4d} "
                f"{_ms(s.median_lead):>9s} {_ms(s.min_lead):>9s} {s.pre_event:>9d} "
                f"{s.false_alarms:>4d}/{s.n_stable:<5d} {100 * s.flagged_share:>9.1f}%")
        lines += ["", "estimator RMSE (truth v_x > 2 m/s, |β| ≤ 20°): "
                  f"β {math.degrees(self.rmse('beta')):.3f}°, δ1 {math.degrees(self.rmse('delta1')):.3f}°, "
                  f"S_x {self.rmse('s_x'):.4f} (truth S_x < 0.5)"]
        lines += ["", "targets (monitor):"]
        lines += [f"  {'met ' if ok else 'MISS'}  {name:48s} {val}" for name, val, ok in self.targets()]
        lines += ["", f"{'scenario':38s} {'truth':6s} {'t_β5':>6s} {'max β':>7s} {'monitor':>8s} {'baseline':>8s} "
                  f"{'β rmse':>7s} {'δ1 rmse':>7s} {'Sx rmse':>7s}"]
        for r in self.runs:
            lines.append(
                f"{r.name:38s} {'skid' if r.skid else 'stable':6s} "
                f"{'-' if r.t_beta5 is None else f'{r.t_beta5:.2f}':>6s} {math.degrees(r.max_beta):6.1f}° "
                f"{_flag_cell(r, 'monitor'):>8s} {_flag_cell(r, 'baseline'):>8s} "
                f"{math.degrees(r.rmse('beta')):6.2f}° {math.degrees(r.rmse('delta1')):6.2f}° {r.rmse('s_x'):7.4f}")
        lines.append("  (monitor/baseline column: skid → lead time t_β5 − first flag in ms, '-' = missed; "
                     "stable → flagged share, '-' = never flagged)")
        for e in self.monitor_errors:
            lines.append(f"monitor error: {e}")
        return "\n".join(lines)

    def write_csv(self, path: str | Path) -> None:
        """One row per scenario."""
        cols = ["name", "kind", "truth", "t_event", "t_beta5", "max_beta_deg", "flag_monitor", "lead_monitor",
                "share_monitor", "pre_event_monitor", "flag_baseline", "lead_baseline", "share_baseline",
                "pre_event_baseline", "rmse_beta_deg", "rmse_delta1_deg", "rmse_s_x", "sim_cpu_s",
                "monitor_cpu_s", "monitor_error"]
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(cols)
            for r in self.runs:
                w.writerow([r.name, r.kind, "skid" if r.skid else "stable", r.t_event, _opt(r.t_beta5),
                            math.degrees(r.max_beta), _opt(r.flag_monitor), _opt(r.lead("monitor")),
                            r.share_monitor, int(r.pre_event_monitor), _opt(r.flag_baseline),
                            _opt(r.lead("baseline")), r.share_baseline, int(r.pre_event_baseline),
                            math.degrees(r.rmse("beta")), math.degrees(r.rmse("delta1")), r.rmse("s_x"),
                            round(r.sim_cpu, 4), round(r.monitor_cpu, 4), r.monitor_error])


def _opt(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def _ms(x: float) -> str:
    return "-" if math.isnan(x) else f"{1e3 * x:.0f} ms"


def _flag_cell(r: RunResult, det: str) -> str:
    if r.skid:
        lead = r.lead(det)
        return "-" if lead is None else f"{1e3 * lead:.0f}"
    share = r.share_monitor if det == "monitor" else r.share_baseline
    flag = r.flag_monitor if det == "monitor" else r.flag_baseline
    return "-" if flag is None else f"{100 * share:.1f}%"


def _default_runner(samples: list, params: Mapping[str, Any]) -> Iterable[Any]:
    from skid_monitor.core.monitor import run_offline

    return run_offline(samples, params)


def evaluate_run(run: SimRun, params_overrides: Mapping[str, Any] | None = None,
                 runner: Runner | None = None) -> RunResult:
    """Score one simulated run: the monitor (``runner``, default ``monitor.run_offline``) and the baseline."""
    import time

    from skid_monitor.core.params import validate
    from skid_monitor.sim.baseline import yaw_rate_baseline

    sc = run.scenario
    params = validate({**run.params(), **(params_overrides or {})})
    runner = _default_runner if runner is None else runner
    cpu0 = time.process_time()
    err = ""
    try:
        results = list(runner(run.samples, params))
    except NotImplementedError:
        results, err = [], "monitor not implemented"
    monitor_cpu = time.process_time() - cpu0
    veh = run.vehicle
    tb, fb = yaw_rate_baseline(run.samples, float(veh["vehicle.wheelbase"]), float(veh["vehicle.wheel_radius"]),
                               understeer_gradient())

    t = np.array([r.t for r in results], dtype=float)
    flags = np.array([bool(r.skid_risk) for r in results], dtype=bool)
    flag_m = float(t[flags][0]) if flags.any() else None
    flag_b = float(tb[fb][0]) if fb.any() else None
    sq: dict[str, tuple[float, int]] = {}
    if results:
        T = run.truth
        vx_t, beta_t = T.at("v_x", t), T.at("beta", t)
        r_t, vy_t, sx_t = T.at("r", t), T.at("v_y", t), T.at("s_x", t)
        a = float(veh["vehicle.a"])
        scored = (vx_t > RMSE_V_MIN) & (np.abs(beta_t) <= RMSE_BETA_MAX)
        beta_e = np.array([r.sideslip_angle for r in results], dtype=float)
        om_e = np.array([r.omega_z for r in results], dtype=float)
        d1_e = np.array([r.front_slip_angle for r in results], dtype=float)
        d1_raw_e = -np.where(om_e >= 0.0, 1.0, -1.0) * d1_e  # back to REP-103 sign: atan((v_y + a·r)/v_x)
        d1_raw_t = np.arctan((vy_t + a * r_t) / np.maximum(vx_t, 1e-3))
        sx_e = np.array([r.slip_ratio for r in results], dtype=float)
        for name, est, tru, extra in (("beta", beta_e, beta_t, None), ("delta1", d1_raw_e, d1_raw_t, None),
                                      ("s_x", sx_e, sx_t, sx_t < RMSE_SX_MAX)):
            m = scored & np.isfinite(est) & np.isfinite(tru)
            if extra is not None:
                m &= np.nan_to_num(extra, nan=False).astype(bool)
            d = est[m] - tru[m]
            sq[name] = (float(np.sum(d * d)), int(m.sum()))
    return RunResult(
        name=sc.name, kind=sc.kind, skid=run.skid, t_event=sc.t_event, t_beta5=run.t_beta5, max_beta=run.max_beta,
        flag_monitor=flag_m, flag_baseline=flag_b,
        share_monitor=float(flags.mean()) if flags.size else 0.0,
        share_baseline=float(fb.mean()) if fb.size else 0.0,
        pre_event_monitor=flag_m is not None and flag_m < sc.t_event,
        pre_event_baseline=flag_b is not None and flag_b < sc.t_event,
        sq_err=sq, monitor_error=err, sim_cpu=run.cpu_seconds, monitor_cpu=monitor_cpu)


def _one(job: tuple[Scenario, Mapping[str, Any] | None, int, Runner | None, SensorSpec | None]) -> RunResult:
    sc, overrides, seed, runner, sensors = job
    return evaluate_run(simulate(sc, seed=seed, sensors=sensors), overrides, runner)


def scenario_seed(sc: Scenario, seed: int = 0) -> int:
    """The noise seed of a scenario: stable per name, so a subset gives the same runs as the full set."""
    import zlib

    return (zlib.crc32(sc.name.encode()) + 1_000_003 * seed) % 2**32


def evaluate(catalogue: Sequence[Scenario], params_overrides: Mapping[str, Any] | None = None, jobs: int = 1,
             seed: int = 0, runner: Runner | None = None, progress: Callable[[RunResult], None] | None = None,
             sensors: SensorSpec | None = None) -> Report:
    """Simulate and score every scenario (``jobs`` processes); results keep the catalogue's order.

    ``params_overrides`` are monitor parameters on top of the simulated car's (``SimRun.params()``);
    ``runner(samples, params)`` replaces ``monitor.run_offline`` (must be picklable for jobs > 1);
    ``sensors`` replaces the default (realistic) sensor model.
    """
    if params_overrides:
        from skid_monitor.core.params import validate
        from skid_monitor.sim.simulator import vehicle_params

        # refuse a bad override before simulating anything, on top of the simulated car (as evaluate_run)
        validate({**vehicle_params(), **params_overrides})
    jobs_list = [(sc, params_overrides, scenario_seed(sc, seed), runner, sensors) for sc in catalogue]
    out: list[RunResult] = []
    if jobs <= 1 or len(jobs_list) <= 1:
        for j in jobs_list:
            out.append(_one(j))
            if progress:
                progress(out[-1])
        return Report(out)
    import multiprocessing as mp

    with mp.get_context().Pool(min(jobs, len(jobs_list))) as pool:
        for res in pool.imap(_one, jobs_list):
            out.append(res)
            if progress:
                progress(res)
    return Report(out)
