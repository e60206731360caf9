"""Side by side with an earlier revision, in one run: speed and results of this checkout against REV.

``python -m benchmarks.compare --base REV`` checks REV out into a temporary git worktree (removed at
the end; ``--base-dir DIR`` uses an existing checkout instead) and measures both trees with this
venv's Python, each in its own subprocesses (``PYTHONPATH=<tree>``, working directory the tree),
old and new alternating, best of ``--rounds``:

- cycle: ``Monitor.cycle`` per cycle (median, µs) and the estimator's share of it, on the simulator's
  standard power-oversteer run at 100 Hz (the inputs of ``benchmarks.estimator``);
  ``--set KEY=VALUE`` sets a parameter of that monitor in each tree that has it (e.g.
  ``--set friction.learn=false`` against a tree from before the friction learning);
- replay: ``replay_bag`` of the bundled sample drive end to end (CSV + output bag, no plot, ms), and
  its result.csv compared value by value between the trees;
- scenarios: ``skid-monitor scenarios --jobs J --out DIR`` in both trees, compared run by run (same
  flags, first flag and lead within one cycle, β RMSE within 0.01°);
- bench: the rows of ``skid-monitor bench --only model estimator replay``, matched by area and name.

It prints one Markdown table: figure | old | new | ratio | verdict. Timings are "ok" within 5 % of
the old tree; each stage also times one fixed Python loop in every probe ("control"): when its
ratio is off 1 the machine's load changed between the trees' probes, and the timings of that stage
are not to be trusted (run again on a quiet machine). Works against both layouts
(``skid_monitor.core.monitor`` or ``skid_monitor.monitor``, ``benchmarks.<area>`` or
``skid_monitor.bench.<area>``); a stage that fails in one tree is reported in the table, never a crash.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks import machine

HERE = Path(__file__).resolve().parents[1]
CYCLE_S = 0.01  # one monitor cycle at the default 100 Hz, s
SLOWER_OK = 1.05  # a timing may be at most 5 % above the old tree's
BETA_RMSE_TOL_DEG = 0.01
BENCH_AREAS = ("model", "estimator", "replay")

# Run in each tree (its own interpreter, PYTHONPATH=<tree>): prints one JSON object on the last line.
PROBE = r'''
import importlib, json, math, os, pickle, statistics, sys, tempfile, time
from pathlib import Path

TREE = Path(sys.argv[1]).resolve()
MODE = sys.argv[2]
ARG = json.loads(sys.argv[3])
# The venv's editable install would serve modules missing from TREE out of the checkout it points to.
sys.meta_path[:] = [f for f in sys.meta_path if "__editable__" not in getattr(f, "__module__", "")]


def load(modules, attr=None):
    """The first of ``modules`` that imports (and has ``attr``); its attribute or the module."""
    errors = []
    for name in modules:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                errors.append(f"{name}: {exc}")
                continue
            raise
        path = Path(getattr(mod, "__file__", "") or "").resolve()
        if TREE not in path.parents:
            raise RuntimeError(f"{name} imported from {path}, outside {TREE}")
        if attr is None:
            return mod
        if hasattr(mod, attr):
            return getattr(mod, attr)
        errors.append(f"{name} has no {attr}")
    raise ImportError("; ".join(errors))


def control():
    """ms of a fixed pure-Python loop, the same in every tree: tells machine load from code speed."""
    best = math.inf
    for _ in range(3):
        t0, acc = time.perf_counter(), 0.0
        for i in range(100_000):
            acc += math.sin(i * 1e-3)
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def make_monitor(Monitor, params):
    try:
        return Monitor(params)
    except TypeError:
        return Monitor.from_params(params)


def grouped(samples, rate):
    groups, cur, k = [], [], None
    for s in samples:
        kk = math.ceil(s.t * rate - 1e-9)
        if k is None:
            k = kk
        while kk > k:
            groups.append((k / rate, cur))
            cur = []
            k += 1
        cur.append(s)
    groups.append((k / rate, cur))
    return groups


def sim_run():
    cache = Path(ARG["cache"])
    if cache.exists():
        with open(cache, "rb") as f:
            return pickle.load(f)
    simulate = load(["skid_monitor.sim.simulator", "skid_monitor.sim"], "simulate")
    scenario = load(["skid_monitor.sim.simulator", "skid_monitor.sim"], "standard_power_oversteer")
    r = simulate(scenario(), seed=0)
    out = (list(r.samples), dict(r.params()))
    with open(cache, "wb") as f:
        pickle.dump(out, f)
    return out


def cycle():
    Monitor = load(["skid_monitor.core.monitor", "skid_monitor.monitor"], "Monitor")
    samples, params = sim_run()
    known = load(["skid_monitor.core.params", "skid_monitor.params"], "defaults")()
    params = {**params, **{k: v for k, v in ARG["set"].items() if k in known}}
    unknown = sorted(k for k in ARG["set"] if k not in known)
    groups = grouped(samples, float(params.get("rate_hz", 100.0)))
    clock = time.perf_counter
    est, mon, flags, eps = [], [], 0, 0.0
    for _ in range(ARG["passes"]):
        m = make_monitor(Monitor, params)
        apply = getattr(m, "_apply", None)
        if apply is not None:
            for _t, group in groups:
                t0 = clock()
                for s in group:
                    apply(s)
                est.append(clock() - t0)
        m = make_monitor(Monitor, params)
        flags, eps = 0, 0.0
        for t, group in groups:
            for s in group:
                m.push(s)
            t0 = clock()
            r = m.cycle(t)
            mon.append(clock() - t0)
            flags += bool(r.skid_risk)
            if math.isfinite(r.epsilon_z):
                eps += abs(r.epsilon_z)
    return {"cycle_us": statistics.median(mon) * 1e6,
            "estimator_us": statistics.median(est) * 1e6 if est else None,
            "cycles": len(groups), "flagged": flags, "sum_abs_eps": eps, "unknown": unknown}


def replay():
    import skid_monitor

    load_params = load(["skid_monitor.io.param_files", "skid_monitor.params"], "load_params_file")
    replay_bag = load(["skid_monitor.bag.replay"], "replay_bag")
    data = Path(skid_monitor.__file__).resolve().parent / "data"
    params = load_params(data / "sample_drive.yaml")
    bag = data / "sample_drive.mcap"
    out = Path(ARG["out"])
    best = cpu = math.inf
    for i in range(ARG["repeat"] + 1):  # the first run warms up imports and typestores
        if out.exists():
            import shutil
            shutil.rmtree(out)
        t0, c0 = time.perf_counter(), time.process_time()
        replay_bag(bag, out, params, plot=False, progress=False)
        if i:
            best = min(best, time.perf_counter() - t0)
            cpu = min(cpu, time.process_time() - c0)
    return {"replay_ms": best * 1e3, "replay_cpu_ms": cpu * 1e3, "csv": str(out / "result.csv")}


def bench():
    rows, errors = [], {}
    for area in ARG["areas"]:
        try:
            mod = load([f"benchmarks.{area}", f"skid_monitor.bench.{area}"])
            for r in mod.run(quick=ARG["quick"]):
                rows.append({k: getattr(r, k) for k in ("area", "name", "value", "unit")})
        except Exception as exc:  # one broken area must not hide the others
            errors[area] = f"{type(exc).__name__}: {exc}"
    return {"rows": rows, "errors": errors}


res = {"cycle": cycle, "replay": replay, "bench": bench}[MODE]()
res["control_ms"] = control()
print(json.dumps(res, allow_nan=True))
'''

# ``python -m skid_monitor.cli`` without the venv's editable finder (see PROBE).
CLI = (
    "import runpy, sys\n"
    "sys.meta_path[:] = [f for f in sys.meta_path if '__editable__' not in getattr(f, '__module__', '')]\n"
    "runpy.run_module('skid_monitor.cli', run_name='__main__', alter_sys=True)\n"
)


@dataclass
class Row:
    """One line of the table."""

    figure: str
    old: str
    new: str
    ratio: str = ""
    verdict: str = ""


@dataclass
class Tree:
    """One checkout under test; ``label`` is 'old' or 'new'."""

    label: str
    path: Path
    work: Path
    failures: dict[str, str] = field(default_factory=dict)

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(self.path)
        env.pop("PYTHONSTARTUP", None)
        env["MPLBACKEND"] = "Agg"
        return env

    def probe(self, mode: str, arg: dict[str, Any], timeout: float) -> dict[str, Any] | None:
        """Run PROBE ``mode`` in this tree; its JSON result, or None (the error kept in failures)."""
        cmd = [sys.executable, "-c", PROBE, str(self.path), mode, json.dumps(arg)]
        try:
            p = subprocess.run(cmd, cwd=self.path, env=self.env(), capture_output=True, text=True,
                               timeout=timeout, check=False)
        except subprocess.TimeoutExpired:
            self.failures[mode] = f"timed out after {timeout:.0f} s"
            return None
        lines = p.stdout.strip().splitlines()
        if p.returncode != 0 or not lines:
            tail = (p.stderr.strip().splitlines() or ["no output"])[-1]
            self.failures[mode] = f"exit {p.returncode}: {tail}"
            return None
        try:
            out: dict[str, Any] = json.loads(lines[-1])
        except json.JSONDecodeError:
            self.failures[mode] = f"unreadable output: {lines[-1][:200]}"
            return None
        return out


@contextmanager
def worktree(rev: str) -> Iterator[Path]:
    """A detached git worktree of ``rev`` in a temporary directory, removed afterwards."""
    tmp = Path(tempfile.mkdtemp(prefix="skid_compare_"))
    path = tmp / "base"
    subprocess.run(["git", "-C", str(HERE), "worktree", "add", "--detach", "--quiet", str(path), rev],
                   check=True)
    try:
        yield path
    finally:
        subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(path)], check=False)
        subprocess.run(["git", "-C", str(HERE), "worktree", "prune"], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


def _fmt(x: float | None, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}g}"


def timing_row(figure: str, old: float | None, new: float | None, higher_is_better: bool = False) -> Row:
    """A row for a timing (lower is better unless ``higher_is_better``), verdict against SLOWER_OK."""
    if old is None or new is None or not old:
        return Row(figure, _fmt(old), _fmt(new), "", "n/a")
    ratio = new / old
    slower = (1.0 / ratio) if higher_is_better else ratio
    verdict = "ok" if slower <= SLOWER_OK else f"SLOWER (+{100 * (slower - 1):.1f} %)"
    return Row(figure, _fmt(old), _fmt(new), f"{ratio:.3f}", verdict)


def control_row(figure: str, old: float | None, new: float | None) -> Row:
    """The fixed loop of both trees' probes: a ratio off 1 means the load changed, not the code."""
    row = timing_row(figure, old, new)
    if row.ratio:
        ratio = float(row.ratio)
        row.verdict = "ok (steady load)" if 1 / SLOWER_OK <= ratio <= SLOWER_OK else "NOISY: load differed"
    return row


def value_row(figure: str, old: float | None, new: float | None, tol: float = 0.0) -> Row:
    """A row for a result that must be the same (within ``tol``, absolute)."""
    if old is None or new is None:
        return Row(figure, _fmt(old), _fmt(new), "", "n/a")
    same = old == new or (math.isnan(old) and math.isnan(new)) or abs(new - old) <= tol
    return Row(figure, _fmt(old, 6), _fmt(new, 6), "", "same" if same else f"DIFFERS (Δ {new - old:+.3g})")


def best(results: list[dict[str, Any]], key: str) -> float | None:
    vals = [r[key] for r in results if r.get(key) is not None]
    return min(vals) if vals else None


def interleaved(trees: Sequence[Tree], mode: str, rounds: int, arg_for: Any,
                timeout: float) -> dict[str, list[dict[str, Any]]]:
    """``rounds`` probes per tree, old and new alternating (the first of each pair swaps every round)."""
    out: dict[str, list[dict[str, Any]]] = {t.label: [] for t in trees}
    for i in range(rounds):
        order = trees if i % 2 == 0 else list(reversed(trees))
        for t in order:
            res = t.probe(mode, arg_for(t, i), timeout)
            if res is not None:
                out[t.label].append(res)
        print(f"compare: {mode} round {i + 1}/{rounds} done", file=sys.stderr)
    return out


def compare_csv(old: Path, new: Path) -> list[Row]:
    """result.csv of both replays cell by cell: text and flag columns must be equal; for the numbers
    the largest difference, absolute and relative to the old value (same: ≤ 1e-9 relative)."""
    figure = "replay result.csv"
    try:
        with open(old, encoding="utf-8") as f:
            a = list(csv.reader(f))
        with open(new, encoding="utf-8") as f:
            b = list(csv.reader(f))
    except OSError as exc:
        return [Row(figure, "", "", "", f"n/a ({exc})")]
    if not a or not b or a[0] != b[0]:
        return [Row(figure + ": columns", ",".join(a[0][:4]) if a else "-", ",".join(b[0][:4]) if b else "-", "",
                    "DIFFERS (header)")]
    if len(a) != len(b):
        return [Row(figure + ": rows", str(len(a) - 1), str(len(b) - 1), "", "DIFFERS (row count)")]
    flag_cols = {"skid_risk", "raw_risk", "status", "level", "message"}
    text_diff: dict[str, int] = {}
    worst: dict[str, tuple[float, float]] = {}  # column → (max |Δ|, max |Δ| / |old|)
    for ra, rb in zip(a[1:], b[1:], strict=True):
        for name, x, y in zip(a[0], ra, rb, strict=True):
            if x == y:
                continue
            try:
                fx, fy = float(x), float(y)
            except ValueError:
                fx = fy = math.nan
            if name in flag_cols or math.isnan(fx) or math.isnan(fy) or math.isinf(fx) or math.isinf(fy):
                text_diff[name] = text_diff.get(name, 0) + 1
                continue
            d = abs(fx - fy)
            w = worst.get(name, (0.0, 0.0))
            worst[name] = (max(w[0], d), max(w[1], d / abs(fx) if fx else math.inf))
    n = f"{len(a) - 1} rows"
    rows = [Row(figure + ": flags, status, messages, nan/inf cells", n, n, "",
                "identical" if not text_diff else
                "DIFFERS: " + ", ".join(f"{k} ({v} cells)" for k, v in sorted(text_diff.items())))]
    if not worst:
        rows.append(Row(figure + ": numbers", n, n, "", "identical"))
        return rows
    col, (d, rel) = max(worst.items(), key=lambda kv: kv[1][1])
    detail = ", ".join(f"{k} {v[0]:.2g}" for k, v in sorted(worst.items(), key=lambda kv: -kv[1][1])[:3])
    verdict = "same (≤ 1e-9 relative)" if rel <= 1e-9 else f"DIFFERS (largest relative in {col})"
    rows.append(Row(f"{figure}: numbers, max |Δ| of the 3 worst columns ({detail})", n, n, f"rel {rel:.2g}", verdict))
    return rows


def _opt_float(x: str) -> float | None:
    return float(x) if x not in ("", "None") else None


def scenario_rows(old_csv: Path, new_csv: Path) -> list[Row]:
    """The scenario benchmark run by run: same flags, leads within one cycle, β RMSE within 0.01°."""
    with open(old_csv, encoding="utf-8") as f:
        a = {r["name"]: r for r in csv.DictReader(f)}
    with open(new_csv, encoding="utf-8") as f:
        b = {r["name"]: r for r in csv.DictReader(f)}
    rows: list[Row] = []
    only = sorted(set(a) ^ set(b))
    if only:
        rows.append(Row("scenarios only in one tree", str(len(set(a) - set(b))), str(len(set(b) - set(a))), "",
                        "DIFFERS: " + ", ".join(only[:5])))
    flag_diff, lead_worst, beta_worst, d1_worst, sx_worst, bad = 0, 0.0, 0.0, 0.0, 0.0, []
    for name in sorted(set(a) & set(b)):
        ra, rb = a[name], b[name]
        ok = True
        for det in ("monitor", "baseline"):
            fa, fb = _opt_float(ra[f"flag_{det}"]), _opt_float(rb[f"flag_{det}"])
            if (fa is None) != (fb is None) or ra[f"pre_event_{det}"] != rb[f"pre_event_{det}"]:
                flag_diff += 1
                ok = False
            elif fa is not None and fb is not None:
                d = abs(fa - fb)
                lead_worst = max(lead_worst, d)
                ok &= d <= CYCLE_S + 1e-9
            la, lb = _opt_float(ra[f"lead_{det}"]), _opt_float(rb[f"lead_{det}"])
            if la is not None and lb is not None:
                lead_worst = max(lead_worst, abs(la - lb))
                ok &= abs(la - lb) <= CYCLE_S + 1e-9
        db = abs(float(ra["rmse_beta_deg"]) - float(rb["rmse_beta_deg"]))
        beta_worst = max(beta_worst, 0.0 if math.isnan(db) else db)
        ok &= not db > BETA_RMSE_TOL_DEG
        d1_worst = max(d1_worst, abs(float(ra["rmse_delta1_deg"]) - float(rb["rmse_delta1_deg"])) or 0.0)
        sx_worst = max(sx_worst, abs(float(ra["rmse_s_x"]) - float(rb["rmse_s_x"])) or 0.0)
        ok &= ra["truth"] == rb["truth"] and ra["monitor_error"] == rb["monitor_error"]
        if not ok:
            bad.append(name)
    n = len(set(a) & set(b))
    rows.append(Row("scenarios: runs with the same flags (monitor and ESC baseline)", f"{n}", f"{n - flag_diff}",
                    "", "same" if flag_diff == 0 else f"DIFFERS ({flag_diff})"))
    rows.append(Row("scenarios: max |Δ first flag|, |Δ lead| (s)", "", _fmt(lead_worst), "",
                    "ok (≤ one cycle)" if lead_worst <= CYCLE_S + 1e-9 else "DIFFERS (> one cycle)"))
    rows.append(Row("scenarios: max |Δ β RMSE| per run (°)", "", _fmt(beta_worst), "",
                    "ok (≤ 0.01°)" if beta_worst <= BETA_RMSE_TOL_DEG else "DIFFERS (> 0.01°)"))
    rows.append(Row("scenarios: max |Δ δ1 RMSE| per run (°), |Δ S_x RMSE|", "",
                    f"{_fmt(d1_worst)}, {_fmt(sx_worst)}", "", "info"))
    for det in ("monitor", "baseline"):
        for what, fn in (("skids flagged", _detected), ("skids flagged before |β| = 5°", _in_time),
                         ("median lead (s)", _median_lead), ("false alarms", _false_alarms)):
            va, vb = fn(list(a.values()), det), fn(list(b.values()), det)
            tol = CYCLE_S + 1e-9 if "lead" in what else 0.0
            rows.append(value_row(f"scenarios: {det} {what}", va, vb, tol))
    for col in ("rmse_beta_deg", "rmse_delta1_deg", "rmse_s_x"):
        va, vb = _pooled_mean(list(a.values()), col), _pooled_mean(list(b.values()), col)
        rows.append(value_row(f"scenarios: mean {col} over runs", va, vb,
                              BETA_RMSE_TOL_DEG if col == "rmse_beta_deg" else math.inf))
    if bad:
        rows.append(Row("scenarios: runs outside tolerance", "", str(len(bad)), "", "DIFFERS: " + ", ".join(bad[:5])))
    return rows


def _leads(runs: list[dict[str, str]], det: str) -> list[float]:
    return [float(r[f"lead_{det}"]) for r in runs if r["truth"] == "skid" and r[f"lead_{det}"] not in ("", "None")]


def _detected(runs: list[dict[str, str]], det: str) -> float:
    return float(len(_leads(runs, det)))


def _in_time(runs: list[dict[str, str]], det: str) -> float:
    return float(sum(x > 0 for x in _leads(runs, det)))


def _median_lead(runs: list[dict[str, str]], det: str) -> float:
    import statistics

    leads = _leads(runs, det)
    return statistics.median(leads) if leads else math.nan


def _false_alarms(runs: list[dict[str, str]], det: str) -> float:
    return float(sum(1 for r in runs if r["truth"] == "stable" and r[f"flag_{det}"] not in ("", "None")))


def _pooled_mean(runs: list[dict[str, str]], col: str) -> float:
    vals = [float(r[col]) for r in runs if not math.isnan(float(r[col]))]
    return sum(vals) / len(vals) if vals else math.nan


def run_scenarios(tree: Tree, jobs: int, timeout: float) -> tuple[Path, str] | None:
    """``skid-monitor scenarios --jobs J --out DIR`` in ``tree``; the scenarios.csv and the printed
    table (without the "wrote" line), or None."""
    out = tree.work / "scenarios"
    cmd = [sys.executable, "-c", CLI, "scenarios", "--jobs", str(jobs), "--out", str(out)]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=tree.path, env=tree.env(), capture_output=True, text=True, timeout=timeout,
                           check=False)
    except subprocess.TimeoutExpired:
        tree.failures["scenarios"] = f"timed out after {timeout:.0f} s"
        return None
    print(f"compare: scenarios in the {tree.label} tree: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    path = out / "scenarios.csv"
    if p.returncode != 0 or not path.exists():
        tail = (p.stderr.strip().splitlines() or ["no output"])[-1]
        tree.failures["scenarios"] = f"exit {p.returncode}: {tail}"
        return None
    table = "\n".join(line for line in p.stdout.strip().splitlines() if not line.startswith("wrote "))
    return path, table.strip()


def bench_rows(results: dict[str, list[dict[str, Any]]]) -> list[Row]:
    """The bench rows matched by (area, figure): timings best of the rounds, other figures as measured."""

    def table(runs: list[dict[str, Any]]) -> dict[tuple[str, str], tuple[list[float], str]]:
        out: dict[tuple[str, str], tuple[list[float], str]] = {}
        for run in runs:
            seen: dict[tuple[str, str], int] = {}
            for r in run["rows"]:
                key = (r["area"], r["name"])
                seen[key] = seen.get(key, 0) + 1
                if seen[key] > 1:  # a figure listed twice (e.g. against two baselines) is one row
                    continue
                vals, _ = out.setdefault(key, ([], r["unit"]))
                vals.append(float(r["value"]) if r["value"] is not None else math.nan)
        return out

    a, b = table(results["old"]), table(results["new"])
    rows: list[Row] = []
    keys = list(a) + [k for k in b if k not in a]
    for key in keys:
        figure = f"bench {key[0]}: {key[1]}"
        if key not in a or key not in b:
            vals, unit = a.get(key) or b[key]
            have = f"{_fmt(min(vals))} {unit}"
            rows.append(Row(figure, have if key in a else "-", have if key in b else "-", "",
                            "only in " + ("old" if key in a else "new")))
            continue
        (va, unit), (vb, _) = a[key], b[key]
        figure += f" ({unit})"
        if unit in ("µs", "ms", "s", "ns"):
            rows.append(timing_row(figure, min(va), min(vb)))
        elif "real time" in unit:
            rows.append(timing_row(figure, max(va), max(vb), higher_is_better=True))
        else:
            rows.append(value_row(figure, va[0], vb[0], tol=1e-9))
    return rows


def markdown(rows: list[Row]) -> str:
    lines = ["| figure | old | new | ratio | verdict |", "| --- | ---: | ---: | ---: | --- |"]
    for r in rows:
        cells = (c.replace("|", "\\|") for c in (r.figure, r.old, r.new, r.ratio, r.verdict))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _git(args: list[str], cwd: Path) -> str:
    p = subprocess.run(["git", "-C", str(cwd), *args], capture_output=True, text=True, check=False)
    return p.stdout.strip() if p.returncode == 0 else "?"


def compare(base: Path, args: argparse.Namespace, work: Path, notes: list[str]) -> list[Row]:
    """Measure both trees (old = ``base``, new = this checkout); the table rows (details to ``notes``)."""
    old = Tree("old", base, work / "old")
    new = Tree("new", HERE, work / "new")
    trees = [old, new]
    for t in trees:
        t.work.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    stages = set(args.only)
    if "cycle" in stages:
        res = interleaved(trees, "cycle", args.rounds,
                          lambda t, i: {"cache": str(t.work / "sim.pickle"), "passes": args.passes,
                                        "set": dict(args.set)}, args.timeout)
        o, n = res["old"], res["new"]
        for side, got in (("old", o), ("new", n)):
            if args.set and got:
                left = got[-1].get("unknown") or []
                notes.append(f"cycle, {side} tree: --set " + ", ".join(f"{k}={v!r}" for k, v in args.set)
                             + (f"; not parameters of that tree, left out: {', '.join(left)}" if left else ""))
        rows.append(timing_row("Monitor.cycle per cycle, median (µs)", best(o, "cycle_us"), best(n, "cycle_us")))
        rows.append(timing_row("estimator per cycle, median (µs; Monitor._apply)", best(o, "estimator_us"),
                               best(n, "estimator_us")))
        rows.append(control_row("control: the same Python loop in these probes (ms)", best(o, "control_ms"),
                                best(n, "control_ms")))
        if o and n:
            rows.append(value_row("sim run: flagged cycles", float(o[-1]["flagged"]), float(n[-1]["flagged"])))
            rows.append(value_row("sim run: Σ|ε_z| over cycles (rad/s²)", o[-1]["sum_abs_eps"], n[-1]["sum_abs_eps"],
                                  tol=1e-9 * max(1.0, abs(o[-1]["sum_abs_eps"]))))
    if "replay" in stages:
        res = interleaved(trees, "replay", args.rounds,
                          lambda t, i: {"out": str(t.work / f"replay{i}"), "repeat": args.replay_repeat},
                          args.timeout)
        o, n = res["old"], res["new"]
        rows.append(timing_row("replay of the sample drive end to end (ms)", best(o, "replay_ms"),
                               best(n, "replay_ms")))
        rows.append(timing_row("the same, CPU time of the process (ms)", best(o, "replay_cpu_ms"),
                               best(n, "replay_cpu_ms")))
        rows.append(control_row("control: the same Python loop in these probes (ms)", best(o, "control_ms"),
                                best(n, "control_ms")))
        if o and n:
            rows += compare_csv(Path(o[-1]["csv"]), Path(n[-1]["csv"]))
    if "scenarios" in stages:
        got = [run_scenarios(t, args.jobs, args.timeout * 10) for t in trees]
        if got[0] is not None and got[1] is not None:
            same = got[0][1] == got[1][1]
            n_lines = len(got[0][1].splitlines())
            rows.append(Row("scenarios: the printed benchmark table", f"{n_lines} lines",
                            f"{len(got[1][1].splitlines())} lines", "", "identical" if same else "differs (see below)"))
            if not same:
                import difflib

                diff = difflib.unified_diff(got[0][1].splitlines(), got[1][1].splitlines(), "old", "new", lineterm="")
                notes.append("scenario table, old → new:\n```\n" + "\n".join(diff) + "\n```")
            rows += scenario_rows(got[0][0], got[1][0])
    if "bench" in stages:
        res = interleaved(trees, "bench", args.bench_rounds,
                          lambda t, i: {"areas": list(args.bench_areas), "quick": args.quick}, args.timeout * 10)
        for t in trees:
            for run in res[t.label]:
                for area, msg in run.get("errors", {}).items():
                    t.failures[f"bench {area}"] = msg
        if res["old"] or res["new"]:
            rows += bench_rows(res)
            rows.append(control_row("control: the same Python loop in the bench probes (ms)",
                                    best(res["old"], "control_ms"), best(res["new"], "control_ms")))
    for t in trees:
        for stage, msg in t.failures.items():
            rows.append(Row(f"FAILED in the {t.label} tree: {stage}", "", "", "", msg))
    return rows


def _setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of --set, the value read as YAML (``false``, ``0.5``, ``fast``)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), yaml.safe_load(value)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.compare", description=__doc__.split("\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--base", metavar="REV", help="git revision of the old code (checked out as a worktree)")
    src.add_argument("--base-dir", metavar="DIR", type=Path, help="an existing checkout of the old code")
    ap.add_argument("--rounds", "-n", type=int, default=5, help="alternating rounds for cycle and replay (best of N)")
    ap.add_argument("--passes", type=int, default=3, help="passes over the sim run per cycle probe (default 3)")
    ap.add_argument("--replay-repeat", type=int, default=2, help="timed replays per replay probe (default 2)")
    ap.add_argument("--bench-rounds", type=int, default=2, help="alternating rounds of the bench rows (default 2)")
    ap.add_argument("--bench-areas", nargs="+", default=list(BENCH_AREAS), metavar="AREA",
                    help=f"bench areas (default: {' '.join(BENCH_AREAS)})")
    ap.add_argument("--quick", action="store_true", help="bench areas in their --quick form")
    ap.add_argument("--jobs", "-j", type=int, default=2, help="--jobs of the scenario benchmark (default 2)")
    ap.add_argument("--only", nargs="+", choices=("cycle", "replay", "scenarios", "bench"),
                    default=["cycle", "replay", "scenarios", "bench"], help="stages to run (default: all)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", type=_setting,
                    help="a parameter of the cycle stage's monitor (YAML value; repeatable); a tree that has no such "
                         "parameter runs without it, named in the notes")
    ap.add_argument("--timeout", type=float, default=300.0, help="per probe, s (scenarios and bench: 10×)")
    ap.add_argument("--out", type=Path, help="also write the Markdown table to this file")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.bench_rounds < 1 or args.passes < 1 or args.replay_repeat < 1:
        ap.error("--rounds, --bench-rounds, --passes and --replay-repeat must be ≥ 1")

    started = time.perf_counter()
    notes: list[str] = []
    with tempfile.TemporaryDirectory(prefix="skid_compare_work_") as tmp:
        if args.base_dir is not None:
            base_label = f"{args.base_dir} ({_git(['rev-parse', '--short', 'HEAD'], args.base_dir)})"
            rows = compare(args.base_dir.resolve(), args, Path(tmp), notes)
        else:
            base_label = f"{args.base} ({_git(['rev-parse', '--short', args.base], HERE)})"
            with worktree(args.base) as base:
                rows = compare(base, args, Path(tmp), notes)
    head = _git(["rev-parse", "--short", "HEAD"], HERE)
    dirty = " + uncommitted changes" if _git(["status", "--porcelain", "--untracked-files=no"], HERE) else ""
    took = time.perf_counter() - started
    title = (f"old: {base_label}; new: {HERE} ({head}{dirty})\n{machine()}\ncycle and replay: best of "
             f"{args.rounds} alternating rounds; bench: best of {args.bench_rounds}; {took:.0f} s")
    text = "\n\n".join([title, markdown(rows), *notes]) + "\n"
    print(text)
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")
    bad = [r for r in rows if r.verdict.startswith(("SLOWER", "DIFFERS")) or r.figure.startswith("FAILED")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
