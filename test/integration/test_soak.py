"""Short soak (≤ 20 s): minutes of 100 Hz driving through the Monitor without memory or queue growth,
and a few seconds through the real node over DDS (loopback, own ROS domain) without its RSS growing.

The long runs: ``PYTHONPATH=. python tools/soak.py`` (1 h of driving, 60 s node).
"""

from __future__ import annotations

import base64
import math
import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import soak

REPO = Path(__file__).resolve().parents[2]


def _soak_monitor_in_a_fresh_process() -> soak.SoakResult:
    """``soak.soak_monitor`` in its own interpreter: the test process's RSS after hundreds of tests
    (Dask, rclpy and pyarrow threads of earlier tests still allocating) is not the monitor's."""
    code = ("import base64, pickle; from benchmarks import soak; "
            "r = soak.soak_monitor(drive_s=120.0, warmup_s=10.0, tracemalloc_s=5.0); "
            "print(base64.b64encode(pickle.dumps(r)).decode())")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    result = pickle.loads(base64.b64decode(done.stdout.strip().splitlines()[-1]))
    assert isinstance(result, soak.SoakResult)
    return result


@pytest.mark.slow
def test_monitor_soak_two_minutes_flat_memory():
    r = _soak_monitor_in_a_fresh_process()
    assert r.cycles == 12000
    assert r.unaccounted == 0 and r.buffered_end == 0
    assert r.rss_growth_mb <= 2.0, r  # the hour's target is 5 MB; 2 min must stay well inside
    assert r.objects_after - r.objects_before <= 200, (r.objects_before, r.objects_after)
    assert r.tracemalloc_retained < 64 * 1024, r.tracemalloc_retained
    assert r.statuses["ok"] > 0 and r.flagged_cycles > 0  # it really drove: evaluated and flagged


@pytest.mark.slow
@pytest.mark.dds
def test_node_soak_over_dds(ros_domain):
    """Bounds from the parameters, not from this machine's speed (the rate it reaches: ``benchmarks/soak.py``):
    never more than one skid_risk per cycle; valid and publishing at least once per input_timeout."""
    from skid_monitor.core.params import defaults

    duration, rate_hz, timeout = 4.0, 100.0, float(defaults()["input_timeout"])
    r = soak.soak_node(duration_s=duration, warmup_s=1.5, rate_hz=rate_hz, domain_id=ros_domain)
    assert r.exit_code == 0
    assert r.rss_growth_mb <= 3.0, r.rss_trace
    assert duration / timeout <= r.skid_risk_msgs <= duration * rate_hz + 2, r.skid_risk_msgs
    assert r.diagnostics_levels, "no /diagnostics from the node"


def test_bench_cli_prints_one_table(capsys):
    """``skid-monitor bench --quick --only model --markdown``: header, a pasteable table, the notes."""
    from benchmarks import BenchRow
    from skid_monitor.cli import main
    from skid_monitor.cli.bench import format_plain

    assert main(["bench", "--quick", "--only", "model", "--markdown"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("- machine: ") and any(x.startswith("- packages: numpy ") for x in lines)
    assert "| area | figure | value | unit | baseline | baseline value | ratio | target |" in lines
    rows = [x for x in lines if x.startswith("| model |")]
    assert rows, out  # benchmarks/model.py is part of the checkout: it ran
    assert not any("model: failed" in x or "model: skipped" in x for x in lines), out
    for row in rows:  # each figure a finite number with its unit (a `\|` inside a cell is no column)
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", row.strip().strip("|"))]
        assert len(cells) == 8 and math.isfinite(float(cells[2])) and cells[3], row
    plain = format_plain([BenchRow("soak", "RSS growth", 0.25, "MB", "none", 0.5, "≤ 5 MB")])
    assert plain[0].split() == ["area", "figure", "value", "unit", "baseline", "baseline", "value", "ratio", "target"]
    assert plain[2].split()[:6] == ["soak", "RSS", "growth", "0.25", "MB", "none"]
    assert plain[2].split()[6:] == ["0.5", "0.5", "≤", "5", "MB"]  # baseline value, ratio, target


def test_replay_bench_plumbing_floor_does_the_monitors_bookkeeping():
    """The replay bench's floor (PlumbingMonitor) runs the same cycles and sample accounting as the
    real monitor on the sample drive, only without the mathematics (so monitor − plumbing is the
    filter, model and gate)."""
    from benchmarks.replay import DATA, plumbing_monitor
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.core.monitor import Monitor, run_offline
    from skid_monitor.io.param_files import load_params_file

    params = load_params_file(DATA / "sample_drive.yaml")
    with BagInput(DATA / "sample_drive.mcap", params) as source:
        samples = list(source.samples())
    real, floor = Monitor(params), plumbing_monitor(params)
    r_real = list(run_offline(samples, monitor=real))
    r_floor = list(run_offline(samples, monitor=floor))
    assert [r.t for r in r_floor] == [r.t for r in r_real]
    assert floor.counts() == real.counts()  # every sample used, none lost, in both
    assert any(r.skid_risk for r in r_real)  # the drive has its skid: the real monitor did work
    assert floor.est.t is None  # the filter was never touched
