"""Smoke test of ``benchmarks/fleet.py`` at tiny sizes: its drives are real CAN logs the fleet reads,
and its memory sampler and throughput see the run (the figures themselves are not tested)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("pyarrow", reason="the optional extra 'fleet' is not installed (pip install '.[fleet]')")

from benchmarks import fleet as bench


def test_the_fleet_benchmark_drives_run_through_the_fleet_and_are_sampled(tmp_path):
    base = bench.base_drive(3.0, traffic_hz=200.0)
    assert base.span == pytest.approx(3.0, abs=0.1) and base.params["drive"] == "rear"
    paths = bench.write_fleet(tmp_path / "drives", base, 12, 1.0)
    assert len({p.read_bytes() for p in paths}) == 12 and {p.parent.name for p in paths} == \
        {f"veh{i}" for i in range(bench.VEHICLES)}
    params = bench.write_params(tmp_path / "car.yaml", base.params)
    out = tmp_path / "out"
    run = bench.run_fleet([str(tmp_path / "drives" / "*" / "*.log"), "--profile", "toyota", "--params", str(params),
                           "--workers", "1", "--out", str(out)], bench._env(str(tmp_path / "cache")))
    assert "12 drives: ran 12" in run.stdout and "12 ok" in run.stdout
    assert run.scheduler and max(kb for _t, kb in run.scheduler) > 30_000  # RSS of a Python process, in kB
    rate = bench.steady_rate(out)
    assert rate > 0 and math.isfinite(rate)
    peak, second, last = bench.quartiles([(i * 0.2, 1024 * (100 + i)) for i in range(8)])
    assert (peak, second, last) == (107.0, 102.5, 106.5)
