"""The node's outputs over real DDS: stamped with the cycle's time, blind when the inputs are stale
(on every output), the ``~/reset`` service, and ``qos_overrides`` from a parameter file.

One node, ``use_sim_time`` (``lockstep``): the test publishes the stamped inputs of tick k + LEAD
(the steering a JointState), then /clock = t_k, and waits for that cycle's ``skid_state``; so the n-th
cycle's outputs belong to the n-th tick. The drive is straight at 10 m/s (valid, no risk:
``not_rotating``), then the inputs stop while /clock goes on (stale), then they come back, then
``~/reset``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from lockstep import LEAD, STAMPED_STEERING, SimClock, StraightDrive, assert_one_state_per_tick

pytestmark = pytest.mark.dds

NS = 1_000_000_000
K0 = 100_000  # first tick: t = 1000 s
TIMEOUT = 0.255  # s, input_timeout: off the 10 ms grid, so no tick lands on "last sample + timeout"
TICK_NS = NS // 100


def _reliable(depth: int = 1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _kv(msg) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def test_stamped_state_and_velocity_are_the_cdr_rosbags_writes():
    """io.outputs packs skid_state (DiagnosticArray) and velocity_estimate (TwistStamped) as rosbags
    serializes them (so the node's and the output bag's bytes are standard CDR)."""
    from rosbags.typesys import Stores, get_typestore

    from skid_monitor.io import outputs

    ts = get_typestore(Stores.ROS2_KILTED)
    T = ts.types
    for t_ns, frame, values in [(1_767_225_600_123_456_789, "base_link", [("v_x", "1.5"), ("ünï", "x")]),
                                (5, "", []), (7, "odom_x", [("a", "")])]:
        stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // NS, nanosec=t_ns % NS)
        header = T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)
        st = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=2, name="/car1/skid_monitor: skid state", message="stale input: imu", hardware_id="hw",
            values=[T["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in values])
        arr = T["diagnostic_msgs/msg/DiagnosticArray"](header=header, status=[st, st])
        ref = bytes(ts.serialize_cdr(arr, "diagnostic_msgs/msg/DiagnosticArray"))
        item = (2, st.name, st.message, "hw", values)
        assert outputs.diagnostic_array_cdr(t_ns, [item, item], frame) == ref
        V3 = T["geometry_msgs/msg/Vector3"]
        tw = T["geometry_msgs/msg/TwistStamped"](header=header, twist=T["geometry_msgs/msg/Twist"](
            linear=V3(x=10.5, y=-0.25, z=0.0), angular=V3(x=0.0, y=0.0, z=math.inf)))
        ref = bytes(ts.serialize_cdr(tw, "geometry_msgs/msg/TwistStamped"))
        assert outputs.twist_stamped_cdr(t_ns, frame, (10.5, -0.25, 0.0), (0.0, 0.0, math.inf)) == ref


def test_output_bag_writes_blind_cycles_as_the_node_publishes_them(tmp_path):
    """A stale cycle in the output bag: no skid_risk, NaN Float64s, skid_state valid 0 (STALE) and a
    NaN velocity, all at the cycle's time; a valid one: the flag, the values, valid 1."""
    from rosbags.highlevel import AnyReader

    from skid_monitor.bag.writer import OutputBag
    from skid_monitor.core.result import CycleResult, Level, Status

    ok = CycleResult(t=1000.0, v_x=12.0, omega_z=0.3, slip_ratio=0.05, front_slip_angle=0.01,
                     rear_slip_angle=0.02, sideslip_angle=-0.03, phi=0.8, epsilon_z=0.5, v_xstab=11.0,
                     raw_risk=True, skid_risk=True, extras={"v_y": -0.4})
    stale = CycleResult(t=1000.01, v_x=12.0, omega_z=0.3, slip_ratio=0.05, front_slip_angle=0.01,
                        rear_slip_angle=0.02, sideslip_angle=-0.03, phi=0.8, epsilon_z=0.5, v_xstab=11.0,
                        raw_risk=False, skid_risk=False, status=Status.STALE, level=Level.STALE,
                        message="stale input: imu", stale=("yaw_rate",), extras={"v_y": -0.4})
    with OutputBag(tmp_path / "ob", "car1", hardware_id="hw1") as ob:
        ob.write(ok)
        ob.write(stale)
    got: dict[str, list] = {}
    with AnyReader([tmp_path / "ob"]) as reader:
        for c, t, raw in reader.messages():
            got.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    t_ok, t_stale = 1000 * NS, round(1000.01 * 1e9)
    assert [(t, m.data) for t, m in got["/car1/skid_risk"]] == [(t_ok, True)]
    (t0, e0), (t1, e1) = got["/car1/epsilon_z"]
    assert (t0, e0.data, t1) == (t_ok, 0.5, t_stale) and math.isnan(e1.data)
    states = [m for _, m in got["/car1/skid_state"]]
    assert [_stamp_ns(m) for m in states] == [t_ok, t_stale]
    assert [(m.status[0].level, _kv(m)["valid"], _kv(m)["status"]) for m in states] == [(0, "1", "ok"),
                                                                                        (3, "0", "stale")]
    assert states[0].status[0].name == "/car1/skid_monitor: skid state" and states[0].status[0].hardware_id == "hw1"
    assert _kv(states[0])["v_xstab"] == "11.0" and _kv(states[1])["stale"] == "yaw_rate"
    tw = [m for _, m in got["/car1/velocity_estimate"]]
    assert (tw[0].twist.linear.x, tw[0].twist.linear.y, tw[0].twist.angular.z, tw[0].header.frame_id) == (
        12.0, -0.4, 0.3, "base_link")
    assert math.isnan(tw[1].twist.linear.x) and [_stamp_ns(m) for m in tw] == [t_ok, t_stale]
    assert got["/diagnostics"][0][1].status[0].name == "/car1/skid_monitor: skid risk"


def _params(path: Path) -> Path:
    doc = {"/**": {"ros__parameters": {
        "use_sim_time": True, "input_timeout": TIMEOUT, **STAMPED_STEERING,
        "qos_overrides": {"/wheel_speeds": {"subscription": {"reliability": "reliable"}},
                          "/sideslip_angle": {"publisher": {"reliability": "best_effort"}}},
    }}}
    path.write_text(yaml.safe_dump(doc))
    return path


def test_outputs_are_stamped_blind_when_stale_and_reset_restarts_the_filter(start_node, dds_peer, ros_domain,
                                                                         tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Bool, Float64
    from std_srvs.srv import Trigger

    node = start_node(ros_domain, ["--params-file", str(_params(tmp_path / "p.yaml"))])
    peer = dds_peer(ros_domain)
    drive = StraightDrive(peer)
    state = peer.subscribe(DiagnosticArray, "skid_state", _reliable())
    clock = SimClock(peer, [state])
    twist = peer.subscribe(TwistStamped, "velocity_estimate", _reliable())
    risk = peer.subscribe(Bool, "skid_risk", _reliable())
    eps = peer.subscribe(Float64, "epsilon_z", _reliable())
    beta = peer.subscribe(Float64, "sideslip_angle", QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert peer.wait_matched([*drive.pubs.values(), clock.pub, state, twist, risk, eps, beta]), node.stderr()

    # qos_overrides from the parameter file: the subscription and the publisher named changed, no other
    def reliability(infos) -> ReliabilityPolicy:
        assert len(infos) == 1, infos
        return infos[0].qos_profile.reliability

    g = peer.node
    assert reliability(g.get_subscriptions_info_by_topic("/wheel_speeds")) == ReliabilityPolicy.RELIABLE
    assert reliability(g.get_subscriptions_info_by_topic("/imu")) == ReliabilityPolicy.BEST_EFFORT  # SensorDataQoS
    assert reliability(g.get_publishers_info_by_topic("/sideslip_angle")) == ReliabilityPolicy.BEST_EFFORT
    assert reliability(g.get_publishers_info_by_topic("/epsilon_z")) == ReliabilityPolicy.RELIABLE
    k0 = K0
    for k in range(k0, k0 + LEAD):
        drive.send(k * TICK_NS)
    drive.delivered()  # the reliable one (wheel_speeds) acknowledged: the node's side has matched too

    def run(n: int, inputs: bool) -> None:
        nonlocal k0
        for k in range(k0, k0 + n):
            drive.paused = set() if inputs else set(drive.CHANNELS)
            drive.send((k + LEAD) * TICK_NS)
            clock.tick(k * TICK_NS)
        k0 += n

    run(40, True)  # valid
    n_valid = len(clock.ticks)
    stop_ns = drive.last["wheel_speeds"]
    run(40, False)  # inputs stop, the clock goes on: stale after input_timeout
    n_stale = len(clock.ticks)
    run(15, True)  # inputs back (from LEAD ticks on)
    res = peer.call(Trigger, "/skid_monitor/reset", Trigger.Request())
    assert res.success and "filter restarted" in res.message, res
    n_reset = len(clock.ticks)
    run(15, True)
    ticks = clock.ticks

    states = list(state.msgs)
    kv = [_kv(m) for m in states]
    valid = [v["valid"] == "1" for v in kv]
    n_blind = sum(not v for v in valid)
    assert risk.wait_count(sum(valid), timeout=5) and twist.wait_count(len(ticks), timeout=5)
    assert eps.wait_for(lambda ms: sum(math.isnan(m.data) for m in ms) >= n_blind, timeout=5)
    # every cycle's stamped outputs carry the cycle's time (the /clock that ran it)
    assert_one_state_per_tick(state, ticks)
    assert [_stamp_ns(m) for m in twist.msgs] == ticks
    assert all(m.status[0].name == "/skid_monitor: skid state" and m.status[0].hardware_id == "skid_monitor"
               for m in states)
    # valid and no risk: skid_risk false is published, the state says valid, not_rotating
    assert valid[n_valid - 1] and kv[n_valid - 1]["status"] == "not_rotating"
    assert states[n_valid - 1].status[0].level == b"\x00"
    assert abs(float(kv[n_valid - 1]["v_x"]) - 10.0) < 0.2 and abs(twist.msgs[n_valid - 1].twist.linear.x - 10.0) < 0.2
    # stale: blind from the first cycle past input_timeout on, on every output
    first_blind = next(i for i in range(n_valid, n_stale) if not valid[i])
    # the first cycle more than input_timeout after the last sample, exactly
    assert ticks[first_blind] == stop_ns + (round(TIMEOUT * NS) // TICK_NS + 1) * TICK_NS, (
        (ticks[first_blind] - stop_ns) / NS)
    assert not any(valid[first_blind:n_stale + LEAD]) and valid[n_stale + LEAD]
    assert all(kv[i]["status"] == "stale" and states[i].status[0].level == b"\x03" for i in range(first_blind, n_stale))
    assert all(math.isnan(twist.msgs[i].twist.linear.x) for i in range(first_blind, n_stale))
    # skid_risk exactly on the valid cycles (never a "false" while blind); epsilon_z NaN on each blind one
    assert len(risk.msgs) == sum(valid) and not any(m.data for m in risk.msgs)
    assert sum(math.isnan(m.data) for m in eps.msgs) == n_blind
    assert beta.msgs and any(math.isnan(m.data) for m in beta.msgs)
    assert valid[n_reset - 1]
    # ~/reset: it drops the samples already taken for the next LEAD cycles (no_data until the inputs
    # come), then the cycles say filter_reset (valid, WARN), and the filter converges again
    after = [v["status"] for v in kv[n_reset:n_reset + LEAD + 3]]
    assert after == ["no_data"] * LEAD + ["filter_reset"] * 3, after
    assert abs(float(kv[-1]["v_x"]) - 10.0) < 0.5
    assert node.stop() == 0
    err = node.stderr()
    assert "Traceback" not in err and "~/reset: filter restarted" in err
    assert "qos_overrides for no topic" not in err
