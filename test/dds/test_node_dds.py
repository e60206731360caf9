"""The installed ``node`` over real DDS: simulated drives in, skid risk and diagnostics out.

Lock-step runs use ``use_sim_time`` (``lockstep.SimClock``): the test publishes /clock one cycle at
a time and waits for the node's ``skid_state`` stamped with that tick, so the node's cycles land on
the offline grid k / rate_hz and its outputs can be compared with ``run_offline`` on the same
samples. Every input is stamped — the steering as a JointState (``steering.msg_type``) — and sent
``LEAD`` cycles ahead, so which cycle reads a sample does not depend on when it arrives. The only
difference left is the rounding of t through nanoseconds (k·10⁷ ns · 1e-9 vs k / 100, ≤ 1 ulp),
hence the 1e-6 relative tolerance.

Time-outs and rates are checked in sim time against the parameters (the first blind cycle, the
outputs per second); what they take on the wall clock is measured by ``benchmarks/node.py``.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import lockstep
import node_peer
import numpy as np
import pytest
import yaml
from interface_doc import param_table
from lockstep import LEAD, NS, STAMPED_STEERING, SimClock, StraightDrive, assert_one_state_per_tick, stamp_ns

from skid_monitor.core.monitor import run_offline
from skid_monitor.core.params import validate
from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate
from skid_monitor.io import outputs
from skid_monitor.sim import simulator as sim

pytestmark = pytest.mark.dds

RATE = 100.0
TICK_NS = NS // 100
FLOATS = ("epsilon_z", "v_xstab", "slip_ratio", "front_slip_angle", "sideslip_angle")
REPO = Path(__file__).resolve().parents[2]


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


def input_publishers(peer, qos, steering_type=None):
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64

    return {
        "wheel_speeds": peer.publisher(JointState, "wheel_speeds", qos),
        "imu": peer.publisher(Imu, "imu", qos),
        "steering_angle": peer.publisher(steering_type or Float64, "steering_angle", qos),
        "road_friction": peer.publisher(Float64, "road_friction", qos),
    }


def drive_lockstep(peer, samples, params: dict):
    """Drive the node through ``samples`` in lock-step; return (node outputs, offline results)."""
    from sensor_msgs.msg import JointState

    pubs = input_publishers(peer, reliable(), JointState)
    outs = output_recorders(peer)
    clock = SimClock(peer, [outs["skid_state"]])
    endpoints = [pubs["wheel_speeds"], pubs["imu"], pubs["steering_angle"], clock.pub, *outs.values()]
    assert peer.wait_matched(endpoints), "the node's topics were not discovered"

    kinds = (WheelSpeeds, YawRate, Acceleration, Steering)
    used = [s for s in samples if isinstance(s, kinds)]
    stamped = [(topic, msg, node_peer.ros_seconds(t))
               for topic, msg, t in node_peer.messages(used, steering_joint="steering")]
    batches: dict[int, list] = {}
    for topic, msg, t in stamped:
        batches.setdefault(math.ceil(t * RATE - 1e-9), []).append((topic, msg))
    k0 = min(batches)
    # what the node gets: every stamp through (sec, nanosec)
    offline_samples = sorted((_read_back(s) for s in used), key=lambda s: s.t)
    offline = list(run_offline(offline_samples, params))
    grid = [round(r.t * RATE) for r in offline]
    assert grid == list(range(k0, k0 + len(grid))), "offline grid is not contiguous"

    def publish_batch(k: int) -> None:
        for topic, msg in batches.get(k, ()):
            pubs[topic].publish(msg)

    for k in range(k0, k0 + LEAD):
        publish_batch(k)
    lockstep.wait_acked([pubs["wheel_speeds"], pubs["imu"], pubs["steering_angle"]])  # the node's readers have them
    for k in grid:
        publish_batch(k + LEAD)
        clock.tick(k * TICK_NS)
    assert_one_state_per_tick(outs["skid_state"], clock.ticks)
    outs["skid_risk"].wait_count(sum(1 for r in offline if outputs.is_valid(r)), timeout=10)
    for name in FLOATS:
        expected = sum(1 for r in offline if outputs.float_output(r, name) is not None)
        outs[name].wait_count(expected, timeout=10)
    return outs, offline


def _read_back(s):
    """``s`` with its time as the node reads it back from a header stamp."""
    from dataclasses import replace

    return replace(s, t=node_peer.ros_seconds(s.t))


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
    values = {**run.params(), "qos.inputs": "reliable", **STAMPED_STEERING, **extra}
    checked = validate(values)
    return write_params(tmp_path / "sim.yaml", {**values, "use_sim_time": True}), checked


@pytest.mark.parametrize("scenario, risk", [("power_oversteer", True), ("steady_bend", False)])
def test_lockstep_matches_offline(scenario, risk, start_node, dds_peer, ros_domain, tmp_path):
    sc = sim.standard_power_oversteer() if scenario == "power_oversteer" else sim.standard_steady_bend()
    run = sim.simulate(sc, seed=3)
    path, params = sim_params(run, tmp_path)
    node = start_node(ros_domain, ["--params-file", str(path)])
    peer = dds_peer(ros_domain)
    outs, offline = drive_lockstep(peer, run.samples, params)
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


K0 = 100_000  # first tick of the sim-time tests: t = 1000 s
INPUT_TIMEOUT = 0.255  # s: off the 10 ms grid, so no tick lands on "last sample + input_timeout" itself


def sim_node(start_node, ros_domain: int, tmp_path: Path, **values):
    """The node with use_sim_time, reliable inputs, a stamped steering and ``values``."""
    path = write_params(tmp_path / "node.yaml", {"use_sim_time": True, "qos.inputs": "reliable",
                                                  **STAMPED_STEERING, **values})
    return start_node(ros_domain, ["--params-file", str(path)])


def documented_keys(after: str, stop: str) -> list[str]:
    """The key names docs/INTERFACE.md lists in the sentence starting ``after``, in its order: every
    `code` name up to ``stop`` outside parentheses (those hold examples of values)."""
    text = (REPO / "docs" / "INTERFACE.md").read_text()
    i = text.index(after) + len(after)
    part = text[i:text.index(stop, i)]
    part = re.sub(r"\([^()]*\)", "", " ".join(part.split()))
    return re.findall(r"`([^`]+)`", part)


STATE_KEYS_DOC = ("`skid_state` key values, in this order, named as the CSV columns:", "These are the")
DIAG_KEYS_DOC = ("- Key values, in this order:", "`cycles failed`")


def test_documented_key_lists_are_read():
    """The two lists the node is held to below, as read from INTERFACE.md (a reworded doc must fail here,
    not silently empty them)."""
    state = documented_keys(*STATE_KEYS_DOC)
    assert state[:2] == ["valid", "status"] and state[-5:] == ["phi", "stale", "reason", "phi_std", "phi_source"]
    assert len(state) == 18, state
    diag = documented_keys(*DIAG_KEYS_DOC)
    assert diag[0] == "status" and "stale inputs" in diag and diag[-1] == "front_tyre_slip", diag


def test_stale_at_the_first_cycle_past_input_timeout_names_the_input_and_recovers(start_node, dds_peer,
                                                                                   ros_domain, tmp_path):
    """Sim time: the steering stops; the first blind cycle is the first one more than input_timeout after
    its last sample, on every output and /diagnostics (at once, naming the input); the first cycle with a
    steering sample again is valid. The key values are INTERFACE.md's, in its order."""
    node = sim_node(start_node, ros_domain, tmp_path, input_timeout=INPUT_TIMEOUT)
    peer = dds_peer(ros_domain)
    outs = output_recorders(peer)
    drive = StraightDrive(peer)
    clock = SimClock(peer, [outs["skid_state"]])
    assert peer.wait_matched([*drive.pubs.values(), clock.pub, outs["skid_state"], outs["/diagnostics"],
                              outs["skid_risk"], outs["epsilon_z"]]), node.stderr()
    for k in range(K0, K0 + LEAD):
        drive.send(k * TICK_NS)
    drive.delivered()
    lockstep.run(clock, drive, [k * TICK_NS for k in range(K0, K0 + 50)])
    drive.paused.add("steering_angle")
    lockstep.run(clock, drive, [k * TICK_NS for k in range(K0 + 50, K0 + 100)])
    last_steer = drive.last["steering_angle"]
    drive.paused.clear()
    lockstep.run(clock, drive, [k * TICK_NS for k in range(K0 + 100, K0 + 130)])
    back = (K0 + 100 + LEAD) * TICK_NS  # the first steering sample sent again

    ticks = clock.ticks
    state = outs["skid_state"]
    assert_one_state_per_tick(state, ticks)
    kv = [_values(m) for m in state.msgs]
    blind = [t for t, v in zip(ticks, kv, strict=True) if v["valid"] != "1"]
    first_blind = last_steer + (round(INPUT_TIMEOUT * NS) // TICK_NS + 1) * TICK_NS
    assert blind == list(range(first_blind, back, TICK_NS)), (
        f"blind {[(t - last_steer) / NS for t in blind[:1]]} s after the last steering, "
        f"{len(blind)} cycles; expected {(first_blind - last_steer) / NS} s, {(back - first_blind) // TICK_NS}")
    for v, m in zip(kv, state.msgs, strict=True):
        if v["valid"] == "1":
            assert _level(m) in (0, 1) and v["stale"] == "", v
        else:
            assert (_level(m), v["status"], v["stale"]) == (3, "stale", "steering_angle"), v
    # skid_risk on the valid cycles only (never a false "no risk" while blind); epsilon_z NaN while blind
    n_valid = len(ticks) - len(blind)
    assert outs["skid_risk"].wait_count(n_valid) and outs["epsilon_z"].wait_for(
        lambda ms: sum(math.isnan(m.data) for m in ms) >= len(blind))
    assert len(outs["skid_risk"]) == n_valid and not any(m.data for m in outs["skid_risk"].msgs)
    assert sum(math.isnan(m.data) for m in outs["epsilon_z"].msgs) == len(blind)

    # /diagnostics at once on the change, stamped with that cycle, naming the input
    diag = outs["/diagnostics"]

    def at(t_ns: int, level: int):
        return next((m for m in diag.msgs if stamp_ns(m) == t_ns and _level(m) == level), None)

    assert diag.wait_for(lambda ms: at(first_blind, 3) is not None, timeout=5), [
        (stamp_ns(m), _level(m)) for m in diag.msgs]
    st = at(first_blind, 3).status[0]
    assert "steering_angle" in st.message and _values(at(first_blind, 3))["stale inputs"] == "steering_angle"
    assert st.name == "/skid_monitor: skid risk" and st.hardware_id == "skid_monitor"
    assert diag.wait_for(lambda ms: any(stamp_ns(m) == back and _level(m) in (0, 1) for m in ms), timeout=5)

    # the key values: INTERFACE.md's names in its order (skid_state: exactly; /diagnostics: then the counts)
    want_state = documented_keys(*STATE_KEYS_DOC)
    assert all([x.key for x in m.status[0].values] == want_state for m in state.msgs), [
        x.key for x in state.msgs[-1].status[0].values]
    want_diag = documented_keys(*DIAG_KEYS_DOC)
    keys = [x.key for x in at(first_blind, 3).status[0].values]
    assert keys[:len(want_diag)] == want_diag, keys
    rest = keys[len(want_diag):]
    assert rest and all(k.startswith(("input ", "samples ")) for k in rest), rest
    assert rest == sorted(rest, key=lambda k: not k.startswith("input ")), rest  # the input counts first
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


# The default (`auto`) takes the SingleThreadedExecutor on sim time: rclpy's EventsExecutor dispatches a
# sim-time timer twice when two /clock messages arrive back to back and the second makes it due, and
# then skips the next cycle (skid_monitor/ros/executor.py); this test, with /clock every 5 ms, saw it
# in 5 of 12 runs with `events` on a loaded 2-core machine, so `events` is not among its cases.
@pytest.mark.parametrize("executor", ["auto", "single", "multi"])
def test_one_output_per_cycle_at_rate_hz_in_sim_time(executor, start_node, dds_peer, ros_domain, tmp_path):
    """/clock every 5 ms for one second of sim time: the node cycles at exactly the multiples of
    1 / rate_hz (its timer runs on the node clock), each cycle publishing every output once (blind: no
    inputs, so NaN Float64s and no skid_risk)."""
    from geometry_msgs.msg import TwistStamped

    rate_hz = 40.0
    path = write_params(tmp_path / "node.yaml", {"use_sim_time": True, "rate_hz": rate_hz})
    node = start_node(ros_domain, ["--params-file", str(path)], env={"SKID_MONITOR_EXECUTOR": executor})
    peer = dds_peer(ros_domain)
    outs = output_recorders(peer)
    twist = peer.subscribe(TwistStamped, "velocity_estimate", reliable())
    clock = SimClock(peer, [outs["skid_state"]])
    assert peer.wait_matched([clock.pub, twist, *outs.values()]), node.stderr()
    period = round(NS / rate_hz)
    step = 5_000_000
    t0 = K0 * TICK_NS
    floats = [outs[name] for name in FLOATS]
    warm = clock.warm_up(t0, period, [twist, *floats])  # blind cycles before t0: every writer matched
    due = [t for t in range(t0, t0 + NS, step) if t % period == 0]
    for t in range(t0, t0 + NS, step):
        if t in due:
            clock.tick(t)
        else:
            clock.publish(t)
    states = [m for m in outs["skid_state"].msgs if stamp_ns(m) >= t0]
    assert [stamp_ns(m) for m in states] == due, f"{len(states)} skid_state for {len(due)} cycles"
    assert len(due) == round(rate_hz)  # outputs per second of sim time
    assert twist.wait_for(lambda msgs: bool(msgs) and stamp_ns(msgs[-1]) >= due[-1])
    assert [stamp_ns(m) for m in twist.msgs if stamp_ns(m) >= t0] == due
    for name, rec in zip(FLOATS, floats, strict=True):
        # unstamped: one per cycle from t0, after the warm-up's (at most one per warm-up tick)
        assert rec.wait_count(len(due) + 1), name
        assert len(due) + 1 <= len(rec) <= len(due) + warm, (name, len(rec), len(due), warm)
        assert all(math.isnan(m.data) for m in rec.msgs), name
    assert len(outs["skid_risk"]) == 0  # blind throughout
    assert {_values(m)["status"] for m in outs["skid_state"].msgs} == {"no_data"}
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


def _straight_start(peer, node, outs, extra=(), **drive_args):
    """A StraightDrive and a SimClock on ``peer``, matched, the first LEAD ticks' inputs delivered."""
    drive = StraightDrive(peer, **drive_args)
    clock = SimClock(peer, [outs["skid_state"]])
    assert peer.wait_matched([*drive.pubs.values(), clock.pub, outs["skid_state"], outs["/diagnostics"],
                              *extra]), node.stderr()
    for k in range(K0, K0 + LEAD):
        drive.send(k * TICK_NS)
    drive.delivered()
    return drive, clock


FRICTION_TIMEOUT = 0.305  # s, off the 10 ms grid


def test_road_friction_overrides_phi_until_friction_timeout_and_is_refused_outside_0_2(start_node, dds_peer,
                                                                                        ros_domain, tmp_path):
    """Sim time: a road_friction φ replaces the parameter phi from the cycle that reads it (it has no
    stamp: that cycle's time) for friction_timeout, then phi is back; φ ≤ 0 or > 2 is refused and
    counted (rejected_implausible), never used; 2 itself is accepted. skid_state says where each
    cycle's φ came from: ``told`` with σ 0 while the topic's, else ``prior`` with σ =
    estimator.friction_prior_std·phi (INTERFACE.md's default, 0.5)."""
    from std_msgs.msg import Float64

    node = sim_node(start_node, ros_domain, tmp_path, friction_timeout=FRICTION_TIMEOUT, phi=0.8,
                    **{"friction.learn": False})  # after the topic, the parameter (learned: test_friction_learned)
    peer = dds_peer(ros_domain)
    outs = output_recorders(peer)
    friction = peer.publisher(Float64, "road_friction", reliable(100))
    drive, clock = _straight_start(peer, node, outs, [friction])
    k = K0

    def tick_until(pred, n_max: int = 100) -> int:
        """Ticks until the cycle's skid_state satisfies ``pred``; returns that tick (ns)."""
        nonlocal k
        for _ in range(n_max):
            lockstep.run(clock, drive, [k * TICK_NS])
            k += 1
            if pred(_values(outs["skid_state"].msgs[-1])):
                return clock.ticks[-1]
        raise AssertionError(f"not within {n_max} cycles: {_values(outs['skid_state'].msgs[-1])}")

    tick_until(lambda v: v["valid"] == "1", 20)
    prior = (repr(0.8), repr(float(param_table()["estimator.friction_prior_std"].default) * 0.8), "prior")
    n = len(outs["skid_state"])
    friction.publish(node_peer.float64(0.35))
    t_read = tick_until(lambda v: v["phi"] == "0.35", 50)
    n_told = len(outs["skid_state"]) - 1
    t_back = tick_until(lambda v: v["phi"] != "0.35", 100)
    assert _values(outs["skid_state"].msgs[-1])["phi"] == "0.8"
    phis = [(v["phi"], v["phi_std"], v["phi_source"]) for v in map(_values, outs["skid_state"].msgs[n:])]
    told = ("0.35", "0.0", "told")
    assert phis == [prior] * (n_told - n) + [told] * (len(phis) - 1 - n_told + n) + [prior], phis
    expected = t_read + (round(FRICTION_TIMEOUT * NS) // TICK_NS + 1) * TICK_NS
    assert t_back == expected, f"phi back {(t_back - t_read) / NS} s after the φ was read, not {FRICTION_TIMEOUT}+"

    for bad in (0.0, -0.1, 2.5):
        friction.publish(node_peer.float64(bad))
    friction.publish(node_peer.float64(2.0))  # after them on the same writer: read once they are
    n = len(outs["skid_state"])
    tick_until(lambda v: v["phi"] == "2.0", 50)
    assert {_values(m)["phi"] for m in outs["skid_state"].msgs[n:]} <= {"0.8", "2.0"}
    key = "samples road_friction rejected_implausible"
    diag = outs["/diagnostics"]
    assert diag.wait_for(lambda ms: _values(ms[-1]).get(key) == "3", timeout=5), _values(diag.msgs[-1])
    assert _values(diag.msgs[-1])["samples road_friction used"] == "2"  # 0.35 and 2.0
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


def test_changing_drive_at_run_time_restarts_the_filter(start_node, dds_peer, ros_domain, tmp_path):
    """Sim time, ``ros2 param set`` through the SetParameters service between two ticks. The front
    wheels roll at 10 m/s, the rear (driven) ones at 12 m/s: V comes from the undriven axle. A change of
    phi keeps the filter (V stays 10 m/s); a change of drive to front restarts it, so the next cycle's V
    is the new undriven axle's 12 m/s (a filter kept would refuse those wheels as a 2 m/s outlier)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    node = sim_node(start_node, ros_domain, tmp_path)
    peer = dds_peer(ros_domain)
    outs = output_recorders(peer)
    drive, clock = _straight_start(peer, node, outs, rear_speed=12.0)
    k = K0

    def ticks(n: int) -> list[dict[str, str]]:
        nonlocal k
        n0 = len(outs["skid_state"])
        lockstep.run(clock, drive, [j * TICK_NS for j in range(k, k + n)])
        k += n
        return [_values(m) for m in outs["skid_state"].msgs[n0:]]

    def set_param(name: str, value) -> None:
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        res = peer.call(SetParameters, "/skid_monitor/set_parameters", req).results[0]
        assert res.successful, res.reason

    before = ticks(30)
    assert before[-1]["valid"] == "1" and abs(float(before[-1]["v_x"]) - 10.0) < 0.05, before[-1]
    set_param("phi", 0.7)
    kept = ticks(10)
    assert kept[0]["phi"] == "0.7" and all(abs(float(v["v_x"]) - 10.0) < 0.05 for v in kept), kept[0]
    set_param("drive", "front")
    after = ticks(10)
    assert abs(float(after[0]["v_x"]) - 12.0) < 0.05, [v["v_x"] for v in after]
    assert all(v["status"] == "outside_model" for v in after), [v["status"] for v in after]
    assert "parameters set: drive=front" in node.stderr()
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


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
    t0 = time.time() + 0.2
    for topic, msg, t in msgs:
        wall = t0 + t
        if hasattr(msg, "header"):
            node_peer.set_stamp(msg.header, wall)
        delay = wall - time.time()
        if delay > 0:
            time.sleep(delay)
        pubs[topic].publish(msg)
    # the output rate on the wall clock: benchmarks/node.py and benchmarks/soak.py (in sim time: above)
    assert outs["skid_risk"].wait_for(lambda ms: any(m.data for m in ms), timeout=5), "skid_risk never rose"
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
