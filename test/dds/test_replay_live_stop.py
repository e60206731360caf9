"""A skid bag played live (``skid-monitor replay BAG --live``) to the installed node gives the
offline replay's skid-risk events (edges within 2 cycles), and then SIGINT, or in another run
SIGTERM, stops the node within 2 s with exit status 0: what the Jazzy pass of ``./run test`` checks
on Jazzy, and the Kilted pass on Kilted."""

from __future__ import annotations

import bisect
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from skid_monitor.bag.inputbag import as_read_back, write_input_bag
from skid_monitor.core.monitor import run_offline
from skid_monitor.core.params import validate
from skid_monitor.io.events import events
from skid_monitor.ros.playback import live_events

pytestmark = pytest.mark.dds
REPO = Path(__file__).resolve().parents[2]
T0 = 1_767_225_600.0
EDGE_CYCLES = 2  # an event's start and end within this many cycles of the offline replay's
STOP_WITHIN = 2.0  # s


def _params_yaml(path: Path, params: dict) -> Path:
    lines = ["skid_monitor:", "  ros__parameters:"]
    for k, v in params.items():
        if k.startswith(("vehicle.", "phi", "drive")):
            lines.append(f"    {k}: {v}" if isinstance(v, str) else f"    {k}: {float(v)!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _replay_live(bag: Path, domain: int) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(REPO))
    env.pop("ROS_LOCALHOST_ONLY", None)
    code = "import sys; from skid_monitor.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, "replay", str(bag), "--live", "--rate", "1"], env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_live_skid_bag_gives_the_offline_events_then_a_signal_stops_the_node(sig, start_node, dds_peer,
                                                                             ros_domain, tmp_path):
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Bool

    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    params = validate(run.params())
    offline = events(run_offline(as_read_back(samples), params))
    assert offline, "the simulated drive has no skid"
    bag = write_input_bag(tmp_path / "drive", samples, "mcap")

    node = start_node(ros_domain, ros_args=["-p", "use_sim_time:=true", "--params-file",
                                            str(_params_yaml(tmp_path / "params.yaml", params))])
    peer = dds_peer(ros_domain)
    clock = peer.subscribe(Clock, "/clock", QoSProfile(depth=1000))
    risk = peer.subscribe(Bool, "/skid_risk", QoSProfile(depth=1000))
    deadline = time.monotonic() + 20
    while peer.node.count_publishers("/skid_risk") == 0:  # the node is up
        assert node.alive(), node.stderr()
        assert time.monotonic() < deadline, "node did not come up"
        time.sleep(0.05)
    done = _replay_live(bag, ros_domain)
    assert done.returncode == 0, done.stderr
    time.sleep(0.5)
    assert node.alive(), node.stderr()

    t0 = time.monotonic()
    node.proc.send_signal(sig)
    code = node.wait(timeout=10)
    took = time.monotonic() - t0
    assert code == 0, node.stderr()
    assert took < STOP_WITHIN, f"stopped {took:.2f} s after {sig.name}"
    assert "Traceback" not in node.stderr(), node.stderr()

    # each /skid_risk sample at the /clock time it arrived at
    c_times, c_vals = list(clock.times), [m.clock.sec + m.clock.nanosec * 1e-9 for m in clock.msgs]
    series = []
    for msg, t in zip(list(risk.msgs), list(risk.times), strict=True):
        i = bisect.bisect_right(c_times, t) - 1
        if i >= 0:
            series.append((c_vals[i], bool(msg.data)))
    live = live_events(series, [])
    tol = EDGE_CYCLES / float(params["rate_hz"]) + 1e-6
    assert len(live) == len(offline), (live, offline)
    for a, b in zip(live, offline, strict=True):
        assert abs(a.start - b.start) <= tol and abs(a.end - b.end) <= tol, (a, b)
