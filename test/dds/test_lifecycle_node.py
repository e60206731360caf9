"""The installed managed node (``lifecycle_node``) over real DDS, driven through the standard
lifecycle services (``/skid_monitor/change_state``, ``/skid_monitor/get_state``).

Real time: the test feeds a straight drive at 10 m/s (wheel speeds and IMU stamped now, steering)
at 100 Hz. "No outputs" is judged after a settled interval: 1.5 s of inputs (150 cycles' worth at
the default 100 Hz, and more than one /diagnostics period), then a ``get_state`` round trip
through the node's executor; any output received then, or stamped after the transition, counts.
Whether a cycle ran at all (publishers silent or not) is asked from ``~/reset``, which answers
with the time of the last cycle.
"""

from __future__ import annotations

import re
import signal
import time

import node_peer
import pytest

from skid_monitor.core.samples import Acceleration, WheelSpeeds, YawRate

pytestmark = pytest.mark.dds

NS = 1_000_000_000
SETTLE = 1.5  # s of inputs fed while the node must stay silent
LATE = 0.2  # s after a transition's answer: what was published before it has arrived by then
STOP_WITHIN = 2.0  # s, SIGINT/SIGTERM to exit
OUTPUTS = ("skid_state", "velocity_estimate", "skid_risk", "epsilon_z", "v_xstab", "slip_ratio",
           "front_slip_angle", "sideslip_angle", "/diagnostics")
V, R = 10.0, 0.29  # m/s; the default vehicle.wheel_radius, m


def _reliable(depth: int = 1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


class Lifecycle:
    """Clients of the node's lifecycle services; a change is checked against ``get_state`` when its
    answer is late (DDS may drop the first answer of a just-matched client; a resent transition
    would be refused), so a transition is never requested twice."""

    def __init__(self, peer, node: str = "/skid_monitor") -> None:
        from lifecycle_msgs.srv import ChangeState, GetState

        self.peer, self.node = peer, node
        self.ChangeState, self.GetState = ChangeState, GetState
        self.change_client = peer.node.create_client(ChangeState, f"{node}/change_state")
        assert self.change_client.wait_for_service(timeout_sec=20), "no change_state service"

    def state(self) -> str:
        return self.peer.call(self.GetState, f"{self.node}/get_state", self.GetState.Request()).current_state.label

    def change(self, transition: int, goal: str, timeout: float = 10.0) -> bool:
        """Request ``transition``; True when it succeeded (the node is then in ``goal``)."""
        req = self.ChangeState.Request()
        req.transition.id = transition
        future = self.change_client.call_async(req)
        start = time.monotonic()
        check = start + 2.0
        while not future.done():
            now = time.monotonic()
            if now > start + timeout:
                raise TimeoutError(f"change_state {transition} not answered")
            if now > check:
                if self.state() == goal:
                    return True  # done; its answer was lost
                check = time.monotonic() + 2.0
            time.sleep(0.005)
        return bool(future.result().success)


def _recorders(peer):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from std_msgs.msg import Bool, Float64

    types = {"skid_state": DiagnosticArray, "velocity_estimate": TwistStamped, "skid_risk": Bool,
             "/diagnostics": DiagnosticArray}
    return {name: peer.subscribe(types.get(name, Float64), name, _reliable()) for name in OUTPUTS}


def _inputs(peer):
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64

    return {"wheel_speeds": peer.publisher(JointState, "wheel_speeds", _reliable(10)),
            "imu": peer.publisher(Imu, "imu", _reliable(10)),
            "steering_angle": peer.publisher(Float64, "steering_angle", _reliable(10))}


def _feed(pubs, seconds: float, rate: float = 100.0) -> None:
    """A straight drive at V for ``seconds``, stamped with the wall clock (the node's clock)."""
    w = V / R
    end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < end:
        t = time.time()
        pubs["wheel_speeds"].publish(node_peer.joint_state(WheelSpeeds(t, w, w, w, w)))
        pubs["imu"].publish(node_peer.imu(t, YawRate(t, 0.0), Acceleration(t, 0.0, 0.0)))
        if k % 10 == 0:
            pubs["steering_angle"].publish(node_peer.float64(0.0))
        k += 1
        time.sleep(1.0 / rate)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec / NS


def _counts(outs) -> dict[str, int]:
    return {name: len(rec) for name, rec in outs.items()}


def _received_after(outs, t: float) -> dict[str, int]:
    """Per output, how many messages arrived after ``t`` (time.monotonic)."""
    return {name: n for name, rec in outs.items() if (n := sum(1 for x in list(rec.times) if x > t))}


def _stamped_after(outs, t: float) -> int:
    """Messages of the stamped outputs whose stamp is after ``t`` (wall clock, s)."""
    return sum(1 for name in ("skid_state", "velocity_estimate")
               for msg in list(outs[name].msgs) if _stamp(msg) > t)


def _silent_after(lc, outs, pubs, t_mono: float, t_wall: float, state: str) -> None:
    """The settled interval: inputs for SETTLE s, a round trip to the node; then nothing may have
    arrived after ``t_mono`` + LATE nor be stamped after ``t_wall``."""
    _feed(pubs, SETTLE)
    assert lc.state() == state
    assert _received_after(outs, t_mono + LATE) == {}, f"outputs while {state}"
    assert _stamped_after(outs, t_wall) == 0, f"outputs stamped while {state}"


def _last_cycle(peer) -> float | None:
    """The time of the node's last cycle (wall clock, s), as ``~/reset`` answers it; None before any."""
    from std_srvs.srv import Trigger

    answer = peer.call(Trigger, "/skid_monitor/reset", Trigger.Request())
    assert answer.success, answer.message
    m = re.search(r"at t = ([0-9.]+) s", answer.message)
    return None if m is None else float(m.group(1))


def _wait_outputs(outs, pubs, since: dict[str, int]) -> None:
    """Outputs come again: skid_state, velocity_estimate, /diagnostics, and skid_risk (only while
    valid: the inputs fed are read)."""
    want = ("skid_state", "velocity_estimate", "skid_risk", "/diagnostics")
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        _feed(pubs, 0.2)
        if all(len(outs[n]) > since[n] for n in want):
            return
    raise AssertionError(f"no outputs while active: {_counts(outs)} (before: {since})")


def test_outputs_only_while_active(start_node, dds_peer, ros_domain):
    from lifecycle_msgs.msg import Transition
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    node = start_node(ros_domain, executable="lifecycle_node")
    peer = dds_peer(ros_domain)
    outs, pubs = _recorders(peer), _inputs(peer)
    lc = Lifecycle(peer)
    assert lc.state() == "unconfigured"

    # configure: subscriptions and (silent) publishers exist
    assert lc.change(Transition.TRANSITION_CONFIGURE, "inactive")
    assert peer.wait_matched([*pubs.values(), *outs.values()]), "the configured node's topics were not matched"
    _feed(pubs, SETTLE)
    assert lc.state() == "inactive"
    assert _counts(outs) == dict.fromkeys(OUTPUTS, 0), "outputs before activate"
    assert _last_cycle(peer) is None, "cycles before activate"

    # activate: outputs, every one stamped after the request
    t_act = time.time()
    assert lc.change(Transition.TRANSITION_ACTIVATE, "active")
    _wait_outputs(outs, pubs, dict.fromkeys(OUTPUTS, 0))
    assert min(_stamp(m) for m in outs["skid_state"].msgs) >= t_act

    # deactivate: silent; a rate change while inactive starts no cycle
    assert lc.change(Transition.TRANSITION_DEACTIVATE, "inactive")
    t_mono, t_wall = time.monotonic(), time.time()
    req = SetParameters.Request(parameters=[Parameter(name="rate_hz", value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=50.0))])
    assert peer.call(SetParameters, "/skid_monitor/set_parameters", req).results[0].successful
    _silent_after(lc, outs, pubs, t_mono, t_wall, "inactive")
    last = _last_cycle(peer)
    assert last is not None and last <= t_wall, "cycles while inactive"

    # cleanup releases the publishers; configure and activate again: outputs again
    assert lc.change(Transition.TRANSITION_CLEANUP, "unconfigured")
    deadline = time.monotonic() + 10
    while outs["skid_state"].get_publisher_count() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert outs["skid_state"].get_publisher_count() == 0, "skid_state still published after cleanup"
    assert lc.change(Transition.TRANSITION_CONFIGURE, "inactive")
    assert "configured: 50 Hz" in node.stderr(), "configure did not read the parameters set before"
    assert lc.change(Transition.TRANSITION_ACTIVATE, "active")
    _wait_outputs(outs, pubs, _counts(outs))

    # shutdown from active: finalized, silent; SIGTERM ends the process (exit 0)
    assert lc.change(Transition.TRANSITION_ACTIVE_SHUTDOWN, "finalized")
    _silent_after(lc, outs, pubs, time.monotonic(), time.time(), "finalized")
    t0 = time.monotonic()
    assert node.stop(signal.SIGTERM) == 0
    assert time.monotonic() - t0 < STOP_WITHIN
    err = node.stderr()
    assert "Traceback" not in err and "ERROR" not in err, err


def test_configure_refuses_bad_parameter(start_node, dds_peer, ros_domain):
    """A refused value: configure fails (one ERROR line naming it), the node stays unconfigured and
    publishes nothing; shutdown from there, SIGINT ends it (exit 0)."""
    from lifecycle_msgs.msg import Transition

    node = start_node(ros_domain, ["-p", "rate_hz:=0.5"], executable="lifecycle_node")
    peer = dds_peer(ros_domain)
    lc = Lifecycle(peer)
    assert lc.state() == "unconfigured"
    assert not lc.change(Transition.TRANSITION_CONFIGURE, "inactive")
    assert lc.state() == "unconfigured"
    errors = [line for line in node.stderr().splitlines() if "ERROR" in line]
    assert len(errors) == 1 and "configure failed: rate_hz" in errors[0], node.stderr()
    assert "Traceback" not in node.stderr()
    assert peer.node.get_publishers_info_by_topic("/skid_state") == []
    assert lc.change(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN, "finalized")
    t0 = time.monotonic()
    assert node.stop(signal.SIGINT) == 0
    assert time.monotonic() - t0 < STOP_WITHIN


def test_signal_while_active_exits_cleanly(start_node, dds_peer, ros_domain):
    """SIGINT while cycling: the timers, inputs and publishers are released, exit 0 within 2 s."""
    from lifecycle_msgs.msg import Transition

    node = start_node(ros_domain, executable="lifecycle_node")
    peer = dds_peer(ros_domain)
    outs, pubs = _recorders(peer), _inputs(peer)
    lc = Lifecycle(peer)
    assert lc.change(Transition.TRANSITION_CONFIGURE, "inactive")
    assert lc.change(Transition.TRANSITION_ACTIVATE, "active")
    _wait_outputs(outs, pubs, dict.fromkeys(OUTPUTS, 0))
    t0 = time.monotonic()
    assert node.stop(signal.SIGINT) == 0
    assert time.monotonic() - t0 < STOP_WITHIN
    assert "Traceback" not in node.stderr() and "ERROR" not in node.stderr(), node.stderr()
