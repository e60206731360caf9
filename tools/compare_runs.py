#!/usr/bin/env python3
"""Compare the outputs of two checkouts' runs, side by side: flags exactly, numbers within a relative tolerance.

Give two folders written by the same commands on the old and the new code (``scenarios --out``,
``replay --out``, ``canlog --out``, ``fleet --out``). Every ``.csv`` and ``.parquet`` file under the
first is paired with the file at the same relative path under the second, and their rows are paired:
``scenarios.csv`` by (name, sim, seed, phi), every other table by its order (its ``t`` compared
too). Per pair of cells in the columns both have:

- flag columns (``FLAG_COLUMNS``: the published flag, its times and shares, the raw risk, the
  status) and every non-numeric cell: identical text;
- numbers: equal, both nan, or |a − b| ≤ rtol·max(|a|, |b|) (``--rtol``, default 1e-9); a pair both
  below ``--atol`` (default 1e-12) in magnitude counts as equal (a relative difference of two
  values at rounding level near zero is no difference);
- the CPU-time columns (``IGNORED``) are skipped, and a column only one side has is listed.

One line per file (rows, flags identical or not, the largest relative difference and where), then a
summary; exit 1 if any flag differs or any number is beyond the tolerance.

The side by side of a refactoring (old = a throwaway checkout of the base, ``git worktree add --detach
/tmp/old base``; run each from its own tree, ``PYTHONPATH=<tree>``, the same inputs for both):

    python -m skid_monitor scenarios --jobs 2 --sim both --seeds 0,1,2 --phi-unknown --out /tmp/cmp/<old|new>-scen
    skid-monitor replay skid_monitor/data/sample_drive.mcap --params skid_monitor/data/sample_drive.yaml \
        --out /tmp/cmp/<old|new>-replay
    skid-monitor canlog toyota_rav4_2020_city_drive.log --profile toyota --out /tmp/cmp/<old|new>-canlog
    python tools/make_fleet_example.py /tmp/cmp/flr     # once, then in /tmp/cmp/flr:
    skid-monitor fleet --manifest fleet.csv --profile bmw_e9x --out /tmp/cmp/<old|new>-fleet --workers 1
    python tools/compare_runs.py /tmp/cmp/old-scen /tmp/cmp/new-scen      # and so on for each pair
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

FLAG_COLUMNS = frozenset({
    "skid_risk", "raw_risk", "status", "flag_monitor", "lead_monitor", "share_monitor", "pre_event_monitor",
    "flag_baseline", "lead_baseline", "share_baseline", "pre_event_baseline", "t_evidence", "share_understeer",
    "truth", "monitor_error",
})
IGNORED = frozenset({"sim_cpu_s", "monitor_cpu_s", "wall_s", "cpu_s", "elapsed_s", "processing_s"})  # timings
SCENARIO_KEY = ("name", "sim", "seed", "phi")


@dataclass
class FileResult:
    """The comparison of one pair of files."""

    path: str
    rows: int = 0
    runs: int = 0  # scenario rows, or 1 for a result table
    runs_flags_identical: int = 0
    flag_diffs: list[str] = field(default_factory=list)
    number_diffs: int = 0
    max_rel: float = 0.0
    max_where: str = ""
    only_old: list[str] = field(default_factory=list)
    only_new: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def _read(path: Path) -> list[dict[str, str]]:
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        return [{k: _text(v) for k, v in row.items()} for row in table.to_pylist()]
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _text(v: object) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v)
    return "" if v is None else str(v)


def _number(s: str) -> float | None:
    try:
        return float(s)
    except ValueError:
        return None


def _rel(a: float, b: float, atol: float) -> float:
    """The relative difference of two numbers (0: equal, both nan, both the same inf, or both below atol)."""
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    if abs(a) < atol and abs(b) < atol:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b))


def _pairs(old: list[dict[str, str]], new: list[dict[str, str]], res: FileResult
           ) -> Iterator[tuple[str, dict[str, str], dict[str, str]]]:
    if old and all(k in old[0] for k in SCENARIO_KEY):
        def key(r: dict[str, str]) -> tuple[str, ...]:
            return tuple(r[k] for k in SCENARIO_KEY)
        new_by = {key(r): r for r in new}
        for r in old:
            k = key(r)
            if k not in new_by:
                res.problems.append(f"run {k} missing in the new output")
                continue
            yield "/".join(k), r, new_by.pop(k)
        for k in new_by:
            res.problems.append(f"run {k} only in the new output")
        return
    if len(old) != len(new):
        res.problems.append(f"{len(old)} rows against {len(new)}")
    for i, (a, b) in enumerate(zip(old, new, strict=False)):
        yield f"row {i}", a, b


def compare_file(old_path: Path, new_path: Path, rel_path: str, rtol: float, atol: float) -> FileResult:
    """Compare one pair of tables (module docstring)."""
    res = FileResult(rel_path)
    old, new = _read(old_path), _read(new_path)
    cols_old = list(old[0]) if old else []
    cols_new = list(new[0]) if new else []
    res.only_old = [c for c in cols_old if c not in cols_new]
    res.only_new = [c for c in cols_new if c not in cols_old]
    cols = [c for c in cols_old if c in cols_new and c not in IGNORED]
    scenario = bool(old) and all(k in old[0] for k in SCENARIO_KEY)
    table_flags_ok = True
    for where, a, b in _pairs(old, new, res):
        res.rows += 1
        run_flags_ok = True
        for c in cols:
            x, y = a[c], b[c]
            if x == y:
                continue
            nx, ny = _number(x), _number(y)
            if c in FLAG_COLUMNS or nx is None or ny is None:
                run_flags_ok = False
                res.flag_diffs.append(f"{where} {c}: {x!r} → {y!r}")
                continue
            d = _rel(nx, ny, atol)
            if d > res.max_rel:
                res.max_rel, res.max_where = d, f"{where} {c}: {x} → {y}"
            if d > rtol:
                res.number_diffs += 1
        if scenario:
            res.runs += 1
            res.runs_flags_identical += run_flags_ok
        table_flags_ok = table_flags_ok and run_flags_ok
    if not scenario:
        res.runs, res.runs_flags_identical = 1, int(table_flags_ok and not res.problems)
    return res


def _files(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.rglob("*")) if p.suffix in (".csv", ".parquet")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="folder of the old code's outputs")
    ap.add_argument("new", type=Path, help="folder of the new code's outputs (same commands)")
    ap.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance of numbers (default 1e-9)")
    ap.add_argument("--atol", type=float, default=1e-12, help="numbers both below this are equal (default 1e-12)")
    ap.add_argument("--show", type=int, default=5, help="differences listed per file (default 5)")
    args = ap.parse_args(argv)
    for d in (args.old, args.new):
        if not d.is_dir():
            print(f"compare_runs: error: not a folder: {d}", file=sys.stderr)
            return 2
    old, new = _files(args.old), _files(args.new)
    bad = False
    runs = same = files = 0
    worst, worst_where = 0.0, ""
    for rel in sorted(set(old) | set(new)):
        if rel not in old or rel not in new:
            print(f"{rel}: only in the {'old' if rel in old else 'new'} output")
            bad = True
            continue
        r = compare_file(old[rel], new[rel], rel, args.rtol, args.atol)
        files += 1
        runs += r.runs
        same += r.runs_flags_identical
        if r.max_rel > worst:
            worst, worst_where = r.max_rel, f"{rel}: {r.max_where}"
        ok = not (r.flag_diffs or r.number_diffs or r.problems)
        bad = bad or not ok
        extra = "".join([f"; columns only old: {', '.join(r.only_old)}" if r.only_old else "",
                         f"; columns only new: {', '.join(r.only_new)}" if r.only_new else ""])
        print(f"{rel}: {r.rows} rows, flags identical in {r.runs_flags_identical}/{r.runs} run(s), "
              f"{r.number_diffs} number(s) beyond rtol, max rel diff {r.max_rel:.3g}"
              + (f" ({r.max_where})" if r.max_rel else "") + extra)
        for line in (r.problems + r.flag_diffs)[: args.show]:
            print(f"  {line}")
    print(f"summary: {files} file pair(s), {runs} run(s), flags identical in {same}, "
          f"max rel diff {worst:.3g}" + (f" ({worst_where})" if worst else "")
          + f"; {'OK' if not bad else 'DIFFERENT'} at rtol {args.rtol:g}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
