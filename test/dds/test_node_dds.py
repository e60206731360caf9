"""The installed ``node`` over real DDS: simulated drives in, skid risk and diagnostics out.

Lock-step runs use ``use_sim_time``: the test publishes /clock one cycle at a time and waits for the
node's output, so the node's cycles land on the offline grid k / rate_hz and its outputs can be
compared with ``run_offline`` on the same samples. Stamped inputs (JointState, Imu) are sent two
cycles ahead. Steering (Float64, no stamp) is stamped by the node with the time of the cycle that
reads it: the test sends it right after the output of cycle j and waits 15 ms before it advances the
clock, so cycle j+1 reads it, stamped t_{j+1}; the offline list carries it at t_{j+1}. The only
difference left is the rounding of t through nanoseconds (k·10⁷ ns · 1e-9 vs k / 100, ≤ 1 ulp),
hence the 1e-6 relative tolerance. Steering goes at 10 Hz to keep these waits short.
"""

from __future__ import annotations

import math
import re
import threading
import time
from pathlib import Path

import node_peer
import numpy as np
import pytest
import yaml

from skid_monitor.core.monitor import run_offline
from skid_monitor.core.params import validate
from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate
from skid_monitor.io import outputs
from skid_monitor.sim import simulator as sim

pytestmark = pytest.mark.dds

RATE = 100.0
STEER_EVERY = 10  # cycles between steering messages in lock-step runs
STEER_MARGIN = 0.015  # s between a steering message and the next /clock (the node stamps it on receipt)
FLOATS = ("epsilon_z", "v_xstab", "slip_ratio", "front_slip_angle", "sideslip_angle")


def write_params(path: Path, values: dict) -> Path:
    path.write_text(yaml.safe_dump({"skid_monitor": {"ros__parameters": values}}))
    return path


def reliable(depth: int = 1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def output_recorders(peer):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Bool, Float64

    outs = {name: peer.subscribe(Float64, name, reliable()) for name in FLOATS}
    outs["skid_risk"] = peer.subscribe(Bool, "skid_risk", reliable())
    outs["/diagnostics"] = peer.subscribe(DiagnosticArray, "/diagnostics", reliable())
    outs["skid_state"] = peer.subscribe(DiagnosticArray, "skid_state", reliable())  # every cycle
    return outs


def input_publishers(peer, qos):
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64

    return {
        "wheel_speeds": peer.publisher(JointState, "wheel_speeds", qos),
        "imu": peer.publisher(Imu, "imu", qos),
        "steering_angle": peer.publisher(Float64, "steering_angle", qos),
        "road_friction": peer.publisher(Float64, "road_friction", qos),
    }


def lockstep(peer, samples, params: dict):
    """Drive the node through ``samples`` in lock-step; return (node outputs, offline results)."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    pubs = input_publishers(peer, reliable())
    clock = peer.publisher(Clock, "/clock", reliable(10))
    outs = output_recorders(peer)
    endpoints = [pubs["wheel_speeds"], pubs["imu"], pubs["steering_angle"], clock, *outs.values()]
    assert peer.wait_matched(endpoints), "the node's topics were not discovered"

    stamped = [(topic, msg, node_peer.ros_seconds(t)) for topic, msg, t in node_peer.messages(samples)
               if topic in ("wheel_speeds", "imu")]
    steer = [s for s in samples if isinstance(s, Steering)]
    k0 = math.ceil(stamped[0][2] * RATE - 1e-9)
    k_last = math.ceil(stamped[-1][2] * RATE - 1e-9)
    batches: dict[int, list] = {}
    for topic, msg, t in stamped:
        batches.setdefault(math.ceil(t * RATE - 1e-9), []).append((topic, msg))
    # steering value sent after cycle j: the latest simulated steering sample at or before t_j
    plan: dict[int, float] = {}
    i = 0
    for k in range(k0, k_last, STEER_EVERY):
        while i + 1 < len(steer) and steer[i + 1].t <= k / RATE:
            i += 1
        plan[k] = steer[i].angle
    offline_samples: list = []  # what the node gets: stamps through (sec, nanosec), steering re-stamped
    for s in samples:
        if isinstance(s, WheelSpeeds):
            offline_samples.append(WheelSpeeds(node_peer.ros_seconds(s.t), s.fl, s.fr, s.rl, s.rr))
        elif isinstance(s, YawRate):
            offline_samples.append(YawRate(node_peer.ros_seconds(s.t), s.r))
        elif isinstance(s, Acceleration):
            offline_samples.append(Acceleration(node_peer.ros_seconds(s.t), s.ax, s.ay))
    offline_samples += [Steering(min((k + 1) * 10_000_000 * 1e-9, (k + 1) / RATE), a) for k, a in plan.items()]
    offline_samples.sort(key=lambda s: s.t)
    offline = list(run_offline(offline_samples, params))
    grid = [round(r.t * RATE) for r in offline]
    assert grid == list(range(k0, k0 + len(grid))), "offline grid is not contiguous"

    def publish_batch(k: int) -> None:
        for topic, msg in batches.get(k, ()):
            pubs[topic].publish(msg)

    time.sleep(0.5)  # our side has matched; give the node's side time to match our writers too
    publish_batch(k0)
    publish_batch(k0 + 1)
    time.sleep(0.2)
    for n, k in enumerate(grid):
        ns = k * 10_000_000
        stamp = Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))
        clock.publish(stamp)
        # the first /clock may reach the node before its (best-effort) reader knows our writer: repeat it
        while n == 0 and not outs["skid_state"].wait_count(1, timeout=0.2):
            clock.publish(stamp)
        assert outs["skid_state"].wait_count(n + 1, timeout=10), f"no output for cycle t = {k / RATE:.2f} s"
        publish_batch(k + 2)
        if k in plan:
            pubs["steering_angle"].publish(node_peer.float64(plan[k]))
            time.sleep(STEER_MARGIN)
    outs["skid_risk"].wait_count(sum(1 for r in offline if outputs.is_valid(r)), timeout=5)
    for name in FLOATS:
        expected = sum(1 for r in offline if outputs.float_output(r, name) is not None)
        outs[name].wait_count(expected, timeout=5)
    return outs, offline


def assert_matches_offline(outs, offline) -> None:
    """What the node sent is what io.outputs makes of the offline results: skid_risk on the valid
    cycles, each Float64 NaN while blind, else only where it has a value."""
    risk = [m.data for m in outs["skid_risk"].msgs]
    assert risk == [r.skid_risk for r in offline if outputs.is_valid(r)]
    assert [m.status[0].level for m in outs["skid_state"].msgs] == [bytes([int(r.level)]) for r in offline]
    for name in FLOATS:
        got = np.array([m.data for m in outs[name].msgs])
        want = np.array([x for r in offline if (x := outputs.float_output(r, name)) is not None])
        assert got.shape == want.shape, f"{name}: {got.shape[0]} messages, offline {want.shape[0]} values"
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9, err_msg=name)  # NaN where NaN


def sim_params(run, tmp_path: Path, **extra) -> tuple[Path, dict]:
    values = {**run.params(), "qos.inputs": "reliable", **extra}
    checked = validate(values)
    return write_params(tmp_path / "sim.yaml", {**values, "use_sim_time": True}), checked


@pytest.mark.flaky(reruns=2)  # real-time DDS timing: a starved machine can delay delivery
@pytest.mark.parametrize("scenario, risk", [("power_oversteer", True), ("steady_bend", False)])
def test_lockstep_matches_offline(scenario, risk, start_node, dds_peer, ros_domain, tmp_path):
    sc = sim.standard_power_oversteer() if scenario == "power_oversteer" else sim.standard_steady_bend()
    run = sim.simulate(sc, seed=3)
    path, params = sim_params(run, tmp_path)
    node = start_node(ros_domain, ["--params-file", str(path)])
    peer = dds_peer(ros_domain)
    outs, offline = lockstep(peer, run.samples, params)
    assert node.alive(), node.stderr()
    flagged = [m.data for m in outs["skid_risk"].msgs]
    assert any(flagged) is risk, f"{scenario}: skid_risk ever true = {any(flagged)}"
    assert_matches_offline(outs, offline)
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


def _level(diag_msg) -> int:
    return diag_msg.status[0].level[0] if isinstance(diag_msg.status[0].level, bytes) else diag_msg.status[0].level


def _values(diag_msg) -> dict[str, str]:
    return {kv.key: kv.value for kv in diag_msg.status[0].values}


class LivePublisher(threading.Thread):
    """Straight drive at 10 m/s published at 50 Hz with wall-clock stamps; channels can be paused."""

    def __init__(self, pubs, wheel_radius: float = 0.29) -> None:
        super().__init__(daemon=True)
        self.pubs, self.w = pubs, 10.0 / wheel_radius
        self.paused: set[str] = set()
        self.stop_event = threading.Event()

    def run(self) -> None:
        while not self.stop_event.is_set():
            t = time.time()
            if "wheel_speeds" not in self.paused:
                self.pubs["wheel_speeds"].publish(node_peer.joint_state(WheelSpeeds(t, *[self.w] * 4)))
            if "imu" not in self.paused:
                self.pubs["imu"].publish(node_peer.imu(t, YawRate(t, 0.0), Acceleration(t, 0.0, 0.0)))
            if "steering_angle" not in self.paused:
                self.pubs["steering_angle"].publish(node_peer.float64(0.0))
            self.stop_event.wait(0.02)


@pytest.mark.flaky(reruns=2)  # real-time DDS timing: a starved machine can delay delivery
def test_diagnostics_stale_names_input_and_recovers(start_node, dds_peer, ros_domain):
    node = start_node(ros_domain)
    peer = dds_peer(ros_domain)
    from rclpy.qos import qos_profile_sensor_data

    pubs = input_publishers(peer, qos_profile_sensor_data)
    outs = output_recorders(peer)
    assert peer.wait_matched([pubs["wheel_speeds"], pubs["imu"], pubs["steering_angle"], outs["/diagnostics"]])
    live = LivePublisher(pubs)
    live.start()
    try:
        diag = outs["/diagnostics"]
        assert diag.wait_for(lambda ms: ms and _level(ms[-1]) == 0, timeout=10), "never OK"
        n_ok = len(diag)
        live.paused.add("steering_angle")
        t_pause = time.monotonic()
        assert diag.wait_for(lambda ms: len(ms) > n_ok and _level(ms[-1]) == 3, timeout=5), "never STALE"
        stale_after = diag.times[-1] - t_pause
        st = diag.msgs[-1].status[0]
        assert "steering_angle" in st.message
        assert dict((kv.key, kv.value) for kv in st.values)["stale inputs"] == "steering_angle"
        assert st.name == "/skid_monitor: skid risk" and st.hardware_id == "skid_monitor"
        n_risk = len(outs["skid_risk"])
        time.sleep(0.3)
        assert not any(m.data for m in outs["skid_risk"].msgs[n_risk:])
        assert 0.2 < stale_after < 1.0, f"STALE {stale_after:.3f} s after the input stopped (timeout 0.25 s)"
        n_stale = len(diag)
        live.paused.clear()
        assert diag.wait_for(lambda ms: len(ms) > n_stale and _level(ms[-1]) == 0, timeout=5), "never OK again"
        # road_friction overrides the parameter phi (0.8) while fresh
        for _ in range(5):
            pubs["road_friction"].publish(node_peer.float64(0.35))
            time.sleep(0.05)
        assert diag.wait_for(lambda ms: _values(ms[-1]).get("phi") == "0.35", timeout=3), _values(diag.msgs[-1])
    finally:
        live.stop_event.set()
        live.join()
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


@pytest.mark.flaky(reruns=2)  # real-time DDS timing: a starved machine can delay delivery
def test_live_power_oversteer_raises_risk(start_node, dds_peer, ros_domain):
    """Real time, SensorDataQoS, no sim time: the drive replayed with wall-clock stamps."""
    run = sim.simulate(sim.standard_power_oversteer(), seed=4)
    args = []
    for k, v in run.params().items():
        args += ["-p", f"{k}:={v}"]
    node = start_node(ros_domain, args)
    peer = dds_peer(ros_domain)
    from rclpy.qos import qos_profile_sensor_data

    pubs = input_publishers(peer, qos_profile_sensor_data)
    outs = output_recorders(peer)
    assert peer.wait_matched([pubs["wheel_speeds"], pubs["imu"], pubs["steering_angle"], outs["skid_risk"]])
    msgs = list(node_peer.messages(run.samples))
    m0 = time.monotonic()
    t0 = time.time() + 0.2
    for topic, msg, t in msgs:
        wall = t0 + t
        if hasattr(msg, "header"):
            node_peer.set_stamp(msg.header, wall)
        delay = wall - time.time()
        if delay > 0:
            time.sleep(delay)
        pubs[topic].publish(msg)
    m1 = time.monotonic()
    time.sleep(0.3)
    risk = [m.data for m in outs["skid_risk"].msgs]
    assert any(risk), "skid_risk never rose"
    n_cycles = sum(1 for t in outs["skid_state"].times if m0 <= t <= m1)
    assert abs(n_cycles - (m1 - m0) * RATE) < 0.2 * (m1 - m0) * RATE, n_cycles  # one output per 10 ms cycle
    diag_levels = {_level(m) for m in outs["/diagnostics"].msgs}
    assert diag_levels, "no /diagnostics"
    assert node.stop() == 0
    err = node.stderr()
    assert "Traceback" not in err
    assert not re.search(r"\[(ERROR|FATAL)\]", err), err


def test_can_mode_reads_no_topics(start_node, dds_peer, ros_domain):
    """can.interface set: no input subscriptions, and the CAN reader's state is in /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    node = start_node(ros_domain, ["-p", "can.interface:=virtual", "-p", f"can.channel:=skid_test_{ros_domain}",
                                   "-p", "can.profile:=toyota", "-p", "vehicle.wheel_radius:=0.36"])
    peer = dds_peer(ros_domain)
    # the profile's car under the user's overrides, as canlog --profile: its steering ratio and drive,
    # the user's wheel radius
    names = ["steering_ratio", "drive", "vehicle.wheel_radius", "phi"]
    res = peer.call(GetParameters, "/skid_monitor/get_parameters", GetParameters.Request(names=names))
    got = {n: parameter_value_to_python(v) for n, v in zip(names, res.values, strict=True)}
    assert got == {"steering_ratio": 14.3, "drive": "all", "vehicle.wheel_radius": 0.36, "phi": 0.8}, got
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", reliable())
    assert diag.wait_for(lambda ms: any("no frames" in m.status[0].message for m in ms), timeout=15), \
        [m.status[0].message for m in diag.msgs] or node.stderr()
    st = next(m for m in diag.msgs if "no frames" in m.status[0].message).status[0]
    keys = {kv.key for kv in st.values}
    assert "CAN frames_read" in keys and _level(diag.msgs[-1]) >= 1
    for topic in ("/wheel_speeds", "/imu", "/steering_angle", "/road_friction"):
        assert peer.node.get_subscriptions_info_by_topic(topic) == [], topic
    assert peer.node.get_publishers_info_by_topic("/skid_risk")
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()
