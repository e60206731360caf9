"""``skid-monitor demo --timeout S``: how long the demo waits for the node to come up (INTERFACE.md).
A node that cannot connect within S makes the demo say so in one line and fall back to the offline
replay (exit 0), and the node it started is stopped."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.dds
def test_demo_gives_up_on_the_node_after_timeout_and_replays_offline(ros_domain, tmp_path):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("AMENT_PREFIX_PATH", None)  # the node from this checkout (python -m skid_monitor.ros.node)
    # 0.1 s from the node's start: far less than a Python ROS node needs to start and be discovered
    # (seconds), so the demo must stop waiting at its own timeout (a match first seen past it is late)
    done = subprocess.run([sys.executable, "-m", "skid_monitor", "demo", "--out", str(tmp_path),
                           "--domain", str(ros_domain), "--timeout", "0.1"],
                          env=env, capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    out = done.stdout
    assert ("demo: offline (the node is not started: the live run failed: the node did not connect within "
            f"0.1 s (see {tmp_path / 'node.log'}))") in out, out
    assert "1 skid-risk event(s):" in out and (tmp_path / "result.csv").exists()
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "live_outputs").exists()
    # the node it started is gone (stopped by the demo, not left running): no process has its log dir
    left = []
    for p in (p for p in Path("/proc").iterdir() if p.name.isdigit()):
        try:
            if f"ROS_LOG_DIR={tmp_path / 'ros_log'}".encode() in (p / "environ").read_bytes():
                left.append(p.name)
        except OSError:
            continue
    assert not left, left
