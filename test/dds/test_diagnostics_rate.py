"""/diagnostics of the installed node over real DDS on sim time: once per ``diagnostics.period`` on a
steady drive, at once on a level change but never faster than 10 Hz under a flapping status; the
status names without the namespace with ``diagnostics.use_fqn: false``. Live driver inputs: a
TwistWithCovarianceStamped speed whose covariance is counted when it is no variance, and an Autoware
type where autoware_vehicle_msgs is not installed (as here): one line naming what to install.

The test owns the clock: for each tick k (20 ms, rate_hz 50) it publishes the inputs stamped t_k, then
/clock = t_k, then waits for that cycle's ``skid_state``, so what the node sees is the same on any
machine. The wheels stand still (status ``not_moving``, OK). Flapping: the inputs come for three
ticks and pause for three, with ``input_timeout`` 0.03 s: the level goes OK → STALE → OK every 120 ms
(about 17 level changes a second).
"""

from __future__ import annotations

import time

import node_peer
import numpy as np
import pytest

from skid_monitor.core.samples import Acceleration, WheelSpeeds, YawRate

pytestmark = pytest.mark.dds

NS = 1_000_000_000
TICK_NS = 20_000_000  # 50 Hz
STEADY_END, FLAP_END = 4.0, 7.0  # s of sim time
OK, STALE = 0, 3


def _reliable(depth: int = 1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _level(st) -> int:
    return st.level[0] if isinstance(st.level, bytes) else int(st.level)


def _autoware_installed() -> bool:
    """Whether the node's environment has autoware_vehicle_msgs (an optional package: not imported)."""
    import importlib.util

    return importlib.util.find_spec("autoware_vehicle_msgs") is not None


def _stamp(m) -> float:
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def test_diagnostics_one_hz_steady_and_at_most_ten_hz_flapping(start_node, dds_peer, ros_domain):
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64

    node = start_node(ros_domain, ["-p", "use_sim_time:=true", "-p", "rate_hz:=50.0", "-p", "input_timeout:=0.03",
                                   "-p", "qos.inputs:=reliable", "-p", "diagnostics.use_fqn:=false"])
    peer = dds_peer(ros_domain)
    q = _reliable(200)
    wheels, imu = peer.publisher(JointState, "/wheel_speeds", q), peer.publisher(Imu, "/imu", q)
    steer = peer.publisher(Float64, "/steering_angle", q)
    clock = peer.publisher(Clock, "/clock", _reliable(10))
    state = peer.subscribe(DiagnosticArray, "/skid_state", _reliable())
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", _reliable())
    assert peer.wait_matched([wheels, imu, steer, clock, state, diag], timeout=20), node.stderr()
    # before any /clock the node clock stands: still a report once per period (steady time), STALE
    assert diag.wait_for(lambda ms: any(m.status[0].message == "waiting for /clock (use_sim_time)"
                                        and _level(m.status[0]) == STALE for m in ms), timeout=5)

    k_end = round(FLAP_END * NS / TICK_NS)
    for n, k in enumerate(range(1, k_end + 1)):
        t_ns = k * TICK_NS
        t = t_ns / NS
        flapping = t > STEADY_END
        if not flapping or (k // 3) % 2 == 0:
            wheels.publish(node_peer.joint_state(WheelSpeeds(t, 0.0, 0.0, 0.0, 0.0)))
            imu.publish(node_peer.imu(t, YawRate(t, 0.0), Acceleration(t, 0.0, 0.0)))
            steer.publish(node_peer.float64(0.0))
        time.sleep(0.004)
        stamp = Clock(clock=Time(sec=t_ns // NS, nanosec=t_ns % NS))
        clock.publish(stamp)
        while n == 0 and not state.wait_count(1, timeout=0.3):
            clock.publish(stamp)
        assert state.wait_count(n + 1, timeout=10), f"no skid_state for tick {k}"
    assert diag.wait_for(lambda ms: any(_stamp(m) >= FLAP_END - 0.1 for m in ms), timeout=5)
    assert node.stop() == 0 and "Traceback" not in node.stderr()

    reports = [m for m in diag.msgs if _stamp(m) > 0.0]  # (a report before the first /clock is stamped 0)
    names = {st.name for m in reports for st in m.status}
    assert {"skid_monitor: skid risk", "skid_monitor: wheel_speeds input rate"} <= names, names
    stamps = np.array([_stamp(m) for m in reports])
    levels = [_level(m.status[0]) for m in reports]
    # steady (after the start's STALE → OK): exactly one report per second of node time
    steady = stamps[(stamps > 0.5) & (stamps <= STEADY_END)]
    assert len(steady) >= 3 and np.allclose(np.diff(steady), 1.0, atol=1e-6), stamps
    assert all(lv == OK for lv, s in zip(levels, stamps, strict=True) if 0.5 < s <= STEADY_END)
    # flapping: the level changes reported (both levels, several a second), never two within 0.1 s
    flap = stamps[stamps > STEADY_END]
    flap_levels = {lv for lv, s in zip(levels, stamps, strict=True) if s > STEADY_END}
    assert {OK, STALE} <= flap_levels, flap_levels
    assert np.diff(stamps).min() >= 0.1 - 1e-6, np.diff(stamps).min()
    per_second = [int(((flap > a) & (flap <= a + 1.0)).sum()) for a in np.arange(STEADY_END, FLAP_END - 1.0, 0.1)]
    assert min(per_second) >= 5 and max(per_second) <= 10, per_second


def test_twist_with_covariance_live_and_an_autoware_type_that_is_not_installed(start_node, dds_peer, ros_domain):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistWithCovarianceStamped

    if _autoware_installed():
        pytest.skip("autoware_vehicle_msgs is installed here: the not-installed path cannot be shown")
    node = start_node(ros_domain, ["-r", "__ns:=/car7", "-p", "qos.inputs:=reliable", "-p",
                                   "vehicle_speed.msg_type:=geometry_msgs/msg/TwistWithCovarianceStamped", "-p",
                                   "steering.msg_type:=autoware_vehicle_msgs/msg/SteeringReport"])
    peer = dds_peer(ros_domain)
    speed = peer.publisher(TwistWithCovarianceStamped, "/car7/vehicle_speed", _reliable(100))
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", _reliable())
    assert peer.wait_matched([speed, diag], timeout=20), node.stderr()
    time.sleep(0.3)
    for i in range(20):
        msg = TwistWithCovarianceStamped()
        node_peer.set_stamp(msg.header, time.time())
        msg.twist.twist.linear.x = 5.0
        msg.twist.covariance[0] = -1.0 if i < 5 else 0.04  # 5 that are no variance, then σ = 0.2 m/s
        speed.publish(msg)
        time.sleep(0.01)

    def counted(ms) -> bool:
        kv = {k.key: k.value for m in ms for st in m.status if st.name == "/car7/skid_monitor: skid risk"
              for k in st.values}
        return kv.get("input vehicle_speed invalid_covariance") == "5" and kv.get(
            "samples vehicle_speed received") == "15"

    assert diag.wait_for(counted, timeout=10), [[(k.key, k.value) for k in m.status[0].values] for m in diag.msgs[-1:]]
    main = next(st for m in reversed(diag.msgs) for st in m.status if st.name == "/car7/skid_monitor: skid risk")
    assert _level(main) == 2 and "autoware_vehicle_msgs/msg/SteeringReport is not installed" in main.message
    assert node.stop() == 0
    err = node.stderr()
    lines = [ln for ln in err.splitlines() if "SteeringReport" in ln]
    assert len(lines) == 1 and "install ros-" in lines[0] and "autoware-vehicle-msgs" in lines[0], err
    assert "/car7/steering_angle is not read" in lines[0] and "Traceback" not in err


def test_live_replay_of_driver_bags(dds_peer, ros_domain, tmp_path):
    """``replay --live`` publishes a TwistWithCovarianceStamped speed as it is; a bag of Autoware
    reports, where autoware_vehicle_msgs is not installed, stops with one line naming the package."""
    import os
    import subprocess
    import sys

    from geometry_msgs.msg import TwistWithCovarianceStamped

    from skid_monitor.bag.inputbag import write_input_bag
    from skid_monitor.core.samples import Steering, VehicleSpeed

    samples = sorted([*(Steering(100.0 + 0.02 * i, 0.01) for i in range(10)),
                      *(VehicleSpeed(100.0 + 0.02 * i + 0.001, 5.0, 0.04) for i in range(10))], key=lambda s: s.t)
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)

    def live(bag) -> subprocess.CompletedProcess:
        code = "import sys; from skid_monitor.cli import main; sys.exit(main())"
        return subprocess.run([sys.executable, "-c", code, "replay", "--live", str(bag), "--wait", "10"], env=env,
                              capture_output=True, text=True, timeout=60)

    peer = dds_peer(ros_domain)
    got = peer.subscribe(TwistWithCovarianceStamped, "/vehicle_speed", _reliable())
    twc = write_input_bag(tmp_path / "twc", samples,
                          types={"vehicle_speed": "geometry_msgs/msg/TwistWithCovarianceStamped"})
    out = live(twc)
    assert "Traceback" not in out.stderr, out.stderr
    assert got.wait_count(10, timeout=10), (out.stdout, out.stderr)
    assert [(m.twist.twist.linear.x, m.twist.covariance[0]) for m in got.msgs] == [(5.0, 0.04)] * 10
    if not _autoware_installed():
        aw = write_input_bag(tmp_path / "aw", samples,
                             types={"steering_angle": "autoware_vehicle_msgs/msg/SteeringReport"})
        out = live(aw)
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
        (line,) = [ln for ln in out.stderr.splitlines() if ln.strip()]
        assert "autoware_vehicle_msgs/msg/SteeringReport" in line and "autoware-vehicle-msgs" in line, line


def test_node_stamps_a_steering_report_by_its_stamp_field(ros_domain):
    """SteeringReport has ``stamp`` instead of a header: the node (in this process, on its own
    domain) takes it at that stamp as a road-wheel angle. Where autoware_vehicle_msgs is not
    installed the message is a stand-in with its two fields: the conversion is duck-typed."""
    from types import SimpleNamespace

    import rclpy
    from rclpy.parameter import Parameter

    from skid_monitor.ros.node import SkidMonitorNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        node = SkidMonitorNode(context=context, parameter_overrides=[
            Parameter("steering.msg_type", value="autoware_vehicle_msgs/msg/SteeringReport"),
            Parameter("steering_ratio", value=15.0)])
        queued = []
        node._enqueue = lambda s, topic="can": queued.append(s)
        handle = node._input_handler("steering_angle", True)
        handle(SimpleNamespace(stamp=SimpleNamespace(sec=12, nanosec=250_000_000), steering_tire_angle=0.05))
        assert [(s.t, s.angle, s.road_wheel) for s in queued] == [(12.25, 0.05, True)]
        node.destroy_node()
    finally:
        context.try_shutdown()
