"""Faults through the installed node over real DDS (loopback, its own ROS domains).

One node per test. A feeder thread publishes the simulator's steady bend (μ 0.5, 15 m/s) at 100 Hz
with wall-clock stamps (or /clock time with ``use_sim_time``) and can corrupt or pause channels.
The checks read what a user of the node reads: /diagnostics (level, status, key values) and
skid_risk.
"""

from __future__ import annotations

import math
import threading
import time

import pytest

from skid_monitor.sim import simulator as sim

pytestmark = pytest.mark.dds



def reliable(depth: int = 200):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def bend():
    run = sim.simulate(sim.standard_steady_bend())
    return [s for s in run.samples if s.t >= 1.0], run.params()


class Feeder(threading.Thread):
    """Publishes 10 ms ticks of the drive (looping over its steady part) with stamps from ``clock()``."""

    def __init__(self, pubs, samples, clock_pub=None, t0: float = 1000.0) -> None:
        super().__init__(daemon=True)
        from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

        self.pubs, self.clock_pub = pubs, clock_pub
        self.ticks: list[list] = []
        first = samples[0].t
        for s in samples:
            k = round((s.t - first) * 100)
            while len(self.ticks) <= k:
                self.ticks.append([])
            self.ticks[k].append(s)
        self.kinds = (WheelSpeeds, YawRate, Acceleration, Steering)
        self.stop_event = threading.Event()
        self.corrupt: dict[str, str] = {}  # topic -> 'nan' | 'inf' | 'mismatch' | 'pause'
        self.friction: float | None = None
        self.sim_t = t0
        self.jump_to: float | None = None
        self.published = 0

    def now(self) -> float:
        return self.sim_t if self.clock_pub is not None else time.time()

    def run(self) -> None:
        import node_peer
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        WheelSpeeds, YawRate, Acceleration, Steering = self.kinds
        k = 0
        start = time.monotonic()
        while not self.stop_event.is_set():
            if self.clock_pub is not None:
                if self.jump_to is not None:
                    self.sim_t, self.jump_to = self.jump_to, None
                sec, nsec = divmod(round(self.sim_t * 1e9), 1_000_000_000)
                self.clock_pub.publish(Clock(clock=Time(sec=int(sec), nanosec=int(nsec))))
            t = self.now()
            tick = self.ticks[k % len(self.ticks)]
            yaw = next((s for s in tick if isinstance(s, YawRate)), None)
            acc = next((s for s in tick if isinstance(s, Acceleration)), None)
            for s in tick:
                if isinstance(s, WheelSpeeds):
                    mode = self.corrupt.get("wheel_speeds")
                    if mode == "pause":
                        continue
                    msg = node_peer.joint_state(s)
                    node_peer.set_stamp(msg.header, t)
                    if mode == "nan":
                        msg.velocity = [math.nan] * 4
                    elif mode == "mismatch":
                        msg.velocity = list(msg.velocity)[:3]
                    self.pubs["wheel_speeds"].publish(msg)
                elif isinstance(s, Steering) and self.corrupt.get("steering_angle") != "pause":
                    self.pubs["steering_angle"].publish(node_peer.float64(s.angle))
            if (yaw or acc) and self.corrupt.get("imu") != "pause":
                msg = node_peer.imu(t, yaw, acc)
                if self.corrupt.get("imu") == "inf":
                    msg.angular_velocity.z = math.inf
                self.pubs["imu"].publish(msg)
            if self.friction is not None and k % 5 == 0:
                self.pubs["road_friction"].publish(node_peer.float64(self.friction))
            self.published += 1
            k += 1
            if self.clock_pub is not None:
                self.sim_t += 0.01
            delay = start + k * 0.01 - time.monotonic()
            if delay > 0:
                time.sleep(delay)


def setup_peer(peer, sim_time: bool):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Bool, Float64

    pubs = {"wheel_speeds": peer.publisher(JointState, "wheel_speeds", qos_profile_sensor_data),
            "imu": peer.publisher(Imu, "imu", qos_profile_sensor_data),
            "steering_angle": peer.publisher(Float64, "steering_angle", qos_profile_sensor_data),
            "road_friction": peer.publisher(Float64, "road_friction", qos_profile_sensor_data)}
    clock = peer.publisher(Clock, "/clock", reliable(10)) if sim_time else None
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", reliable())
    risk = peer.subscribe(Bool, "skid_risk", reliable(1000))
    ends = [*pubs.values(), diag, risk] + ([clock] if clock else [])
    assert peer.wait_matched(ends, timeout=20), "the node's topics were not discovered"
    return pubs, clock, diag, risk


def status_of(msg) -> tuple[int, str, dict[str, str]]:
    st = msg.status[0]
    level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
    return level, st.message, {kv.key: kv.value for kv in st.values}


def wait_diag(diag, pred, timeout: float, after: int = 0) -> tuple[int, str, dict[str, str]]:
    found: list = []

    def check(msgs) -> bool:
        for m in msgs[after:]:
            s = status_of(m)
            if pred(*s):
                found.append(s)
                return True
        return False
    assert diag.wait_for(check, timeout=timeout), [status_of(m)[:2] for m in diag.msgs[after:]][-5:]
    return found[0]


def node_args(params: dict, extra: tuple[str, ...] = ()) -> list[str]:
    args = []
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return args + list(extra)


def test_garbage_inputs_friction_topic_and_parameter_changes(start_node, dds_peer, ros_domain):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    samples, params = bend()
    params = {**params, "friction.learn": False}  # φ the parameter's, or the topic's while fresh
    node = start_node(ros_domain, node_args(params))
    peer = dds_peer(ros_domain)
    pubs, _clock, diag, risk = setup_peer(peer, sim_time=False)
    feeder = Feeder(pubs, samples)
    feeder.start()
    try:
        wait_diag(diag, lambda lvl, msg, kv: lvl == 0 and kv.get("status") == "ok", 15)
        # garbage: NaN wheel speeds and an infinite yaw rate for 0.6 s, then short JointStates
        n = len(diag)
        feeder.corrupt.update({"wheel_speeds": "nan", "imu": "inf"})
        both = {"wheel_speeds", "yaw_rate"}
        wait_diag(diag, lambda lvl, msg, kv: lvl == 3 and both <= set(kv["stale inputs"].split(",")), 3, after=n)
        n_risk = len(risk)
        wait_diag(diag, lambda lvl, msg, kv: int(kv.get("samples wheel_speeds rejected_nonfinite", "0")) > 0
                  and int(kv.get("samples yaw_rate rejected_nonfinite", "0")) > 0, 5, after=n)
        assert not any(m.data for m in risk.msgs[n_risk:])
        feeder.corrupt["wheel_speeds"] = "mismatch"
        feeder.corrupt.pop("imu")
        n = len(diag)
        wait_diag(diag, lambda lvl, msg, kv: int(kv.get("input wheel_speeds length_mismatch", "0")) > 0, 5, after=n)
        feeder.corrupt.clear()
        n = len(diag)
        _lvl, _msg, kv = wait_diag(diag, lambda lvl, msg, kv: lvl == 0 and kv.get("status") == "ok", 5, after=n)
        assert int(kv.get("samples wheel_speeds rejected_nonfinite", "0")) > 0, kv
        assert int(kv.get("samples yaw_rate rejected_nonfinite", "0")) > 0, kv
        assert int(kv.get("input wheel_speeds length_mismatch", "0")) > 0, kv
        assert node.alive()
        # bytes that are no message of the topic's type (a foreign publisher): dropped and counted
        for name in ("wheel_speeds", "imu", "steering_angle"):
            for _ in range(3):
                pubs[name].publish(b"\x00\x01\x00\x00\x01")
        n = len(diag)
        _lvl, _msg, kv = wait_diag(diag, lambda lvl, msg, kv: all(
            int(kv.get(f"input {t} undecodable", "0")) == 3 for t in ("wheel_speeds", "imu", "steering_angle")),
            5, after=n)
        assert node.alive() and kv.get("status") == "ok", kv
        # road_friction topic: overrides phi while fresh, falls back after friction_timeout
        n = len(diag)
        feeder.friction = 0.3
        wait_diag(diag, lambda lvl, msg, kv: kv.get("phi") == "0.3", 3, after=n)
        feeder.friction = None
        n = len(diag)
        # back to the parameter after friction_timeout (when exactly, in sim time: test_node_dds)
        wait_diag(diag, lambda lvl, msg, kv: kv.get("phi") == f"{params['phi']:.6g}", 4, after=n)
        # parameter change mid-drive through the parameter service
        def set_phi(x: float):
            req = SetParameters.Request(parameters=[Parameter(
                name="phi", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x))])
            return peer.call(SetParameters, "/skid_monitor/set_parameters", req).results[0]
        assert set_phi(0.6).successful
        n = len(diag)
        wait_diag(diag, lambda lvl, msg, kv: kv.get("phi") == "0.6", 3, after=n)
        bad = set_phi(-1.0)
        assert not bad.successful and "phi" in bad.reason
        n = len(diag)
        lvl, _msg, kv = wait_diag(diag, lambda lvl, msg, kv: True, 3, after=n)
        assert kv.get("phi") == "0.6" and lvl == 0
    finally:
        feeder.stop_event.set()
        feeder.join(5)
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


def test_clock_jump_back_resets_the_filter(start_node, dds_peer, ros_domain):
    """use_sim_time with a looping /clock (a bag played with --loop): 4 s ahead, then back by 4 s."""
    samples, params = bend()
    node = start_node(ros_domain, node_args(params, ("-p", "use_sim_time:=true")))
    peer = dds_peer(ros_domain)
    pubs, clock, diag, _risk = setup_peer(peer, sim_time=True)
    feeder = Feeder(pubs, samples, clock_pub=clock, t0=1000.0)
    feeder.start()
    try:
        wait_diag(diag, lambda lvl, msg, kv: lvl == 0 and kv.get("status") == "ok", 15)
        while feeder.sim_t < 1004.0:
            time.sleep(0.05)
        n = len(diag)
        feeder.jump_to = 1000.0
        lvl, msg, kv = wait_diag(diag, lambda lvl, msg, kv: kv.get("status") == "filter_reset", 5, after=n)
        assert lvl == 1 and "reset" in msg, (lvl, msg)
        assert kv.get("stale inputs") == "", kv
        n = len(diag)
        wait_diag(diag, lambda lvl, msg, kv: lvl == 0 and kv.get("status") == "ok", 5, after=n)
        statuses = [status_of(m)[2].get("status") for m in diag.msgs[n:]]
        assert "stale" not in statuses
    finally:
        feeder.stop_event.set()
        feeder.join(5)
    assert node.stop() == 0
    assert "time jumped back" in node.stderr() + node.stdout()


def test_a_failing_cycle_is_reported_as_error_even_between_good_ones(ros_domain):
    """A bug in Monitor.cycle (injected: it raises on every third cycle) must not take the node
    down. Each failed cycle publishes skid_risk false, and the next /diagnostics is ERROR with the
    count, although the cycle just before it succeeded. The node here is the real one, in this
    process on its own domain, with its cycle callback called directly."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from skid_monitor.core.result import Level
    from skid_monitor.ros.node import SkidMonitorNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        node = SkidMonitorNode(context=context)
        sent: list[DiagnosticArray] = []
        node._diag_pub.publish = sent.append  # what would go out on /diagnostics
        real_cycle, calls = node.monitor.cycle, []

        def every_third_fails(t):
            calls.append(t)
            if len(calls) % 3 == 0:
                raise ZeroDivisionError("float division by zero")
            return real_cycle(t)

        node.monitor.cycle = every_third_fails
        for _ in range(7):  # cycles 3 and 6 fail, 7 succeeds
            node._on_cycle()
            # the system clock must advance between cycles; the first failure comes more than 0.1 s
            # after the first report (/diagnostics is never faster than 10 Hz)
            time.sleep(0.11 if len(calls) == 1 else 0.002)
        assert len(calls) == 7
        first_error = [m for m in sent if m.status[0].level == bytes([Level.ERROR])]
        assert len(first_error) == 1  # said at once on the first failure, not on every one
        node._publish_diagnostics()  # the periodic report, after the good cycle 7
        st = sent[-1].status[0]
        assert st.level == bytes([Level.ERROR]), st
        assert st.message == ("1 cycle(s) failed since the last report; last: monitor cycle failed: "
                              "ZeroDivisionError('float division by zero')"), st.message
        assert ("cycles failed", "2") in [(kv.key, kv.value) for kv in st.values]
        node._on_cycle()  # a good cycle, then the next report is no longer ERROR
        node._publish_diagnostics()
        assert sent[-1].status[0].level != bytes([Level.ERROR])
        node.destroy_node()
    finally:
        context.try_shutdown()
