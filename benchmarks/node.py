"""Benchmark of the ROS 2 node over loopback DDS: latency, CPU share, and 1 kHz input.

Starts ``python -m skid_monitor.ros.node`` (gate ``none``, no hysteresis: ``FLAG_FOLLOWS_PHI``) on its own
ROS domain (env ``SKID_BENCH_DOMAIN``, else the first of 98…94 without other nodes) with LOCALHOST
discovery, and a peer in this process that publishes a steady left turn (10 m/s,
R = 40 m, no drive slip) with wall-clock stamps. Every
``TOGGLE`` s the peer switches ``road_friction`` between 0.2 (V > V_Xstab: skid risk) and 0.5 (no
risk); the latency is the time from the first publication of the new φ to the arrival of the first
``skid_risk`` message with the new value, so it includes waiting for the next cycle (≤ 1/rate_hz).
CPU: utime + stime of the node process (/proc/<pid>/stat) over the run, as % of one core. Its
baselines, bare rclpy nodes (``_BARE_NODE``: ``rclpy.spin``, a timer at ``rate_hz`` publishing one
Bool): one with the node's own input subscriptions (``ros.node.input_subscriptions``: the same
topics, types and QoS; callbacks that do nothing) on the node's domain, fed by the same peer during
the same 100 Hz drive and measured over the same time; one without subscriptions, alone on domain
99 afterwards (the floor of any rclpy node).
1 kHz: wheel_speeds and imu at 1 kHz; the node's own input counts (from /diagnostics) against
what was sent, and the latency of the first vs. the second half of the run.

The wall-clock figures the DDS tests no longer assert (they check the same behaviour in sim time or
against the parameters): the skid_risk output rate against ``rate_hz``, the wheel_speeds rate that
/diagnostics measures against the rate sent, the time from the steering's last message to the STALE
/diagnostics (``input_timeout`` + at most one cycle, plus delivery), and the wall time of
``skid-monitor demo --rate 4``.
"""

from __future__ import annotations

import itertools
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from benchmarks import BenchRow, machine, print_rows
from skid_monitor.core.params import defaults

AREA = "node"
TOGGLE = 0.1  # s between road_friction changes
RATE_WINDOW = 1.0  # s, diagnostics.rate_window of the node: a window that fits in the shortest drive
PHI_RISK, PHI_SAFE = 0.2, 0.5
V, RADIUS, WHEELBASE, WHEEL_RADIUS = 10.0, 40.0, 2.5, 0.29
# The flag must follow φ at once, so that the latency measures the node and not the monitor's logic.
FLAG_FOLLOWS_PHI = {"monitor.gate": "none", "monitor.hysteresis": 0.0, "monitor.min_on_time": 0.0,
                    "monitor.phi_from_sliding": "false"}


TEST_HELPERS = Path(__file__).resolve().parents[1] / "test"  # node_peer.py: samples → the node's input messages


def _node_peer() -> ModuleType:
    """The test helper ``node_peer`` (test/ is on pytest's path, not on a benchmark's)."""
    if str(TEST_HELPERS) not in sys.path:
        sys.path.append(str(TEST_HELPERS))
    import node_peer

    return node_peer


BENCH_DOMAINS = (98, 97, 96, 95, 94)  # tried in turn until one has no other participants (tests use 10–89)


def _quiet_domain(make_node: Any) -> tuple[int, Any, Any]:
    """(domain, context, node) of the first domain where no other node shows up within 1 s."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    wanted = os.environ.get("SKID_BENCH_DOMAIN")
    domains = (int(wanted),) if wanted else BENCH_DOMAINS
    for i, domain in enumerate(domains):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node(context)
        time.sleep(1.0)
        others = [n for n, _ in node.get_node_names_and_namespaces() if n != node.get_name()]
        if not others or i == len(domains) - 1:
            return domain, context, node
        node.destroy_node()
        context.try_shutdown()
    raise AssertionError("unreachable")


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass
class _Run:
    sent: dict[str, int] = field(default_factory=dict)
    toggles: list[tuple[float, bool]] = field(default_factory=list)  # (monotonic send time, expected risk)
    risk: list[tuple[float, bool]] = field(default_factory=list)  # (monotonic receive time, value)
    diagnostics: list[Any] = field(default_factory=list)
    diagnostics_times: list[float] = field(default_factory=list)  # monotonic receive time of each
    cpu_percent: float = math.nan
    bare_cpu_percent: float = math.nan  # the bare node with the same subscriptions, same time (drive(bare=))
    wall: float = 0.0
    start: float = 0.0  # monotonic, first input
    steering_stopped: float = math.nan  # monotonic time of the last steering message (stop_steering)


class _Bench:
    """The node process and a DDS peer in this process (own context, executor thread)."""

    def __init__(self, rate_hz: float) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self.domain, self.context, self.node = _quiet_domain(
            lambda ctx: rclpy.create_node("skid_bench_peer", context=ctx))
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain), ROS_LOG_DIR=tempfile.mkdtemp(prefix="skid_bench_log_"))
        launcher = os.environ.get("SKID_BENCH_NODE", f"{sys.executable} -m skid_monitor.ros.node").split()
        self.proc = subprocess.Popen(
            [*launcher, "--ros-args", *[a for k, v in FLAG_FOLLOWS_PHI.items() for a in ("-p", f"{k}:={v}")],
             "-p", f"rate_hz:={rate_hz}", "-p", f"diagnostics.rate_window:={RATE_WINDOW}"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        from rclpy.exceptions import InvalidHandle
        from rclpy.executors import ExternalShutdownException
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, _rclpy.RCLError, InvalidHandle):  # the context is shut down
            pass

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.context.try_shutdown()
        self.thread.join(timeout=5)

    def drive(self, seconds: float, wheel_hz: float, imu_hz: float, other_hz: float,
              stop_steering: float = 0.0, bare: Any = None) -> _Run:
        """Publish for ``seconds`` (the steering only until ``stop_steering`` s before the end, if
        set); return what was sent and received. ``bare``: a bare node process (``start_bare_node``)
        subscribed to the same topics: the drive starts once it is matched too, and its CPU share
        over the same time is ``bare_cpu_percent``."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Bool, Float64

        from skid_monitor.core.samples import Acceleration, WheelSpeeds, YawRate

        peer = _node_peer()
        float64, imu, joint_state = peer.float64, peer.imu, peer.joint_state
        out = _Run(sent={"wheel_speeds": 0, "imu": 0, "steering_angle": 0, "road_friction": 0})
        qos = qos_profile_sensor_data
        pubs = {"wheel_speeds": self.node.create_publisher(JointState, "wheel_speeds", qos),
                "imu": self.node.create_publisher(Imu, "imu", qos),
                "steering_angle": self.node.create_publisher(Float64, "steering_angle", qos),
                "road_friction": self.node.create_publisher(Float64, "road_friction", qos)}
        rel = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        clock = time.monotonic
        def on_diagnostics(msg: Any) -> None:
            out.diagnostics_times.append(clock())
            out.diagnostics.append(msg)

        subs = [self.node.create_subscription(Bool, "skid_risk", lambda m: out.risk.append((clock(), m.data)), rel),
                self.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, rel)]
        deadline = clock() + 20
        readers = 1 if bare is None else 2
        while any(p.get_subscription_count() < readers for p in pubs.values()) or subs[0].get_publisher_count() == 0:
            if clock() > deadline or self.proc.poll() is not None or (bare is not None and bare.poll() is not None):
                raise RuntimeError("the node (or the bare node) did not come up")
            time.sleep(0.02)
        time.sleep(0.5)

        r = V / RADIUS
        w = V / WHEEL_RADIUS
        delta = math.atan(WHEELBASE / RADIUS)
        periods = {"wheel_speeds": 1.0 / wheel_hz, "imu": 1.0 / imu_hz, "steering_angle": 1.0 / other_hz,
                   "road_friction": 1.0 / other_hz}
        start = out.start = clock()
        nxt = dict.fromkeys(periods, start)
        t_stop_steering = start + seconds - stop_steering if stop_steering > 0 else math.inf
        cpu0, wall0 = _cpu_seconds(self.proc.pid), clock()
        bare0 = _cpu_seconds(bare.pid) if bare is not None else math.nan
        phi, t_toggle, risky = PHI_SAFE, start + 1.0, False
        rng = random.Random(1)
        while (now := clock()) < start + seconds:
            if now >= t_toggle:
                risky = not risky
                phi = PHI_RISK if risky else PHI_SAFE
                out.toggles.append((now, risky))
                nxt["road_friction"] = now
                t_toggle += TOGGLE * rng.uniform(0.8, 1.2)  # no phase lock with the node's cycle
            for topic, due in nxt.items():
                if now < due or (topic == "steering_angle" and now >= t_stop_steering):
                    continue
                stamp = time.time()
                if topic == "wheel_speeds":
                    pubs[topic].publish(joint_state(WheelSpeeds(stamp, w, w, w, w)))
                elif topic == "imu":
                    pubs[topic].publish(imu(stamp, YawRate(stamp, r), Acceleration(stamp, 0.0, V * r)))
                elif topic == "steering_angle":
                    pubs[topic].publish(float64(delta))
                    out.steering_stopped = clock()
                else:
                    pubs[topic].publish(float64(phi))
                out.sent[topic] += 1
                nxt[topic] = max(due + periods[topic], now - 0.5 * periods[topic])
            time.sleep(max(0.0, min(*nxt.values(), t_toggle) - clock()))
        out.wall = clock() - wall0
        out.cpu_percent = 100.0 * (_cpu_seconds(self.proc.pid) - cpu0) / out.wall
        if bare is not None:
            out.bare_cpu_percent = 100.0 * (_cpu_seconds(bare.pid) - bare0) / out.wall
        n_diag = len(out.diagnostics)
        deadline = clock() + 3.0
        while len(out.diagnostics) <= n_diag and clock() < deadline:  # a report after the last input
            time.sleep(0.05)
        for p in pubs.values():
            self.node.destroy_publisher(p)
        for s in subs:
            self.node.destroy_subscription(s)
        return out


def _latencies(run: _Run) -> tuple[list[float], int]:
    """Seconds from each φ change to the first skid_risk message with the new value, and how many
    changes got no such message before the next change (0.08–0.12 s later)."""
    out, missed = [], 0
    j = 0
    for i, (t_send, want) in enumerate(run.toggles):
        t_next = run.toggles[i + 1][0] if i + 1 < len(run.toggles) else math.inf
        while j < len(run.risk) and run.risk[j][0] < t_send:
            j += 1
        k = j
        while k < len(run.risk) and run.risk[k][0] < t_next and run.risk[k][1] != want:
            k += 1
        if k < len(run.risk) and run.risk[k][0] < t_next:
            out.append(run.risk[k][0] - t_send)
        elif t_next != math.inf:
            missed += 1
    return out, missed


def _max_gap(run: _Run) -> float:
    """Longest time between two skid_risk messages (s): a stall of the node, the peer or the machine."""
    ts = [t for t, _ in run.risk]
    return max((b - a for a, b in itertools.pairwise(ts)), default=math.nan)


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return math.nan
    xs = sorted(xs)
    return xs[min(len(xs) - 1, math.ceil(q * len(xs)) - 1)]


def _output_hz(run: _Run) -> float:
    """skid_risk messages per wall-clock second while the inputs were sent (all valid cycles)."""
    n = sum(1 for t, _ in run.risk if run.start <= t <= run.start + run.wall)
    return n / run.wall if run.wall else math.nan


def _measured_rate(run: _Run, topic: str) -> float:
    """``Actual frequency (Hz)`` of ``topic``'s rate status in the last /diagnostics report received
    while the inputs were sent, with its window (``RATE_WINDOW``, reports once a second) wholly in the
    drive: another one's window takes in the silence before or after it."""
    for msg, t in zip(reversed(run.diagnostics), reversed(run.diagnostics_times), strict=True):
        if not run.start + RATE_WINDOW + 1.0 <= t <= run.start + run.wall:
            continue
        for st in msg.status[1:]:
            if st.name.endswith(f": {topic} input rate"):
                return float({kv.key: kv.value for kv in st.values}.get("Actual frequency (Hz)", "nan"))
    return math.nan


def _stale_after(run: _Run) -> float:
    """Seconds from the last steering message to the first STALE /diagnostics after it."""
    for msg, t in zip(run.diagnostics, run.diagnostics_times, strict=True):
        level = msg.status[0].level
        if t > run.steering_stopped and (level[0] if isinstance(level, bytes) else level) == 3:
            return t - run.steering_stopped
    return math.nan


def demo_wall_seconds(rate: float = 4.0) -> float:
    """Wall time of ``skid-monitor demo --rate RATE`` (the node started by the demo, its own domain)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(TEST_HELPERS.parent))
    env.pop("ROS_LOCALHOST_ONLY", None)
    with tempfile.TemporaryDirectory(prefix="skid_bench_demo_") as out:
        t0 = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "skid_monitor", "demo", "--out", out, "--rate", f"{rate:g}"],
                              env=env, capture_output=True, text=True, timeout=300)
        wall = time.monotonic() - t0
    return wall if done.returncode == 0 else math.nan


def _received(run: _Run, topic: str) -> float:
    """The node's own count of messages read on ``topic`` (last /diagnostics report)."""
    if not run.diagnostics:
        return math.nan
    values = {kv.key: kv.value for kv in run.diagnostics[-1].status[0].values}
    return float(values.get(f"input {topic} received", "nan"))


# The floor of any rclpy node on this machine: a timer at the node's rate publishing one Bool, with
# (argv[2], JSON) plain rclpy subscriptions whose callbacks do nothing, spun by rclpy.spin.
_BARE_NODE = """
import importlib, json, sys, rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool
rclpy.init()
node = Node("skid_bench_bare")
pub = node.create_publisher(Bool, "bare_skid_risk", 10)
node.create_timer(1.0 / float(sys.argv[1]), lambda: pub.publish(Bool(data=False)))
for topic, typ, q in json.loads(sys.argv[2]):
    pkg, _, name = typ.split("/")
    qos = QoSProfile(depth=q["depth"], history=HistoryPolicy(q["history"]),
                     reliability=ReliabilityPolicy(q["reliability"]), durability=DurabilityPolicy(q["durability"]))
    node.create_subscription(getattr(importlib.import_module(pkg + ".msg"), name), topic, lambda msg: None, qos)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def node_subscriptions() -> list[tuple[str, str, dict[str, int]]]:
    """(topic, type, QoS) of the node's input subscriptions in this benchmark (its own table,
    ``ros.node.input_subscriptions``, at the parameters the benchmark leaves at their defaults)."""
    from skid_monitor.core.params import validate
    from skid_monitor.ros.node import input_subscriptions

    assert not any(k.startswith(("qos", "joints.", "imu.", "steering.", "vehicle_speed.", "can."))
                   for k in FLAG_FOLLOWS_PHI)  # else pass them on to validate
    return [(topic, typ, {"depth": qos.depth, "history": int(qos.history), "reliability": int(qos.reliability),
                          "durability": int(qos.durability)})
            for topic, typ, qos in input_subscriptions(validate({}))]


def start_bare_node(rate_hz: float, domain: int, subscriptions: list[tuple[str, str, dict[str, int]]]) -> Any:
    """A bare rclpy node process (``_BARE_NODE``) on ``domain`` with ``subscriptions``."""
    import json

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               ROS_LOG_DIR=tempfile.mkdtemp(prefix="skid_bench_log_"))
    env.pop("ROS_LOCALHOST_ONLY", None)
    return subprocess.Popen([sys.executable, "-c", _BARE_NODE, str(rate_hz), json.dumps(subscriptions)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop_process(proc: Any) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def bare_rclpy_cpu(rate_hz: float, seconds: float) -> float:
    """CPU share (% of one core) of a bare rclpy node with one timer at ``rate_hz``, one publisher and
    no subscriptions, alone on domain 99."""
    proc = start_bare_node(rate_hz, 99, [])
    try:
        time.sleep(2.0)  # start-up and discovery are not the steady state
        cpu0, wall0 = _cpu_seconds(proc.pid), time.monotonic()
        time.sleep(seconds)
        return 100.0 * (_cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - wall0)
    finally:
        stop_process(proc)


def run(quick: bool = False) -> list[BenchRow]:
    rate = 100.0
    seconds = 4.0 if quick else 12.0
    rows: list[BenchRow] = []
    bench = _Bench(rate)
    try:
        bare_subscribed = start_bare_node(rate, bench.domain, node_subscriptions())
        try:
            base = bench.drive(seconds, 100.0, 100.0, 100.0, bare=bare_subscribed)
        finally:
            stop_process(bare_subscribed)
        fast = bench.drive(seconds * 0.5, 1000.0, 1000.0, 100.0)
        stale = bench.drive(2.0, 100.0, 100.0, 100.0, stop_steering=1.0)
    finally:
        bench.close()
    bare = bare_rclpy_cpu(rate, seconds)
    demo = demo_wall_seconds()
    timeout = defaults()["input_timeout"]
    assert isinstance(timeout, (int, float))
    timeout_ms = 1e3 * float(timeout)
    cycle_ms = 1000.0 / rate
    lat, missed = _latencies(base)
    rows += [
        BenchRow(AREA, "road_friction -> skid_risk latency, median", 1e3 * statistics.median(lat), "ms",
                 target=f"<= {cycle_ms + 2:g} ms at p99"),
        BenchRow(AREA, "road_friction -> skid_risk latency, p99", 1e3 * _pct(lat, 0.99), "ms",
                 target=f"<= {cycle_ms + 2:g} ms"),
        BenchRow(AREA, "latency samples (100 Hz inputs)", len(lat), "n"),
        BenchRow(AREA, "phi changes without an answer before the next", missed, "n", target="0"),
        BenchRow(AREA, "longest gap between skid_risk messages", 1e3 * _max_gap(base), "ms",
                 target=f"{cycle_ms:g} ms"),
        BenchRow(AREA, "node CPU, 100 Hz cycle, 4 topics at 100 Hz", base.cpu_percent, "% core",
                 baseline="bare rclpy node, same subscriptions and traffic, same time: 100 Hz timer + 1 Bool",
                 baseline_value=base.bare_cpu_percent, target="ratio <= 1.5"),
        BenchRow(AREA, "node CPU, 100 Hz cycle (the row above), against the floor", base.cpu_percent, "% core",
                 baseline="bare rclpy node, no subscriptions, alone: 100 Hz timer + 1 Bool", baseline_value=bare),
    ]
    lat_fast, missed_fast = _latencies(fast)
    half = len(lat_fast) // 2
    for topic in ("wheel_speeds", "imu"):
        got = _received(fast, topic) - _received(base, topic)  # the node's counts are cumulative
        rows.append(BenchRow(AREA, f"1 kHz: {topic} received by node / sent", got,
                             "msgs", baseline="sent", baseline_value=float(fast.sent[topic]), target="ratio 1"))
    rows += [
        BenchRow(AREA, "1 kHz: latency median, first half", 1e3 * statistics.median(lat_fast[:half] or [math.nan]),
                 "ms"),
        BenchRow(AREA, "1 kHz: latency median, second half", 1e3 * statistics.median(lat_fast[half:] or [math.nan]),
                 "ms", target="not growing"),
        BenchRow(AREA, "1 kHz: latency p99", 1e3 * _pct(lat_fast, 0.99), "ms"),
        BenchRow(AREA, "1 kHz: phi changes without an answer", missed_fast, "n", target="0"),
        BenchRow(AREA, "1 kHz: longest gap between skid_risk messages", 1e3 * _max_gap(fast), "ms"),
        BenchRow(AREA, "node CPU, 1 kHz wheel_speeds + imu", fast.cpu_percent, "% core"),
        BenchRow(AREA, "skid_risk output rate (wall clock, 100 Hz inputs)", _output_hz(base), "Hz",
                 baseline="rate_hz", baseline_value=rate, target="ratio 1"),
        BenchRow(AREA, "wheel_speeds rate measured by /diagnostics", _measured_rate(base, "wheel_speeds"), "Hz",
                 baseline="sent", baseline_value=base.sent["wheel_speeds"] / base.wall, target="ratio 1"),
        BenchRow(AREA, "STALE on /diagnostics after the steering's last message", 1e3 * _stale_after(stale), "ms",
                 baseline="input_timeout", baseline_value=timeout_ms,
                 target=f"<= {timeout_ms + cycle_ms:g} ms + delivery"),
        BenchRow(AREA, "demo --rate 4, wall time (sample drive, node start to stop)", demo, "s"),
    ]
    return rows


if __name__ == "__main__":
    print(machine())
    print_rows(run(quick="--quick" in sys.argv))
