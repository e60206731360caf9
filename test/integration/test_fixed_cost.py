"""The per-drive fixed cost (issue 15): what a ``canlog`` process imports and draws, as a user runs it.

Each run is a fresh ``python -m skid_monitor`` process with its own DBC cache directory; the
modules it loaded are read from ``sys.modules`` at its exit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HEAVY = ("matplotlib", "scipy", "filterpy", "cantools", "can", "rosbags", "distributed", "pyarrow")

# runs skid-monitor in this process and prints, at exit, which of HEAVY it imported
RUNNER = """\
import atexit, json, sys
atexit.register(lambda: print("MODULES " + json.dumps(sorted(m for m in {heavy!r} if m in sys.modules))))
from skid_monitor.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    """A 4 s candump log of the Toyota profile (simulated samples encoded through its DBC)."""
    import can

    from skid_monitor.can.config import resolve
    from skid_monitor.can.encode import encode_samples
    from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

    setup = resolve("toyota")
    samples = []
    for k in range(400):
        t = k / 100
        samples += [WheelSpeeds(t, 40.0, 40.2, 40.1, 40.3), YawRate(t, 0.1), Steering(t, 0.05),
                    Acceleration(t, 0.2, 1.4)]
    path = tmp_path_factory.mktemp("fixed_cost") / "drive.log"
    with can.Logger(str(path)) as w:
        for m in encode_samples(samples, setup.db, setup.smap, setup.params, t0=1_700_000_000.0):
            w.on_message_received(m)
    return path


def _run(args: list[str], cache: Path) -> tuple[set[str], str]:
    env = dict(os.environ, SKID_MONITOR_CACHE=str(cache), PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", RUNNER.format(heavy=HEAVY), *args], env=env, capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("MODULES "))
    return set(json.loads(line[len("MODULES "):])), proc.stdout


def test_canlog_imports_only_what_it_uses_and_draws_no_png_unless_asked(log, tmp_path):
    cache = tmp_path / "cache"
    out = tmp_path / "out"
    cmd = ["canlog", str(log), "--profile", "toyota"]
    first, _ = _run([*cmd, "--out", str(out)], cache)  # the DBC is parsed (cantools) and cached
    assert "cantools" in first and not first & {"matplotlib", "scipy", "filterpy", "rosbags"}
    assert list(cache.glob("dbc-*.json"))
    second, stdout = _run([*cmd, "--out", str(out)], cache)  # from the cache: no cantools, so no python-can either
    assert second == set(), second
    assert "drive.log: " in stdout and (out / "drive.csv").is_file() and (out / "drive.summary.json").is_file()
    assert not (out / "drive.png").exists()

    # asked for: the PNG (matplotlib), and filterpy with estimator.backend filterpy
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    estimator:\n      backend: filterpy\n")
    asked, _ = _run([*cmd, "--plot", "--params", str(params), "--out", str(tmp_path / "o2")], cache)
    assert {"matplotlib", "filterpy"} <= asked and not asked & {"cantools", "rosbags"}
    assert (tmp_path / "o2" / "drive.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_core_imports_no_plotting_no_scipy_no_filterpy():
    code = ("import sys, skid_monitor.core, skid_monitor.core.monitor, skid_monitor.model, skid_monitor.cli; "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(REPO)),
                          capture_output=True, text=True, timeout=60, check=True)
    assert proc.stdout.strip() == "[]"
