"""The ROS 2 node ``skid_monitor``: input topics (or a CAN bus) in, skid risk out; ROS plumbing only.

``ros2 run skid_monitor node [--ros-args --params-file FILE]``, or ``python -m skid_monitor.ros.node``.
The node holds one ``core.monitor.Monitor`` and uses its public API only: the inputs push samples, a
timer at ``rate_hz`` on the node clock (``use_sim_time``: /clock time) runs ``cycle`` and publishes
(``ros.outputs``: every output of a cycle at the cycle's time, with its validity). Topics, QoS,
parameters, the ``~/reset`` service and /diagnostics: docs/INTERFACE.md, "The node"; how the node
keeps rclpy's CPU small: docs/ARCHITECTURE.md, "The node at run time".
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
from geometry_msgs.msg import TwistStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType  # rclpy.clock_type: Jazzy and later only
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from rclpy.timer import Timer
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from skid_monitor.core.monitor import Monitor
from skid_monitor.core.params import NODE_NAME, Value, validate
from skid_monitor.core.result import CycleResult, Level, Status
from skid_monitor.core.samples import Sample
from skid_monitor.errors import ParameterError, UserError
from skid_monitor.io import cdr, messages
from skid_monitor.io.outputs import RISK_TASK, STATE_TASK, status_name
from skid_monitor.ros import compat, msgtypes
from skid_monitor.ros.diagnostics import DiagnosticsSchedule, FrequencyStatus, worst
from skid_monitor.ros.executor import StopSignals, describe, executor_kind, make_executor, spin
from skid_monitor.ros.outputs import CycleOutputs, overridable
from skid_monitor.ros.params import (
    NodeConfig,
    check_domain_id,
    check_params_files,
    coerce,
    declare_all,
    is_ros_own,
    node_argv,
    node_overrides,
)
from skid_monitor.ros.polled import (
    INPUT_DEPTH,
    CallbackSubscription,
    PolledSubscription,
    timer_callback,
)

if TYPE_CHECKING:
    from skid_monitor.can.live import CanInput

__all__ = ["CAN_TOPIC", "DIAG_PERIOD", "MAX_QUEUE", "SkidMonitorNode", "input_qos", "input_subscriptions", "main",
           "run_node"]

MAX_QUEUE = 20000  # samples waiting for the next cycle; beyond this, new samples are dropped (counted)
DIAG_PERIOD = 1.0  # s (steady clock), the least time between failure logs
LAST_REPORT_WAIT = 0.5  # s, the longest the last /diagnostics waits for reliable subscribers' acks
CAN_TOPIC = "from_can_bus"  # can_msgs/msg/Frame input (can.from_topic), ros2_socketcan's name
MSG_CLASSES: dict[str, Any] = {
    "sensor_msgs/msg/JointState": JointState,
    "sensor_msgs/msg/Imu": Imu,
    "std_msgs/msg/Float64": Float64,
    "geometry_msgs/msg/TwistStamped": TwistStamped,
    "nav_msgs/msg/Odometry": Odometry,
    "geometry_msgs/msg/TwistWithCovarianceStamped": TwistWithCovarianceStamped,
}
# parameters whose change rebuilds the input conversions (io.messages.input_converter)
CONVERTER_PARAMS = ("joints.", "imu.", "steering.", "vehicle_speed.")


def _with_profile(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` over the CAN profile's car parameters (``steering_ratio``, ``drive``, wheel
    radius) when ``can.profile`` is set with a CAN input (``can.interface`` or ``can.from_topic``),
    as ``canlog --profile`` merges them."""
    profile = overrides.get("can.profile")
    if not ((overrides.get("can.interface") or overrides.get("can.from_topic"))
            and isinstance(profile, str) and profile):
        return dict(overrides)
    from skid_monitor.can.config import profile_overlay

    return {**profile_overlay(profile), **overrides}


def input_qos(qos_inputs: str) -> QoSProfile:
    """The QoS of every input subscription for ``qos.inputs`` (``sensor_data``: best effort, else
    reliable), keep-last ``INPUT_DEPTH``, before any ``qos_overrides``."""
    base = qos_profile_sensor_data if qos_inputs == "sensor_data" else QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE)
    return QoSProfile(depth=INPUT_DEPTH, reliability=base.reliability, durability=base.durability,
                      history=HistoryPolicy.KEEP_LAST)


def input_subscriptions(values: Mapping[str, Value]) -> list[tuple[str, str, QoSProfile]]:
    """(topic, message type, QoS) of each input topic the node subscribes to with the validated
    parameters ``values`` (topic input: no ``can.*`` source); ``benchmarks/node.py``'s bare node
    subscribes to the same."""
    qos = input_qos(str(values["qos.inputs"]))
    return [(name, typ, qos) for name, typ in messages.input_types(values).items()]


class SkidMonitorNode(Node):
    """One ``Monitor`` behind ROS: inputs become samples, each cycle's result becomes the outputs.

    Raises ParameterError (a UserError) at construction for a refused parameter value.
    """

    def __init__(self, *, argv: Sequence[str] | None = None, **node_kwargs: Any) -> None:
        """``argv``: the arguments given to ``rclpy.init`` (default ``sys.argv``), for the parameter
        files' sections; other nodes' keys in a section for every node are ignored with a warning."""
        super().__init__(NODE_NAME, **node_kwargs)
        self._argv = node_argv(argv, node_kwargs)
        self._read_params()
        self._setup()
        self._start_timers()
        self.get_logger().info(f"monitoring at {self._config.rate_hz:g} Hz from {self._source()}")

    # ---- set-up (ros.lifecycle_node calls these from its transitions) ----------------------------
    def _read_params(self) -> None:
        """The parameters from the overrides (params file, ``-p``), validated, then declared;
        ParameterError for a refused value (before any is declared). Other nodes' keys in a
        section for every node are dropped with one warning."""
        overrides, ignored = node_overrides({n: p.value for n, p in self._parameter_overrides.items()},
                                            self.get_fully_qualified_name(), self._argv)
        if ignored:
            self.get_logger().warning(ignored)
        self._values: dict[str, Value] = validate(_with_profile(overrides))
        self._config = NodeConfig.from_params(self._values)
        declare_all(self, self._values)

    def _setup(self) -> None:
        """Everything of the node but its parameters and timers: the monitor, the publishers, the
        inputs (subscriptions or CAN reader, not started), ``~/reset``, the parameter callbacks."""
        self._lock = threading.Lock()  # monitor + parameters (the CAN thread and the executor may differ)
        self._queue: deque[Sample] = deque()
        self._in_counts = messages.InputCounts()
        self.monitor = Monitor(self._values)
        self._last_t: float | None = None  # s, node clock of the last cycle
        self._last: CycleResult | None = None
        self._diag_schedule = DiagnosticsSchedule(_seconds(self._values["diagnostics.period"]))  # node clock
        self._diag_seen = 0  # ns, the node clock at the previous steady fallback tick
        self._cycle_error = ""  # the last failure of Monitor.cycle (a bug), for /diagnostics
        self._cycles_failed = 0  # since start
        self._failed_unreported = 0  # since the last /diagnostics: any → that report is ERROR
        self._t_failure_said = -math.inf  # steady s of the last failure logged
        self._faults: list[str] = []  # the node's own faults that stay (/diagnostics ERROR)
        self._convert: dict[str, messages.Converter] = {}
        self._make_converters()
        fqn, self._use_fqn = self.get_fully_qualified_name(), bool(self._values["diagnostics.use_fqn"])
        self._diag_name = status_name(fqn, RISK_TASK, self._use_fqn)
        self._outputs = CycleOutputs(self, status_name(fqn, STATE_TASK, self._use_fqn), self._config.hardware_id,
                                     self._config.frame_id)
        self._diag_pub = self.create_publisher(DiagnosticArray, messages.DIAGNOSTICS_TOPIC, 10,
                                               qos_overriding_options=overridable())

        self._can: CanInput | None = None
        self._frame_decoder: Any = None  # the CAN decoder of can.from_topic
        self._polled: list[PolledSubscription | CallbackSubscription] = []  # drained by each cycle
        self._t_read = 0.0  # s, node clock of the cycle reading the polled inputs
        self._rates: list[FrequencyStatus] = []
        if self._config.can_interface:
            self._can = self._make_can_input()
            can = self._can
            self._add_rate("can", lambda: can.decoder.acc.read)
        elif self._config.can_from_topic:
            self._subscribe_can_frames()
        else:
            self._subscribe()

        self._reset_srv = self.create_service(Trigger, "~/reset", self._on_reset)
        self._cycle_timer: Timer | None = None  # while cycling (_start_timers)
        compat.add_set_parameters_callbacks(self, self._coerce_params, self._check_params, self._apply_params)
        self._warn_unused_qos_overrides()

    def _start_timers(self) -> None:
        """The cycle timer (``rate_hz``, node clock) and the /diagnostics fallback timer (steady clock)."""
        self._cycle_timer = self.create_timer(1.0 / self._config.rate_hz, timer_callback(self._on_cycle, self))
        # /diagnostics follows the node clock from the cycles (DiagnosticsSchedule); this steady timer
        # reports only while that clock stands (use_sim_time without /clock, a paused simulation)
        self._diag_timer = self.create_timer(self._diag_schedule.period, timer_callback(self._diag_fallback, self),
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _source(self) -> str:
        """Where the samples come from, for the start-up line."""
        return (f"CAN {self._config.can_interface}" if self._can else
                f"CAN frames on {self.resolve_topic_name(CAN_TOPIC)}" if self._config.can_from_topic else "topics")

    # ---- inputs -------------------------------------------------------------------------------
    def _make_converters(self) -> None:
        """The conversion of each input topic, for its type (``io.messages.input_converter``); the
        handlers look them up per message, so a rebuild (parameters changed) applies at once."""
        types = messages.input_types(self._values)
        self._convert.update({name: messages.input_converter(name, typ, self._values) for name, typ in types.items()})

    def _subscribe(self) -> None:
        """The input subscriptions, one per ``io.messages.input_types`` entry (the type per the
        ``*.msg_type`` parameters)."""
        # Taken serialized and decoded by io.cdr where it has a decoder (the fields io.messages
        # reads), rclpy otherwise and as the fallback: bytes that neither can read are counted
        # (`undecodable`), not lost in a typed take.
        inputs = []
        for name, typ, _ in input_subscriptions(self._values):
            cls = self._msg_class(name, typ)
            if cls is not None:
                inputs.append((cls, name, self._input_handler(name, typ != "std_msgs/msg/Float64"),
                               cdr.DECODERS.get(typ)))
        self._make_subscriptions(inputs)
        for _, name, _, _ in inputs:
            self._add_rate(name, self._received_count(name))

    def _msg_class(self, name: str, typ: str) -> Any:
        """The rclpy class of ``typ``; None, with one ERROR line naming what to install and an ERROR
        on /diagnostics, when it is an optional package's type that is not installed."""
        cls = MSG_CLASSES.get(typ)
        if cls is not None:
            return cls
        try:
            return msgtypes.optional_type(typ)
        except UserError as exc:
            param = messages.INPUT_TYPE_PARAMS.get(name, name)
            fault = f"{param}: {exc}: {self.resolve_topic_name(name)} is not read"
            self._faults.append(fault)
            self.get_logger().error(fault)
            return None

    def _make_subscriptions(self, inputs: list[tuple[Any, str, Callable[[Any], None], Any]]) -> None:
        """Polled subscriptions (``PolledSubscription``) with qos_overrides; where rclpy lacks the
        internal API they are built on, with a warning, subscriptions whose callbacks keep the
        messages for the cycle (``CallbackSubscription``: the same stamps and order); ``compat``
        feature ``polled_inputs``, chosen once per process."""
        qos = input_qos(self._config.qos_inputs)
        why = f"{compat.FALLBACKS_ENV} asks for the fallback"
        if compat.use("polled_inputs", lambda: True):
            try:
                for t, name, cb, decode in inputs:
                    self._polled.append(PolledSubscription(self, t, name, qos, cb, decode, self._undecodable(name),
                                                           overrides=overridable()))
                return
            except (ImportError, AttributeError, TypeError) as exc:  # an rclpy whose internals differ
                for sub in self._polled:
                    sub.destroy()
                compat.fallback_taken("polled_inputs")
                why = repr(exc)
        self.get_logger().warning(f"polled subscriptions unavailable ({why}); using subscription callbacks")
        self._polled = [CallbackSubscription(self, t, name, qos, cb, overrides=overridable())
                        for t, name, cb, _ in inputs]

    def _input_handler(self, name: str, stamped: bool) -> Callable[[Any], None]:
        """What a message of input ``name`` goes through: counted, converted at its header stamp
        (``stamped``) or receive time, its samples queued or its reason counted."""
        counts, convert, enqueue = self._in_counts, self._convert, self._enqueue

        def handle(msg: Any) -> None:
            counts.add(name, "received")
            t = self._stamp(msg) if stamped else self._receive_time()
            out = convert[name](msg, t)
            if isinstance(out, str):
                counts.add(name, out)
            elif isinstance(out, list):
                for s in out:
                    enqueue(s, name)
            else:
                enqueue(out, name)
        return handle

    def _received_count(self, name: str) -> Callable[[], int]:
        counts = self._in_counts.by_topic
        return lambda: counts[name]["received"]

    def _add_rate(self, name: str, count: Callable[[], int]) -> None:
        c = self._config
        self._rates.append(FrequencyStatus(name, count, dict(c.rates).get(name, 0.0), c.rate_tolerance,
                                           c.rate_window))

    def _subscribe_can_frames(self) -> None:
        """can.from_topic: can_msgs/msg/Frame from ``from_can_bus`` through the CAN decoder (as a log);
        where can_msgs is not installed, one ERROR line and an ERROR on /diagnostics."""
        topic = self.resolve_topic_name(CAN_TOPIC)
        try:
            from can_msgs.msg import Frame
        except ImportError:
            fault = f"can.from_topic: can_msgs/msg/Frame is not installed (no can_msgs package): {topic} is not read"
            self._faults.append(fault)
            self.get_logger().error(fault)
            return
        from skid_monitor.can.config import setup_from_params
        from skid_monitor.can.frames import frame_time, frame_to_message

        try:
            decoder = setup_from_params(dict(self._values)).decoder()
        except UserError:
            raise
        except Exception as exc:  # a signal map or DBC that cantools refuses
            raise UserError(f"can.from_topic: {exc}") from None
        self._frame_decoder = decoder
        counts, enqueue, message = self._in_counts, self._enqueue, decoder.message

        def on_frame(msg: Any) -> None:
            counts.add(CAN_TOPIC, "received")
            for s in message(frame_to_message(msg, frame_time(msg, self._receive_time()))) or ():
                enqueue(s, CAN_TOPIC)

        self._make_subscriptions([(Frame, CAN_TOPIC, on_frame, None)])
        self._add_rate("can", lambda: decoder.acc.read)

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
        """A state change of the CAN reader, logged at its level (ERROR: cannot open, receive failed)."""
        if not self.context.ok():  # not after shutdown (rosout is gone then)
            return
        level = self._can.status()[0] if self._can is not None else Level.WARN
        log = self.get_logger()  # one call site per severity: rclpy refuses to change it at one
        if level == Level.ERROR:
            log.error(message)
        elif level == Level.WARN:
            log.warning(message)
        else:
            log.info(message)

    def _warn_unused_qos_overrides(self) -> None:
        """A ``qos_overrides.*`` parameter that matches no publisher or subscription of the node (a
        typo, or a topic it does not have) is said once, as a warning; rclpy would ignore it."""
        unused = sorted(n for n in self._parameter_overrides
                        if n.startswith("qos_overrides.") and not self.has_parameter(n))
        if unused:
            self.get_logger().warning("qos_overrides for no topic of this node (ignored): " + ", ".join(unused))

    def _now(self) -> float:
        """Node clock, s."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _receive_time(self) -> float:
        """Stamp (s) of a message without one: the cycle that reads it (polled) or the callback's time."""
        return self._t_read if self._polled else self._now()

    def _stamp(self, msg: Any) -> float:
        t = messages.message_stamp(msg)  # header.stamp, or the stamp field of a SteeringReport
        return self._receive_time() if t is None else t

    def _enqueue(self, sample: Sample, topic: str = "can") -> None:
        """Hand one sample to the next cycle; thread-safe (deque.append), callable from the CAN thread."""
        if len(self._queue) >= MAX_QUEUE:
            self._in_counts.add(topic, "dropped_queue_full")
            return
        self._queue.append(sample)

    # ---- reset service --------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """``~/reset``: restart the filter (``Monitor.restart``); the next cycles say ``filter_reset``."""
        with self._lock:
            self.monitor.restart()
            t = self._last_t
        when = "" if t is None else f" at t = {t:.3f} s"
        response.success = True
        response.message = f"filter restarted{when}; status {Status.FILTER_RESET} while it settles"
        self.get_logger().info(f"~/reset: {response.message}")
        return response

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
                r = None  # its outputs say ERROR (blind) and /diagnostics reports it
                report_failure = self._cycle_failed(exc)
        if r is not None:
            self._publish(r, now_ns)
            return
        self._outputs.publish(_failed_result(t, self._cycle_error, self._last), now_ns)
        if report_failure:
            self.get_logger().error(self._cycle_error)
        self._diagnostics_if_due(now_ns)  # ERROR: a level change, reported at once (outside the lock)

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
        """Count a failed cycle; True when it is to be logged now (at most once per DIAG_PERIOD)."""
        now = time.monotonic()
        first = now - self._t_failure_said >= DIAG_PERIOD
        if first:
            self._t_failure_said = now
        self._cycle_error = f"monitor cycle failed: {exc!r}"
        self._cycles_failed += 1
        self._failed_unreported += 1
        return first

    def _publish(self, r: CycleResult, t_ns: int) -> None:
        """The outputs of one cycle (``ros.outputs``); /diagnostics when due."""
        self._outputs.publish(r, t_ns)
        self._last = r
        self._diagnostics_if_due(t_ns)

    # ---- diagnostics ----------------------------------------------------------------------------
    def _report_level(self) -> Level:
        """The level the main status would have now (``_diagnostic_status``'s rule, without its values)."""
        if self._failed_unreported or self._faults:
            return Level.ERROR
        r = self._last
        level = Level.STALE if r is None else Level(r.level)
        if self._can is not None:
            level = worst(level, Level(self._can.status()[0]))
        return level

    def _diagnostics_if_due(self, t_ns: int) -> None:
        """/diagnostics at node-clock time ``t_ns`` when ``DiagnosticsSchedule`` says it is due:
        once per diagnostics.period, at once on a level change, never faster than 10 Hz."""
        if self._diag_schedule.due(t_ns * 1e-9, int(self._report_level())):
            self._publish_diagnostics(t_ns)

    def _diag_fallback(self) -> None:
        """Steady timer: a report while the node clock stands (the same time as at the last tick:
        use_sim_time without /clock, a paused simulation); a running clock's cycles report."""
        now = self.get_clock().now().nanoseconds
        seen, self._diag_seen = self._diag_seen, now
        if seen == now:
            self._publish_diagnostics(now)

    def _diagnostic_status(self) -> DiagnosticStatus:
        """The node's main DiagnosticStatus: the last result, failed cycles, the node's own faults,
        the CAN input, sample counts."""
        st = DiagnosticStatus(name=self._diag_name, hardware_id=self._config.hardware_id)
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
        if self._faults:
            level = Level.ERROR
            message = "; ".join([*self._faults, message])
        if self._cycles_failed:
            values.append(("cycles failed", str(self._cycles_failed)))
        if self._can is not None:
            can_level, can_message, can_counts = self._can.status()
            level = worst(level, Level(can_level))
            message = f"{can_message}; {message}" if can_level == Level.ERROR else (
                f"{message}; {can_message}" if can_message else message)
            values.extend((f"CAN {k}", str(v)) for k, v in dict(can_counts).items())
        if self._frame_decoder is not None:
            acc = self._frame_decoder.acc
            values.extend((f"CAN {k}", str(v)) for k, v in (
                ("frames_read", acc.read), ("decoded", acc.decoded), ("ignored", acc.ignored),
                ("rejected", acc.total_rejected()), ("error_frames", acc.error_frames),
                ("remote_frames", acc.remote_frames), ("samples", sum(acc.samples.values()))))
        with self._lock:
            counts = self.monitor.counts()
        values.extend((f"input {topic} {what}", str(n))
                      for topic, c in self._in_counts.as_dict().items() for what, n in c.items())
        values.extend((f"samples {ch} {what}", str(n)) for ch, c in counts.items() for what, n in c.items())
        st.level = bytes([int(level)])
        st.message = message
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        return st

    def _rate_statuses(self) -> list[DiagnosticStatus]:
        """One status per input, ``<node>: <input> input rate`` (``ros.diagnostics.FrequencyStatus``)."""
        fqn, hw = self.get_fully_qualified_name(), self._config.hardware_id
        out = []
        for rate in self._rates:
            level, name, message, hardware_id, values = rate.status(
                status_name(fqn, f"{rate.name} input rate", self._use_fqn), hw)
            out.append(DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
                                        values=[KeyValue(key=k, value=v) for k, v in values]))
        return out

    def _publish_diagnostics(self, t_ns: int | None = None) -> None:
        """One DiagnosticArray stamped ``t_ns`` (node clock; None: now), recorded in the schedule."""
        if t_ns is None:
            t_ns = self.get_clock().now().nanoseconds
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        main = self._diagnostic_status()
        msg.status = [main, *self._rate_statuses()]
        self._failed_unreported = 0
        self._diag_pub.publish(msg)
        if t_ns:  # not before the first /clock (use_sim_time): the first cycle reports then
            self._diag_schedule.sent(t_ns * 1e-9, main.level[0])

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
            if any(k.startswith(CONVERTER_PARAMS) for k in changes):
                self._make_converters()
            c = self._config
            self._outputs.hardware_id, self._outputs.frame_id = c.hardware_id, c.frame_id
            for rate in self._rates:
                rate.set_limits(dict(c.rates).get(rate.name, 0.0), c.rate_tolerance, c.rate_window)
        period = _seconds(self._values["diagnostics.period"])
        if period != self._diag_schedule.period:  # from the next report on; the fallback timer too
            self._diag_schedule.period = period
            if self._cycle_timer is not None:  # the fallback timer runs with the cycle timer
                self._diag_timer.timer_period_ns = round(1e9 * period)
                self._diag_timer.reset()
        if self._config.rate_hz != old_rate and self._cycle_timer is not None:  # same timer, new period (from now)
            self._cycle_timer.timer_period_ns = round(1e9 / self._config.rate_hz)
            self._cycle_timer.reset()
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    # ---- life cycle -----------------------------------------------------------------------------
    def start(self) -> None:
        """Start what runs outside the executor (the CAN reader thread)."""
        if self._can is not None:
            self._can.start()

    def last_report(self, why: str) -> None:
        """The last /diagnostics, as the node stops (``why``: SIGINT, SIGTERM): the state and counts
        at the stop, level STALE (no more outputs follow); waits up to ``LAST_REPORT_WAIT`` for
        reliable subscribers to have it."""
        if not self.context.ok():
            return
        statuses = [self._diagnostic_status(), *self._rate_statuses()]
        statuses[0].level = bytes([int(Level.STALE)])
        statuses[0].message = f"stopped ({why}); {statuses[0].message}"
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = self.get_clock().now().to_msg()
        try:
            self._diag_pub.publish(msg)
            self._diag_pub.wait_for_all_acked(Duration(seconds=LAST_REPORT_WAIT))
        except Exception:  # the context went meanwhile (RCLError): nothing more to say
            if self.context.ok():
                raise

    def stop(self) -> None:
        """Stop the CAN reader and destroy the polled inputs (before ``destroy_node``)."""
        if self._can is not None:
            self._can.stop()
        for sub in self._polled:
            sub.destroy()
        self._polled = []


def _seconds(v: Value) -> float:
    """A validated numeric parameter as float seconds."""
    assert isinstance(v, (int, float))
    return float(v)


def _failed_result(t: float, error: str, last: CycleResult | None) -> CycleResult:
    """The outputs of a cycle whose ``Monitor.cycle`` raised: blind (ERROR), nothing computed; the φ in
    use (value, σ, source) is the last cycle's."""
    nan = math.nan
    res = CycleResult(t=t, v_x=nan, omega_z=nan, slip_ratio=nan, front_slip_angle=nan, rear_slip_angle=nan,
                      sideslip_angle=nan, phi=last.phi if last is not None else nan, epsilon_z=nan, v_xstab=nan,
                      raw_risk=False, skid_risk=False, status=Status.INVALID, level=Level.ERROR, message=error,
                      valid=False)
    if last is not None:
        res.phi_std, res.phi_source = last.phi_std, last.phi_source
    return res


def main(args: Sequence[str] | None = None, node_class: type[SkidMonitorNode] | None = None) -> int:
    """``ros2 run skid_monitor node``: exit status 0 on SIGINT/SIGTERM (within ``STEP`` + a last
    /diagnostics, well under 2 s); 2, with one line, when it cannot start (a refused parameter,
    parameter file, ROS argument, ROS_DOMAIN_ID or SKID_MONITOR_EXECUTOR). ``node_class``: the
    node to run (``ros.lifecycle_node``'s), default ``SkidMonitorNode``."""
    argv = list(sys.argv if args is None else args)
    with StopSignals() as stop:
        try:
            check_domain_id()
            compat.forced()  # SKID_MONITOR_FALLBACKS names known features
            check_params_files(argv)
            _init_rclpy(argv)
            run_node(stop, argv, node_class)
        except UserError as exc:
            print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
            return 2
    return 0


def _init_rclpy(argv: list[str]) -> None:
    """``rclpy.init`` without rclpy's signal handlers (``StopSignals`` stops the node, before the
    context goes); UserError when rcl refuses the arguments or the parameter file."""
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as exc:
        raise UserError(f"cannot start: {_first_line(exc)}") from None


def run_node(stop: StopSignals | None = None, argv: Sequence[str] | None = None,
             node_class: type[SkidMonitorNode] | None = None) -> None:
    """Create the node (``node_class``, default SkidMonitorNode) on rclpy's default context
    (initialised with ``argv``), spin it until ``stop`` (SIGINT/SIGTERM) or the context's shutdown,
    then tear down: the last /diagnostics, the executor, the node, the context."""
    stop = stop if stop is not None else StopSignals()
    node: SkidMonitorNode | None = None
    executor: Any = None
    try:
        kind = executor_kind()  # a bad SKID_MONITOR_EXECUTOR is refused before the node starts
        node = (node_class or SkidMonitorNode)(argv=argv)
        executor = make_executor(kind, sim_time=bool(node.get_parameter("use_sim_time").value))
        executor.add_node(node)
        node.get_logger().info(compat.summary(describe(executor)))
        node.start()
        spin(executor, stop.event)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError as exc:
        if node is None or rclpy.ok():
            raise UserError(f"cannot start: {_first_line(exc)}") from None
        # else: the context was shut down while a callback was publishing: a clean stop
    finally:
        if node is not None:
            node.last_report(stop.received or "shutdown")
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
