"""Play a bag's input topics over DDS at bag timing with /clock, for a node with ``use_sim_time``.

The same job as ``ros2 bag play --clock`` on a ROS 2 machine, restricted to the monitor's inputs:
each input is published under its INTERFACE.md name (``/wheel_speeds``, ... or ``/<ns>/...``),
whatever its topic in the bag; /clock (rosgraph_msgs/Clock) ticks on the grid ``k / clock_hz`` of
bag time, each tick sent before the messages recorded after it, paced at ``rate`` × real time.
ROS 2 messages are sent as recorded (serialized bytes); ROS 1 messages are converted field by field.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skid_monitor.bag.reader import BagInput
from skid_monitor.core.params import defaults
from skid_monitor.errors import UserError
from skid_monitor.io import messages as ros_io
from skid_monitor.ros import msgtypes

CLOCK_TOPIC = "/clock"


@dataclass(slots=True)
class PlayReport:
    bag: Path
    rate: float
    published: dict[str, int] = field(default_factory=dict)
    ticks: int = 0
    bag_seconds: float = 0.0
    wall_seconds: float = 0.0
    problems: list[str] = field(default_factory=list)
    interrupted: bool = False

    def lines(self) -> list[str]:
        out = [f"played {self.bag} at {self.rate:g}× over DDS: {self.bag_seconds:.2f} s of bag time in "
               f"{self.wall_seconds:.2f} s, {self.ticks} /clock ticks" + (" (interrupted)" if self.interrupted else "")]
        out += [f"  {topic}: {n} message(s)" for topic, n in self.published.items()]
        out += [f"  problem: {p}" for p in self.problems]
        return out


def _ros_types() -> dict[str, Any]:
    from geometry_msgs.msg import TwistStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64

    return {"sensor_msgs/msg/JointState": JointState, "sensor_msgs/msg/Imu": Imu,
            "std_msgs/msg/Float64": Float64, "rosgraph_msgs/msg/Clock": Clock,
            "geometry_msgs/msg/TwistStamped": TwistStamped, "nav_msgs/msg/Odometry": Odometry,
            "geometry_msgs/msg/TwistWithCovarianceStamped": TwistWithCovarianceStamped}


def _ros_type(types: dict[str, Any], msgtype: str, topic: str) -> Any:
    """The rclpy class to publish ``msgtype`` with; UserError naming the package to install when it
    is an optional one (``ros.msgtypes.OPTIONAL_TYPES``) that is not installed."""
    cls = types.get(msgtype)
    if cls is not None:
        return cls
    try:
        return msgtypes.optional_type(msgtype)
    except UserError as exc:
        raise UserError(f"--live: {topic}: {exc}") from None


class Player:
    """Publishes on an rclpy node; :meth:`play` blocks until the bag is done (or Ctrl-C)."""

    def __init__(self, node: Any, source: BagInput, namespace: str = "", clock_hz: float = 100.0) -> None:
        from rclpy.qos import QoSProfile

        self.node = node
        self.source = source
        self.clock_hz = clock_hz
        self.tick_ns = round(1e9 / clock_hz)
        types = _ros_types()
        self._Clock = types["rosgraph_msgs/msg/Clock"]
        ns = namespace.strip("/")
        prefix = f"/{ns}/" if ns else "/"
        qos = QoSProfile(depth=100)
        self.pubs = {name: node.create_publisher(_ros_type(types, res.msgtype, res.topic), prefix + name, qos)
                     for name, res in source.resolved.items()}
        self.clock_pub = node.create_publisher(self._Clock, CLOCK_TOPIC, QoSProfile(depth=10))
        self.now_ns = 0  # the last /clock tick sent
        self._convert = None
        if not source.reader.is2:
            from rosbags.typesys import Stores, get_typestore

            ts2 = get_typestore(Stores.ROS2_KILTED)
            ts1 = source.reader.typestore

            def convert(raw: bytes, typ: str) -> bytes:
                msg = _copy(ts1.deserialize_ros1(raw, typ), typ, ts2)
                return bytes(ts2.serialize_cdr(msg, typ))

            self._convert = convert

    def endpoints(self) -> list[Any]:
        return [*self.pubs.values(), self.clock_pub]

    def wait_for_subscribers(self, timeout: float) -> bool:
        """True once every publisher (inputs and /clock) has a subscriber."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in self.endpoints()):
                return True
            time.sleep(0.02)
        return False

    def _tick(self, ns: int) -> None:
        msg = self._Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock_pub.publish(msg)
        self.now_ns = ns

    def play(self, rate: float = 1.0, report: PlayReport | None = None, tail: float = 0.1,
             on_tick: Callable[[int], None] | None = None) -> PlayReport:
        """Publish every input message at its record time / ``rate``; /clock ticks in between.

        ``tail``: seconds of bag time ticked after the last message, so the last cycles run.
        """
        report = report or PlayReport(self.source.path, rate)
        tick_ns, convert = self.tick_ns, self._convert
        sleep, clock = time.sleep, time.monotonic
        counts = {name: 0 for name in self.pubs}
        k: int | None = None
        t_first = 0
        wall0 = clock()
        last_ns = 0

        def tick_until(t_ns: int) -> None:
            nonlocal k
            assert k is not None  # set at the first message
            while k * tick_ns <= t_ns:
                due = wall0 + (k * tick_ns - t_first) * 1e-9 / rate
                wait = due - clock()
                if wait > 0:
                    sleep(wait)
                self._tick(k * tick_ns)
                if on_tick is not None:
                    on_tick(k * tick_ns)
                report.ticks += 1
                k += 1

        try:
            for res, conn, t_ns, raw in self.source.raw_messages():
                if k is None:
                    k = -(-t_ns // tick_ns)  # first tick at or after the first message
                    t_first = k * tick_ns
                    wall0 = clock()
                    self._tick(max(k - 1, 1) * tick_ns)  # set the clock just before the first message
                tick_until(t_ns)
                data = convert(raw, conn.msgtype) if convert is not None else bytes(raw)
                self.pubs[res.name].publish(data)
                counts[res.name] += 1
                last_ns = max(last_ns, t_ns)
            if k is not None:
                tick_until(last_ns + round(tail * 1e9))
        except KeyboardInterrupt:
            report.interrupted = True
        report.wall_seconds = clock() - wall0
        report.bag_seconds = (last_ns - t_first) * 1e-9 if k is not None else 0.0
        report.published = {self.pubs[n].topic_name: c for n, c in counts.items()}
        report.problems = list(self.source.problems)
        if self.source.truncated:
            report.problems.append(f"the bag ends early (truncated or corrupt): {self.source.truncated}")
        return report


def _copy(src: Any, typename: str, ts2: Any) -> Any:
    """``src`` (any rosbags message) as the ROS 2 message ``typename`` of typestore ``ts2``."""
    cls = ts2.types[typename]
    _, fdefs = ts2.fielddefs[typename]
    kwargs = {}
    for name, (kind, detail) in fdefs:
        value = getattr(src, name)
        if kind.name == "NAME":
            value = _copy(value, detail, ts2)
        elif kind.name in ("ARRAY", "SEQUENCE") and detail[0][0].name == "NAME":
            value = [_copy(v, detail[0][1], ts2) for v in value]
        kwargs[name] = value
    return cls(**kwargs)


def play_bag(bag: str | Path, topic_map: Mapping[str, str] | None = None, rate: float = 1.0,
             namespace: str = "", clock_hz: float = 100.0, wait: float = 0.0) -> PlayReport:
    """``replay --live``: publish ``bag`` on the domain of the environment (ROS_DOMAIN_ID)."""
    try:
        import rclpy
    except ImportError as exc:
        raise UserError(f"--live needs rclpy (ROS 2): {exc}; on a ROS 2 machine `ros2 bag play --clock` "
                        "does the same") from None
    if not (rate > 0 and math.isfinite(rate)):
        raise UserError(f"--rate must be a positive number, got {rate:g}")
    if not (wait >= 0.0 and math.isfinite(wait)):
        raise UserError(f"--wait must be a number of seconds ≥ 0, got {wait:g}")
    _check_namespace(namespace)
    from skid_monitor.ros.params import check_domain_id

    check_domain_id()
    with BagInput(bag, defaults(), topic_map) as source:
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            node = rclpy.create_node("skid_monitor_player", context=context)
            player = Player(node, source, namespace, clock_hz)
            unheard = wait > 0 and not player.wait_for_subscribers(wait)
            report = player.play(rate)
            if unheard:
                missing = [p.topic_name for p in player.endpoints() if p.get_subscription_count() == 0]
                report.problems.append(f"no subscriber within {wait:g} s on {', '.join(missing)} (is the node "
                                       "running on this ROS_DOMAIN_ID?)")
            time.sleep(0.2)  # let the last messages leave before the participant goes
            node.destroy_node()
        finally:
            context.try_shutdown()
    return report


def _check_namespace(namespace: str) -> None:
    """UserError unless ``namespace`` ('' or '/' for none) is a valid ROS 2 namespace (rclpy's rules)."""
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace

    ns = "/" + namespace.strip("/")
    try:
        validate_namespace(ns)
    except InvalidNamespaceException as exc:
        raise UserError(f"--namespace {namespace!r} is not a valid ROS 2 namespace: "
                        f"{str(exc).splitlines()[0].split(': ', 1)[-1].rstrip(':')}") from None


class Collector:
    """Records the node's outputs (serialized) with the /clock time at which they arrived.

    ``now_ns`` returns the current bag time (the player's last tick). The node publishes a cycle's
    outputs right after the tick that triggered it, so the arrival tick is the cycle's time.
    """

    def __init__(self, node: Any, now_ns: Callable[[], int], namespace: str = "") -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Bool, Float64

        ns = namespace.strip("/")
        prefix = f"/{ns}/" if ns else "/"
        self.now_ns = now_ns
        self.topics: dict[str, str] = {prefix + n: t for n, t in ros_io.OUTPUT_TOPICS.items()}
        self.topics[ros_io.DIAGNOSTICS_TOPIC] = "diagnostic_msgs/msg/DiagnosticArray"
        self.records: list[tuple[int, str, bytes]] = []  # (bag time ns, topic, CDR)
        qos = QoSProfile(depth=1000)
        self.subs = []
        for topic, typ in self.topics.items():
            cls = Bool if typ == "std_msgs/msg/Bool" else Float64 if typ == "std_msgs/msg/Float64" else DiagnosticArray
            self.subs.append(node.create_subscription(cls, topic, self._callback(topic), qos, raw=True))

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        records, now = self.records, self.now_ns

        def cb(data: bytes) -> None:
            records.append((now(), topic, data))
        return cb

    def matched(self) -> bool:
        return all(s.get_publisher_count() > 0 for s in self.subs)

    def series(self, topic: str) -> list[tuple[float, Any]]:
        """(bag time s, value) of an output topic (``data``), or the DiagnosticArray for /diagnostics."""
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_KILTED)
        typ = self.topics[topic]
        out = []
        for t_ns, tp, data in list(self.records):
            if tp == topic:
                msg: Any = ts.deserialize_cdr(data, typ)
                out.append((t_ns * 1e-9, msg if typ.startswith("diagnostic") else msg.data))
        return out

    def write_bag(self, path: str | Path) -> int:
        """Write what was received as an mcap rosbag2 at the arrival bag times; returns the count."""
        import shutil

        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        path = Path(path)
        if path.is_dir() and (path / "metadata.yaml").exists():
            shutil.rmtree(path)
        ts = get_typestore(Stores.ROS2_KILTED)
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns = {t: w.add_connection(t, typ, typestore=ts) for t, typ in self.topics.items()}
            records = sorted(self.records, key=lambda r: r[0])
            for t_ns, topic, data in records:
                w.write(conns[topic], t_ns, data)
        return len(records)


@dataclass(slots=True)
class LiveEvent:
    """A skid-risk episode as seen on the node's /skid_risk: first and last true cycle (s)."""

    start: float
    end: float
    peak_epsilon_z: float


def live_events(risk: list[tuple[float, bool]], eps: list[tuple[float, float]]) -> list[LiveEvent]:
    """Episodes of ``skid_risk`` true, with the largest ε_z that arrived within them."""
    out: list[LiveEvent] = []
    cur: LiveEvent | None = None
    for t, flag in risk:
        if flag:
            if cur is None:
                cur = LiveEvent(t, t, -math.inf)
                out.append(cur)
            cur.end = t
        else:
            cur = None
    for e in out:
        vals = [v for t, v in eps if e.start <= t <= e.end and math.isfinite(v)]
        e.peak_epsilon_z = max(vals) if vals else math.nan
    return out
