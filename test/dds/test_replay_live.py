"""``skid-monitor replay BAG --live``: the installed node, judging the bag live over DDS with /clock,
raises the same skid-risk events as the offline replay, within one cycle of each edge. The node's
flag is read from its ``skid_state``, stamped with the cycle's /clock time (not from when a message
happened to arrive here)."""

from __future__ import annotations

import os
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

EDGE_CYCLES = 2  # an event's start and end within this many cycles of the offline replay's
REPO = Path(__file__).resolve().parents[2]
T0 = 1_767_225_600.0


def _params_yaml(path: Path, params: dict) -> Path:
    lines = ["skid_monitor:", "  ros__parameters:"]
    for k, v in params.items():
        if k.startswith(("vehicle.", "phi", "drive")):
            lines.append(f"    {k}: {v}" if isinstance(v, str) else f"    {k}: {float(v)!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _cli(args: list[str], domain: int, timeout: float = 60) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(REPO))
    env.pop("ROS_LOCALHOST_ONLY", None)
    code = "import sys; from skid_monitor.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.dds
def test_live_replay_through_installed_node_matches_offline(start_node, dds_peer, ros_domain, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Bool

    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    params = validate(run.params())
    offline = events(run_offline(as_read_back(samples), params))
    assert offline
    bag = write_input_bag(tmp_path / "drive", samples, "mcap")
    yaml = _params_yaml(tmp_path / "params.yaml", params)

    node = start_node(ros_domain, ros_args=["-p", "use_sim_time:=true", "--params-file", str(yaml)])
    peer = dds_peer(ros_domain)
    state = peer.subscribe(DiagnosticArray, "/skid_state", QoSProfile(depth=5000))
    risk = peer.subscribe(Bool, "/skid_risk", QoSProfile(depth=5000))
    deadline = time.monotonic() + 20
    while peer.node.count_publishers("/skid_risk") == 0:  # the node is up
        assert node.alive(), node.stderr()
        assert time.monotonic() < deadline, "node did not come up"
        time.sleep(0.05)
    done = _cli(["replay", str(bag), "--live", "--rate", "1"], ros_domain)
    assert done.returncode == 0, done.stderr
    assert "problem" not in done.stdout, done.stdout
    assert "/wheel_speeds:" in done.stdout and "/clock ticks" in done.stdout
    t_last = max(s.t for s in samples)
    assert state.wait_for(lambda ms: bool(ms) and _stamp(ms[-1]) >= t_last - 0.01, timeout=10), node.stderr()
    assert node.alive(), node.stderr()

    # the flag of each valid cycle at the cycle's time, as the node stamped it
    kv = [({x.key: x.value for x in m.status[0].values}, _stamp(m)) for m in list(state.msgs)]
    series = [(t, v["skid_risk"] == "1") for v, t in kv if v["valid"] == "1"]
    assert risk.wait_count(len(series), timeout=5)  # skid_risk on exactly those cycles
    assert [m.data for m in risk.msgs] == [f for _, f in series]
    # A real-time player over DDS (not lock-step: test_node_dds.py is): the node cycles where /clock had got
    # to when its timer fired, and an input published just before a tick can reach the node's reader after
    # that tick (two topics, two writers), so single cycles may differ from the offline grid. What a user
    # of `replay --live` gets is checked: the drive's events, each edge within EDGE_CYCLES of offline.
    live = live_events(series, [])
    tol = EDGE_CYCLES / float(params["rate_hz"]) + 1e-6
    assert len(live) == len(offline), (live, offline)
    for a, b in zip(live, offline, strict=True):
        assert abs(a.start - b.start) <= tol and abs(a.end - b.end) <= tol, (a, b)


@pytest.mark.dds
def test_live_without_subscribers_says_so(ros_domain, tmp_path):
    from skid_monitor.core.samples import Steering

    bag = write_input_bag(tmp_path / "b", [Steering(T0 + 0.01 * k, 0.0) for k in range(20)], "mcap")
    done = _cli(["replay", str(bag), "--live", "--rate", "4", "--wait", "0.5"], ros_domain)
    assert done.returncode == 0, done.stderr
    assert "no subscriber within 0.5 s on /steering_angle, /clock" in done.stdout
    assert "/steering_angle: 20 message(s)" in done.stdout


@pytest.mark.parametrize(("args", "says"), [
    (["--namespace", "bad!ns"], "--namespace 'bad!ns' is not a valid ROS 2 namespace: namespace must not "
                                "contain characters other than alphanumerics, '_', or '/'"),
    (["--namespace", "1car"], "--namespace '1car' is not a valid ROS 2 namespace: namespace must not have a "
                              "token that starts with a number"),
    (["--wait", "-1"], "--wait must be a number of seconds ≥ 0, got -1"),
    (["--params", "car.yaml", "--no-plot"],  # ignored by --live: a mistake, not a silent no-op
     "--params, --no-plot: only without --live (which plays the bag to a running node and writes nothing)"),
])
def test_live_refuses_bad_options_in_one_line(tmp_path, capsys, args, says):
    """Checked before anything is published (no DDS traffic starts)."""
    from skid_monitor.cli import main
    from skid_monitor.core.samples import Steering

    bag = write_input_bag(tmp_path / "b", [Steering(T0 + 0.01 * k, 0.0) for k in range(5)], "mcap")
    assert main(["replay", str(bag), "--live", *args]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"skid-monitor replay: error: {says}"]


def test_live_and_demo_refuse_a_domain_dds_cannot_map(tmp_path, capsys, monkeypatch):
    from skid_monitor.cli import main
    from skid_monitor.core.samples import Steering

    bag = write_input_bag(tmp_path / "b", [Steering(T0 + 0.01 * k, 0.0) for k in range(5)], "mcap")
    monkeypatch.setenv("ROS_DOMAIN_ID", "300")
    assert main(["replay", str(bag), "--live"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "skid-monitor replay: error: ROS_DOMAIN_ID=300: must be from 0 to 232"]
    assert main(["demo", "--domain", "233", "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "skid-monitor demo: error: ROS_DOMAIN_ID=233: must be from 0 to 232"]


def test_ros1_messages_are_converted_to_ros2(tmp_path):
    """A ROS 1 bag's Imu/JointState (Header with seq) become valid ROS 2 messages for --live."""
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import Imu, JointState

    from skid_monitor.core.samples import WheelSpeeds, YawRate
    from skid_monitor.ros.playback import _copy

    bag = write_input_bag(tmp_path / "d.bag", [WheelSpeeds(T0 + 1.5, 1.0, 2.0, 3.0, 4.0), YawRate(T0 + 1.6, 0.25)],
                          "ros1")
    ts2 = get_typestore(Stores.ROS2_KILTED)
    with AnyReader([bag]) as reader:
        got = {}
        for conn, _, raw in reader.messages():
            msg = _copy(reader.typestore.deserialize_ros1(raw, conn.msgtype), conn.msgtype, ts2)
            got[conn.topic] = bytes(ts2.serialize_cdr(msg, conn.msgtype))
    js = deserialize_message(got["/wheel_speeds"], JointState)
    assert list(js.velocity) == [1.0, 2.0, 3.0, 4.0] and js.name[0] == "wheel_fl"
    assert js.header.stamp.sec == int(T0 + 1) and js.header.stamp.nanosec == 500_000_000
    imu = deserialize_message(got["/imu"], Imu)
    assert imu.angular_velocity.z == 0.25
