"""Lock-step sim time for the DDS tests: the test owns /clock, the node (``use_sim_time``) runs one
cycle per tick, and the test waits for what the node published for that tick — its ``skid_state``
stamped with the tick's time — never for a wall-clock delay.

Inputs are stamped (JointState wheel speeds, Imu, a JointState steering: ``STAMPED_STEERING``) and
sent ``LEAD`` ticks before the cycle that reads them; they are published before the /clock tick
whose output the test then waits for, so by the time that cycle's tick goes out the node has had a
full round trip to receive them. An input without a stamp (a Float64) would get the time of the
cycle that happens to read it: that is the race these helpers avoid.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

NS = 1_000_000_000
LEAD = 2  # ticks between sending a stamped input and the cycle that reads it
REPEAT = 0.5  # s without the tick's output before the same /clock is sent again (best-effort reader)
STAMPED_STEERING = {"steering.msg_type": "sensor_msgs/msg/JointState"}  # joint `steering` (default)


def stamp_ns(msg: Any) -> int:
    """The header stamp of ``msg`` in ns."""
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def reliable(depth: int = 1000) -> Any:
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


class SimClock:
    """/clock of the test: ``tick(t_ns)`` publishes it and returns once every recorder in
    ``states`` (``skid_state`` of each node) holds a message stamped with it.

    The node's /clock reader is best effort (rclpy's TimeSource): a tick that went unseen (the very
    first, before the reader matched our writer, or one dropped) is sent again after ``REPEAT`` s;
    the node ignores a /clock that does not advance, so a repeat never makes a second cycle.
    """

    def __init__(self, peer: Any, states: Sequence[Any]) -> None:
        from rosgraph_msgs.msg import Clock

        self._Clock = Clock
        self.pub = peer.publisher(Clock, "/clock", reliable(10))
        self.states = list(states)
        self.ticks: list[int] = []  # ns of every tick that ran a cycle

    def publish(self, t_ns: int) -> None:
        """One /clock message, no wait (a tick on which no cycle is due)."""
        from builtin_interfaces.msg import Time

        self.pub.publish(self._Clock(clock=Time(sec=t_ns // NS, nanosec=t_ns % NS)))

    def tick(self, t_ns: int, timeout: float = 20.0) -> None:
        """Publish /clock = ``t_ns`` and wait for the cycle's output of every node (AssertionError after
        ``timeout`` s)."""
        def seen(msgs: list[Any]) -> bool:
            return bool(msgs) and stamp_ns(msgs[-1]) >= t_ns

        waited = 0.0
        self.publish(t_ns)
        for state in self.states:
            while not state.wait_for(seen, timeout=REPEAT):
                waited += REPEAT
                assert waited < timeout, (
                    f"no skid_state stamped {t_ns / NS:.3f} s within {timeout:g} s; the last ones: "
                    f"{[stamp_ns(m) / NS for m in state.msgs[-3:]]}")
                self.publish(t_ns)
        self.ticks.append(t_ns)

    def warm_up(self, before_ns: int, period_ns: int, recorders: Sequence[Any] = (),
                ticks: int = 40) -> int:
        """Blind cycles before the test's first tick, at ``before_ns − ticks·period_ns`` onward, one
        more each ``REPEAT`` s until every node's ``skid_state`` holds the latest one and each of
        ``recorders`` has a message; returns how many ticks it took (AssertionError after ``ticks``).

        ``wait_matched`` proves only our side of discovery (we see the node's endpoints); the node
        matches our readers on its own schedule, and a cycle published before that is lost for good —
        a repeat of the same /clock cannot bring it back, since a /clock that does not advance runs
        no cycle. A warm-up tick that went unanswered is therefore followed by a later one."""
        for n in range(1, ticks + 1):
            t_ns = before_ns - (ticks + 1 - n) * period_ns
            self.publish(t_ns)
            if all(state.wait_for(lambda msgs, t=t_ns: bool(msgs) and stamp_ns(msgs[-1]) >= t, timeout=REPEAT)
                   for state in self.states) and all(r.wait_count(1, timeout=REPEAT) for r in recorders):
                return n
        raise AssertionError(f"no node answered {ticks} warm-up ticks of /clock, {REPEAT:g} s apart")


def assert_one_state_per_tick(state: Any, ticks: Sequence[int]) -> None:
    """The node published exactly one ``skid_state`` per tick, stamped with it (the cycle's time)."""
    got = [stamp_ns(m) for m in state.msgs]
    assert got == list(ticks), (f"{len(got)} skid_state for {len(ticks)} ticks; first differences: "
                                f"{[(g, t) for g, t in zip(got, ticks, strict=False) if g != t][:3]}")


class StraightDrive:
    """Stamped inputs of a straight drive (front wheels at ``speed`` m/s, the rear at ``rear_speed``,
    default the same; no yaw, no steering) for a ``SimClock``: ``send(t_ns)`` publishes the wheel
    speeds, the Imu and a steering JointState stamped ``t_ns``, each channel unless it is in
    ``paused``; ``last`` holds the stamp (ns) last sent per channel."""

    CHANNELS = ("wheel_speeds", "imu", "steering_angle")

    def __init__(self, peer: Any, speed: float = 10.0, wheel_radius: float = 0.29,
                 rear_speed: float | None = None) -> None:
        from sensor_msgs.msg import Imu, JointState

        self.pubs = {"wheel_speeds": peer.publisher(JointState, "wheel_speeds", reliable(100)),
                     "imu": peer.publisher(Imu, "imu", reliable(100)),
                     "steering_angle": peer.publisher(JointState, "steering_angle", reliable(100))}
        self.w = speed / wheel_radius  # rad/s
        self.w_rear = (speed if rear_speed is None else rear_speed) / wheel_radius
        self.paused: set[str] = set()
        self.last: dict[str, int] = {}

    def send(self, t_ns: int) -> None:
        import node_peer

        from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

        t = t_ns / NS
        msgs = {"wheel_speeds": node_peer.joint_state(WheelSpeeds(t, self.w, self.w, self.w_rear, self.w_rear)),
                "imu": node_peer.imu(t, YawRate(t, 0.0), Acceleration(t, 0.0, 0.0)),
                "steering_angle": node_peer.steering_joint_state(Steering(t, 0.0))}
        for name, msg in msgs.items():
            if name not in self.paused:
                self.pubs[name].publish(msg)
                self.last[name] = t_ns

    def delivered(self, timeout: float = 15.0) -> None:
        """Every message sent so far acknowledged by the node's (reliable) readers: used once before
        the first tick, when the node's side may not yet have matched our writers."""
        wait_acked(self.pubs.values(), timeout)


def wait_acked(pubs: Any, timeout: float = 15.0) -> None:
    """Each reliable publisher's messages acknowledged by every matched reader (AssertionError else)."""
    from rclpy.duration import Duration

    for pub in pubs:
        assert pub.wait_for_all_acked(Duration(seconds=timeout)), f"{pub.topic_name}: not acknowledged"


def run(clock: SimClock, drive: StraightDrive, ticks: Sequence[int], lead: int = LEAD,
        period_ns: int = NS // 100) -> None:
    """Tick through ``ticks`` (ns), each one's inputs sent ``lead`` ticks ahead (so the first
    ``lead`` ticks' inputs must have been sent before)."""
    for t_ns in ticks:
        drive.send(t_ns + lead * period_ns)
        clock.tick(t_ns)
