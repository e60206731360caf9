"""The ROS 2 node ``skid_monitor``: input topics (or a CAN bus) in, skid risk out; ROS plumbing only.

``ros2 run skid_monitor node [--ros-args --params-file FILE]``, or ``python -m skid_monitor.ros.node``.
The node holds one ``core.monitor.Monitor`` and uses its public API only: the inputs push samples, a
timer at ``rate_hz`` on the node clock (``use_sim_time``: /clock time) runs ``cycle`` and publishes.
Topics, QoS and parameters: README, "ROS 2"; how the node keeps rclpy's CPU small:
docs/ARCHITECTURE.md, "The node at run time".
"""

from __future__ import annotations

import math
import re
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64

from skid_monitor.core.monitor import Monitor
from skid_monitor.core.params import NODE_NAME, Value, validate
from skid_monitor.core.result import CycleResult, Level
from skid_monitor.core.samples import Sample
from skid_monitor.errors import ParameterError, UserError
from skid_monitor.io.cdr import decode_float64, decode_imu, decode_joint_state
from skid_monitor.ros import messages
from skid_monitor.ros.executor import make_executor, spin
from skid_monitor.ros.params import (
    NodeConfig,
    check_domain_id,
    check_params_files,
    coerce,
    declare_all,
    is_ros_own,
    monitor_overrides,
)
from skid_monitor.ros.polled import (
    INPUT_DEPTH,
    PolledSubscription,
    no_pub_event_callbacks,
    no_sub_event_callbacks,
    timer_callback,
)

if TYPE_CHECKING:
    from skid_monitor.can.live import CanInput

__all__ = ["DIAG_PERIOD", "MAX_QUEUE", "SkidMonitorNode", "main", "run_node"]

FLOAT_OUTPUTS = ("epsilon_z", "v_xstab", "slip_ratio", "front_slip_angle", "sideslip_angle")
MAX_QUEUE = 20000  # samples waiting for the next cycle; beyond this, new samples are dropped (counted)
DIAG_PERIOD = 1.0  # s (steady clock) between /diagnostics reports; also the least time between failure logs


def _with_profile(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` over the CAN profile's car parameters (``steering_ratio``, ``drive``, wheel
    radius) when ``can.interface`` and ``can.profile`` are set, as ``canlog --profile`` merges them."""
    profile = overrides.get("can.profile")
    if not (overrides.get("can.interface") and isinstance(profile, str) and profile):
        return dict(overrides)
    from skid_monitor.can.config import profile_overlay

    return {**profile_overlay(profile), **overrides}


class SkidMonitorNode(Node):
    """One ``Monitor`` behind ROS: inputs become samples, each cycle's result becomes the outputs.

    Raises ParameterError (a UserError) at construction for a refused parameter value.
    """

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        overrides = monitor_overrides({n: p.value for n, p in self._parameter_overrides.items()})
        self._values: dict[str, Value] = validate(_with_profile(overrides))
        self._config = NodeConfig.from_params(self._values)
        declare_all(self, self._values)
        self._lock = threading.Lock()  # monitor + parameters (the CAN thread and the executor may differ)
        self._queue: deque[Sample] = deque()
        self._in_counts = messages.InputCounts()
        self.monitor = Monitor(self._values)
        self._last_t: float | None = None  # s, node clock of the last cycle
        self._last: CycleResult | None = None
        self._last_key: tuple[Level, str, tuple[str, ...]] | None = None  # what a change of is reported at once
        self._cycle_error = ""  # the last failure of Monitor.cycle (a bug), for /diagnostics
        self._cycles_failed = 0  # since start
        self._failed_unreported = 0  # since the last /diagnostics: any → that report is ERROR
        self._t_failure_said = -math.inf  # steady s of the last failure logged
        self._joints = messages.WheelJointIndex(*self._config.joints)
        self._imu = messages.ImuReader(self._config.use_acceleration)

        self._pub = {name: self.create_publisher(Bool if name == "skid_risk" else Float64, name, 10,
                                                 event_callbacks=no_pub_event_callbacks())
                     for name in messages.OUTPUT_TOPICS}
        self._pub_float = [(name, self._pub[name], Float64()) for name in FLOAT_OUTPUTS]
        self._risk_msg = Bool()
        self._diag_pub = self.create_publisher(DiagnosticArray, messages.DIAGNOSTICS_TOPIC, 10)

        self._can: CanInput | None = None
        self._polled: list[PolledSubscription] = []
        self._t_read = 0.0  # s, node clock of the cycle reading the polled inputs
        if self._config.can_interface:
            self._can = self._make_can_input()
        else:
            self._subscribe()

        self._cycle_timer = self.create_timer(1.0 / self._config.rate_hz, timer_callback(self._on_cycle, self))
        self._diag_timer = self.create_timer(DIAG_PERIOD, timer_callback(self._publish_diagnostics, self),
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_pre_set_parameters_callback(self._coerce_params)
        self.add_on_set_parameters_callback(self._check_params)
        self.add_post_set_parameters_callback(self._apply_params)
        source = f"CAN {self._config.can_interface}" if self._can else "topics"
        self.get_logger().info(f"monitoring at {self._config.rate_hz:g} Hz from {source}")

    # ---- inputs -------------------------------------------------------------------------------
    def _subscribe(self) -> None:
        """The input subscriptions, read once per cycle (``PolledSubscription``); plain callbacks
        where rclpy lacks the internal API they are built on."""
        base = qos_profile_sensor_data if self._config.qos_inputs == "sensor_data" else QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)
        qos = QoSProfile(depth=INPUT_DEPTH, reliability=base.reliability, durability=base.durability,
                         history=HistoryPolicy.KEEP_LAST)
        # Taken serialized and decoded by io.cdr (the fields ros.messages reads), rclpy as the
        # fallback: bytes that neither can read are counted (`undecodable`), not lost in a typed take.
        inputs = [(JointState, "wheel_speeds", self._on_wheels, decode_joint_state),
                  (Imu, "imu", self._on_imu, decode_imu),
                  (Float64, "steering_angle", self._on_steering, decode_float64),
                  (Float64, "road_friction", self._on_friction, decode_float64)]
        try:
            self._polled = [PolledSubscription(self, t, name, qos, cb, decode, self._undecodable(name))
                            for t, name, cb, decode in inputs]
        except (ImportError, AttributeError, TypeError) as exc:  # an rclpy whose internals differ
            self.get_logger().warning(f"polled subscriptions unavailable ({exc!r}); using callbacks")
            self._polled = []
            for t, name, cb, _ in inputs:
                self.create_subscription(t, name, cb, qos, event_callbacks=no_sub_event_callbacks())

    def _undecodable(self, topic: str) -> Callable[[], None]:
        """Counts a message on ``topic`` that could not be deserialized (it is dropped)."""
        def count() -> None:
            self._in_counts.add(topic, "received")
            self._in_counts.add(topic, "undecodable")
        return count

    def _make_can_input(self) -> CanInput:
        try:
            from skid_monitor.can.live import CanInput
        except ImportError as exc:
            raise UserError(f"can.interface is set but CAN input is not available: {exc}") from None
        return CanInput(dict(self._values), sink=self._enqueue, log=self._can_log)

    def _can_log(self, message: str, *_: Any) -> None:
        if self.context.ok():  # not after shutdown (rosout is gone then)
            self.get_logger().info(message)

    def _now(self) -> float:
        """Node clock, s."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _receive_time(self) -> float:
        """Stamp (s) of a message without one: the cycle that reads it (polled) or the callback's time."""
        return self._t_read if self._polled else self._now()

    def _stamp(self, header: Any) -> float:
        t = messages.stamp_seconds(header)
        return self._receive_time() if t is None else t

    def _enqueue(self, sample: Sample, topic: str = "can") -> None:
        """Hand one sample to the next cycle; thread-safe (deque.append), callable from the CAN thread."""
        if len(self._queue) >= MAX_QUEUE:
            self._in_counts.add(topic, "dropped_queue_full")
            return
        self._queue.append(sample)

    def _on_wheels(self, msg: JointState) -> None:
        self._in_counts.add("wheel_speeds", "received")
        s = messages.wheel_speeds(msg, self._stamp(msg.header), self._joints)
        if isinstance(s, str):
            self._in_counts.add("wheel_speeds", s)
        else:
            self._enqueue(s, "wheel_speeds")

    def _on_imu(self, msg: Imu) -> None:
        self._in_counts.add("imu", "received")
        samples = self._imu(msg, self._stamp(msg.header))
        if not samples:
            self._in_counts.add("imu", "no_usable_field")
        for s in samples:
            self._enqueue(s, "imu")

    def _on_steering(self, msg: Float64) -> None:
        self._in_counts.add("steering_angle", "received")
        self._enqueue(messages.steering(msg, self._receive_time()), "steering_angle")

    def _on_friction(self, msg: Float64) -> None:
        self._in_counts.add("road_friction", "received")
        self._enqueue(messages.road_friction(msg, self._receive_time()), "road_friction")

    # ---- cycle ----------------------------------------------------------------------------------
    def _on_cycle(self) -> None:
        """One cycle at the node clock's time: take the inputs, ``Monitor.cycle``, publish."""
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:
            return  # use_sim_time and no /clock yet
        t = now_ns * 1e-9
        report_failure = False
        with self._lock:
            if not self._advance(t):
                return
            self._t_read = t
            for sub in self._polled:
                sub.drain()
            queue, push = self._queue, self.monitor.push
            while queue:
                push(queue.popleft())
            try:
                r: CycleResult | None = self.monitor.cycle(t)
            except Exception as exc:  # last-resort guard: a bug in the monitor must not stop the node
                r = None  # it publishes skid_risk false and reports ERROR on /diagnostics instead
                report_failure = self._cycle_failed(exc)
        if r is not None:
            self._publish(r)
        elif report_failure:  # outside the lock: the report reads the monitor's counts
            self.get_logger().error(self._cycle_error)
            self._publish_diagnostics()

    def _advance(self, t: float) -> bool:
        """False when the clock (s) has not advanced since the last cycle; a jump back is logged
        (the monitor restarts its filter itself beyond ``estimator.time_jump_back``)."""
        last = self._last_t
        if last is not None and t <= last:
            if t == last:
                return False  # sim time paused, or the timer caught up
            self.get_logger().warning(f"time jumped back from {last:.3f} s to {t:.3f} s")
        self._last_t = t
        return True

    def _cycle_failed(self, exc: Exception) -> bool:
        """Count a failed cycle and publish skid_risk false; True when it is to be logged and
        reported now (at most once per DIAG_PERIOD)."""
        now = time.monotonic()
        first = now - self._t_failure_said >= DIAG_PERIOD
        if first:
            self._t_failure_said = now
        self._cycle_error = f"monitor cycle failed: {exc!r}"
        self._cycles_failed += 1
        self._failed_unreported += 1
        self._risk_msg.data = False
        self._pub["skid_risk"].publish(self._risk_msg)
        return first

    def _publish(self, r: CycleResult) -> None:
        """The outputs of one cycle; a nan value is not published. /diagnostics at once on a change."""
        for name, pub, msg in self._pub_float:
            x = getattr(r, name)
            if not math.isnan(x):
                msg.data = float(x)
                pub.publish(msg)
        self._risk_msg.data = bool(r.skid_risk)
        self._pub["skid_risk"].publish(self._risk_msg)
        self._last = r
        key = (r.level, r.status, r.stale)
        if key != self._last_key:
            self._last_key = key
            self._publish_diagnostics()

    # ---- diagnostics ----------------------------------------------------------------------------
    def _diagnostic_status(self) -> DiagnosticStatus:
        """The node's one DiagnosticStatus: the last result, failed cycles, CAN input, sample counts."""
        st = DiagnosticStatus(name=messages.DIAGNOSTIC_NAME, hardware_id=messages.HARDWARE_ID)
        r = self._last
        values: list[tuple[str, str]] = []
        if self._failed_unreported:  # even when the cycles in between succeeded
            level = Level.ERROR
            message = f"{self._failed_unreported} cycle(s) failed since the last report; last: {self._cycle_error}"
        elif r is None:
            level = Level.STALE
            message = "waiting for /clock (use_sim_time)" if self._last_t is None else "no cycle yet"
        else:
            level, message = Level(r.level), messages.diagnostic_message(r)
            values = messages.diagnostic_values(r)
        if self._cycles_failed:
            values.append(("cycles failed", str(self._cycles_failed)))
        if self._can is not None:
            can_level, can_message, can_counts = self._can.status()
            if int(can_level) > int(level):
                level = Level(can_level)
            message = f"{message}; {can_message}" if can_message else message
            values.extend((f"CAN {k}", str(v)) for k, v in dict(can_counts).items())
        with self._lock:
            counts = self.monitor.counts()
        values.extend((f"input {topic} {what}", str(n))
                      for topic, c in self._in_counts.as_dict().items() for what, n in c.items())
        values.extend((f"samples {ch} {what}", str(n)) for ch, c in counts.items() for what, n in c.items())
        st.level = bytes([int(level)])
        st.message = message
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        return st

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self._diagnostic_status()]
        self._failed_unreported = 0
        self._diag_pub.publish(msg)

    # ---- parameters -----------------------------------------------------------------------------
    def _coerce_params(self, params: list[Parameter[Any]]) -> list[Parameter[Any]]:
        """``ros2 param set skid_monitor phi 1`` sends an integer: make it the declared double."""
        out = []
        for p in params:
            v = coerce(p.name, p.value)
            out.append(p if v is p.value else Parameter(p.name, Parameter.Type.DOUBLE, v))
        return out

    def _changes(self, params: list[Parameter[Any]]) -> dict[str, Any]:
        return {p.name: p.value for p in params if not is_ros_own(p.name)}

    def _check_params(self, params: list[Parameter[Any]]) -> SetParametersResult:
        """Refuses what ``core.params.validate`` refuses; read-only ones (can.*, qos.inputs) rclpy has
        refused already, from their descriptors."""
        try:
            validate(self._changes(params), self._values)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_params(self, params: list[Parameter[Any]]) -> None:
        changes = self._changes(params)
        if not changes:
            return
        with self._lock:
            old_rate = self._config.rate_hz
            self._values = validate(changes, self._values)
            self._config = NodeConfig.from_params(self._values)
            self.monitor.set_params(self._values)
            self._joints = messages.WheelJointIndex(*self._config.joints)
            self._imu.use_acceleration = self._config.use_acceleration
        if self._config.rate_hz != old_rate:  # same timer, new period (from now)
            self._cycle_timer.timer_period_ns = round(1e9 / self._config.rate_hz)
            self._cycle_timer.reset()
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    # ---- life cycle -----------------------------------------------------------------------------
    def start(self) -> None:
        """Start what runs outside the executor (the CAN reader thread)."""
        if self._can is not None:
            self._can.start()

    def stop(self) -> None:
        """Stop the CAN reader and destroy the polled inputs (before ``destroy_node``)."""
        if self._can is not None:
            self._can.stop()
        for sub in self._polled:
            sub.destroy()
        self._polled = []


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run skid_monitor node``: exit status 0 on SIGINT/SIGTERM; 2, with one line, when it
    cannot start (a refused parameter, parameter file, ROS argument or ROS_DOMAIN_ID)."""
    argv = list(sys.argv if args is None else args)
    try:
        check_domain_id()
        check_params_files(argv)
        _init_rclpy(argv)
        run_node()
    except UserError as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _init_rclpy(argv: list[str]) -> None:
    """``rclpy.init`` (its SIGINT and SIGTERM handlers shut the context down); UserError when rcl
    refuses the arguments or the parameter file."""
    try:
        rclpy.init(args=argv)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as exc:
        raise UserError(f"cannot start: {_first_line(exc)}") from None


def run_node() -> None:
    """Create the node on rclpy's default context, spin it until SIGINT/SIGTERM, then tear down."""
    node: SkidMonitorNode | None = None
    executor: Any = None
    try:
        node = SkidMonitorNode()
        executor = make_executor()
        executor.add_node(node)
        node.start()
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError as exc:
        if node is None or rclpy.ok():
            raise UserError(f"cannot start: {_first_line(exc)}") from None
        # else: SIGINT/SIGTERM shut the context down while a callback was publishing: a clean stop
    finally:
        if executor is not None:
            executor.shutdown()  # stop the executor before the node it runs goes
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()


def _first_line(exc: BaseException) -> str:
    """The first line of an rcl error without its source locations (", at /project/src/x.c:800")."""
    text = re.sub(r",? at /\S+:\d+", "", str(exc)).strip()
    return text.splitlines()[0] if text else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
