"""benchmarks.compare: the verdicts of the side-by-side table (no subprocesses, no timing)."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import pytest

from benchmarks import compare

Run = dict[str, Any]

SCEN_COLS = ["name", "kind", "truth", "t_event", "t_beta5", "max_beta_deg", "flag_monitor", "lead_monitor",
             "share_monitor", "pre_event_monitor", "flag_baseline", "lead_baseline", "share_baseline",
             "pre_event_baseline", "rmse_beta_deg", "rmse_delta1_deg", "rmse_s_x", "sim_cpu_s", "monitor_cpu_s",
             "monitor_error"]


def _scen(path: Path, rows: list[Run]) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, SCEN_COLS)
        w.writeheader()
        for r in rows:
            base: Run = dict.fromkeys(SCEN_COLS, "")
            base.update({"kind": "k", "pre_event_monitor": 0, "pre_event_baseline": 0, "rmse_beta_deg": 0.2,
                         "rmse_delta1_deg": 0.1, "rmse_s_x": 0.01})
            base.update(r)
            w.writerow(base)
    return path


def _verdicts(rows: list[compare.Row]) -> dict[str, str]:
    return {r.figure: r.verdict for r in rows}


def test_timing_verdicts() -> None:
    assert compare.timing_row("t", 100.0, 104.9).verdict == "ok"
    assert compare.timing_row("t", 100.0, 106.0).verdict.startswith("SLOWER")
    assert compare.timing_row("speed", 100.0, 96.0, higher_is_better=True).verdict == "ok"
    assert compare.timing_row("speed", 100.0, 90.0, higher_is_better=True).verdict.startswith("SLOWER")
    assert compare.timing_row("t", None, 1.0).verdict == "n/a"


def test_scenarios_same_within_one_cycle(tmp_path: Path) -> None:
    old: list[Run] = [{"name": "a", "truth": "skid", "flag_monitor": 1.00, "lead_monitor": 0.40, "flag_baseline": 1.1,
            "lead_baseline": 0.3},
           {"name": "b", "truth": "stable"}]
    new = [dict(old[0], flag_monitor=1.01, lead_monitor=0.39, rmse_beta_deg=0.205), old[1]]
    rows = compare.scenario_rows(_scen(tmp_path / "o.csv", old), _scen(tmp_path / "n.csv", new))
    assert not [r for r in rows if r.verdict.startswith("DIFFERS")], rows


def test_scenarios_differ(tmp_path: Path) -> None:
    old: list[Run] = [{"name": "a", "truth": "skid", "flag_monitor": 1.00, "lead_monitor": 0.40},
           {"name": "b", "truth": "stable"}]
    new = [dict(old[0], flag_monitor=1.03, lead_monitor=0.37, rmse_beta_deg=0.25),
           dict(old[1], flag_monitor=2.0)]
    v = _verdicts(compare.scenario_rows(_scen(tmp_path / "o.csv", old), _scen(tmp_path / "n.csv", new)))
    assert v["scenarios: runs with the same flags (monitor and ESC baseline)"].startswith("DIFFERS")
    assert v["scenarios: max |Δ first flag|, |Δ lead| (s)"].startswith("DIFFERS")
    assert v["scenarios: max |Δ β RMSE| per run (°)"].startswith("DIFFERS")
    assert v["scenarios: monitor false alarms"].startswith("DIFFERS")


def test_result_csv(tmp_path: Path) -> None:
    head = "t,v_x,skid_risk,status\n"
    (tmp_path / "a.csv").write_text(head + "0.01,10.0,0,OK\n0.02,nan,1,OK\n", encoding="utf-8")
    (tmp_path / "b.csv").write_text(head + "0.01,10.0,0,OK\n0.02,nan,1,OK\n", encoding="utf-8")
    (tmp_path / "c.csv").write_text(head + "0.01,10.00001,0,OK\n0.02,nan,0,OK\n", encoding="utf-8")
    same = compare.compare_csv(tmp_path / "a.csv", tmp_path / "b.csv")
    assert [r.verdict for r in same] == ["identical", "identical"]
    differ = compare.compare_csv(tmp_path / "a.csv", tmp_path / "c.csv")
    assert differ[0].verdict == "DIFFERS: skid_risk (1 cells)"
    assert differ[1].verdict.startswith("DIFFERS") and "v_x" in differ[1].figure


def test_bench_rows_matched_by_area_and_name() -> None:
    def run(value: float, extra: bool = False) -> Run:
        rows = [{"area": "estimator", "name": "cycle", "value": value, "unit": "µs"},
                {"area": "replay", "name": "speed", "value": 1000.0 / value, "unit": "× real time"},
                {"area": "model", "name": "missed", "value": 19.0, "unit": "states"}]
        if extra:
            rows.append({"area": "model", "name": "new figure", "value": 1.0, "unit": "s"})
        return {"rows": rows}

    v = _verdicts(compare.bench_rows({"old": [run(50.0), run(40.0)], "new": [run(41.0, extra=True)]}))
    assert v["bench estimator: cycle (µs)"] == "ok"  # best of the old rounds: 40 vs 41
    assert v["bench replay: speed (× real time)"] == "ok"
    assert v["bench model: missed (states)"] == "same"
    assert v["bench model: new figure"] == "only in new"


def test_markdown_escapes_pipes() -> None:
    text = compare.markdown([compare.Row("max |Δ|", "1", "1", "", "same")])
    assert "max \\|Δ\\|" in text


def test_set_reads_key_and_yaml_value() -> None:
    """--set KEY=VALUE: the value as YAML (so false is a bool and 0.5 a float); no '=' is a usage error."""
    assert compare._setting("friction.learn=false") == ("friction.learn", False)
    assert compare._setting(" phi =0.5") == ("phi", 0.5)
    assert compare._setting("estimator.backend=fast") == ("estimator.backend", "fast")
    for bad in ("friction.learn", "=1"):
        with pytest.raises(argparse.ArgumentTypeError):
            compare._setting(bad)
