"""/diagnostics of the installed node over real DDS, by the ROS diagnostics conventions: one status
name per instance (the fully qualified node name), ``hardware_id`` from a parameter, ERROR (and an
ERROR log line) for the node's own faults, a frequency status per input.

Three namespaced nodes at once: ``/bus`` with a CAN channel that cannot be opened, ``/frames`` reading
can_msgs/msg/Frame where (as here) no can_msgs package is installed, ``/topics`` with expected input
rates, fed wheel speeds and IMU at 50 Hz (wall clock) and no steering.
"""

from __future__ import annotations

import re
import threading
import time

import node_peer
import pytest

from skid_monitor.core.samples import Acceleration, WheelSpeeds, YawRate

pytestmark = pytest.mark.dds

ERROR, STALE = 2, 3
# The feeder sends at most 50 Hz (it waits 20 ms between messages): a tolerance this wide takes the
# wheel speeds as "met" down to 20 Hz on a loaded machine, and the imu (200 Hz expected) as too low
# above 80 Hz. The rate a machine measures is a benchmark figure (benchmarks/node.py), not a check.
TOLERANCE = 0.6


def _reliable(depth: int = 1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _level(st) -> int:
    return st.level[0] if isinstance(st.level, bytes) else int(st.level)


def test_diagnostics_names_own_faults_and_input_rates(start_node, dds_peer, ros_domain):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu, JointState

    bus = start_node(ros_domain, ["-r", "__ns:=/bus", "-p", "can.interface:=socketcan", "-p",
                                  "can.channel:=nocan0", "-p", "can.profile:=toyota", "-p",
                                  "diagnostics.hardware_id:=bus_ecu"])
    frames = start_node(ros_domain, ["-r", "__ns:=/frames", "-p", "can.from_topic:=true", "-p",
                                     "can.profile:=toyota"])
    topics = start_node(ros_domain, ["-r", "__ns:=/topics", "-p", "diagnostics.rate.wheel_speeds:=50.0",
                                     "-p", "diagnostics.rate.imu:=200.0", "-p",
                                     "diagnostics.rate.steering_angle:=10.0", "-p", "diagnostics.rate_window:=2.0",
                                     "-p", f"diagnostics.rate_tolerance:={TOLERANCE}"])
    peer = dds_peer(ros_domain)
    wheels = peer.publisher(JointState, "/topics/wheel_speeds", qos_profile_sensor_data)
    imu = peer.publisher(Imu, "/topics/imu", qos_profile_sensor_data)
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", _reliable())
    assert peer.wait_matched([wheels, imu, diag], timeout=20)
    stop = threading.Event()

    def feed() -> None:
        while not stop.is_set():
            t = time.time()
            wheels.publish(node_peer.joint_state(WheelSpeeds(t, 30.0, 30.0, 30.0, 30.0)))
            imu.publish(node_peer.imu(t, YawRate(t, 0.0), Acceleration(t, 0.0, 0.0)))
            stop.wait(0.02)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    last: dict[str, object] = {}

    t_feed = time.monotonic()
    rate_at = [0.0]  # receive time of the last wheel_speeds rate status

    def seen(msgs) -> bool:
        for m, t in zip(msgs, diag.times, strict=False):
            for st in m.status:
                last[st.name] = st
                if st.name == "/topics/skid_monitor: wheel_speeds input rate":
                    rate_at[0] = t
        # a window (2 s, taken at the 1 s reports) that lies wholly within the feeding
        rate = last.get("/topics/skid_monitor: wheel_speeds input rate") if rate_at[0] > t_feed + 3.3 else None
        mains = [last.get(f"/{ns}/skid_monitor: skid risk") for ns in ("bus", "frames", "topics")]
        return (all(st is not None for st in mains) and _level(mains[0]) == ERROR and rate is not None
                and float({kv.key: kv.value for kv in rate.values}["Duration of window (s)"]) >= 1.9)

    try:
        assert diag.wait_for(seen, timeout=20), {k: (_level(st), st.message) for k, st in last.items()}
    finally:
        stop.set()
        feeder.join()

    # the node's own faults: ERROR, not STALE, and said at ERROR in the log
    st = last["/bus/skid_monitor: skid risk"]
    assert _level(st) == ERROR and "cannot open CAN socketcan:nocan0" in st.message, st
    assert st.hardware_id == "bus_ecu"
    assert "/bus/skid_monitor: can input rate" in last
    st = last["/frames/skid_monitor: skid risk"]
    assert _level(st) == ERROR and "can_msgs/msg/Frame is not installed" in st.message, st
    assert st.hardware_id == "skid_monitor"
    assert re.search(r"\[ERROR\] .*cannot open CAN socketcan:nocan0", bus.stderr()), bus.stderr()
    assert re.search(r"\[ERROR\] .*can_msgs/msg/Frame is not installed", frames.stderr()), frames.stderr()
    # steering never came: the monitor is blind (STALE), which is not the node's fault
    assert _level(last["/topics/skid_monitor: skid risk"]) == STALE

    # a frequency status per input, as diagnostic_updater's FrequencyStatus
    def rate(topic: str):
        s = last[f"/topics/skid_monitor: {topic} input rate"]
        return _level(s), s.message, {kv.key: kv.value for kv in s.values}

    level, message, kv = rate("wheel_speeds")
    assert (level, message) == (0, "Desired frequency met"), kv
    assert kv["Target frequency (Hz)"] == "50", kv
    events, window = int(kv["Events in window"]), float(kv["Duration of window (s)"])
    assert abs(float(kv["Actual frequency (Hz)"]) - events / window) <= 0.01 * events / window, kv
    assert 50 * (1 - TOLERANCE) <= events / window <= 50 * (1 + TOLERANCE), kv
    level, message, kv = rate("imu")
    assert (level, message) == (1, "Frequency too low."), kv
    assert float(kv["Minimum acceptable frequency (Hz)"]) == pytest.approx(200 * (1 - TOLERANCE)), kv
    assert rate("steering_angle")[:2] == (ERROR, "No events recorded.")
    assert rate("road_friction")[:2] == (0, "no messages (no expected rate set)")
    for node in (bus, frames, topics):
        assert node.stop() == 0
        assert "Traceback" not in node.stderr()
