"""The ROS 2 node ``skid_monitor``: topics (or a CAN bus) in, skid risk out. ROS plumbing only.

``ros2 run skid_monitor node [--ros-args --params-file config/skid_monitor.yaml]``, or
``python -m skid_monitor.ros.node``. Topics, types and parameters: shared/docs/INTERFACE.md.

- Inputs (relative names, ``qos.inputs``: SensorDataQoS by default): ``wheel_speeds`` (JointState),
  ``imu`` (Imu), ``steering_angle`` and ``road_friction`` (Float64); SensorDataQoS policies with a
  history of 100, since the readers are read once per cycle (no executor wake-up per message). A
  sample carries its header stamp; a message without one (Float64, or a zero stamp) is stamped with
  the time of the cycle that reads it (node clock), so it is used by that cycle.
- A timer at ``rate_hz`` on the node clock runs ``Monitor.cycle(now)``, so with ``use_sim_time``
  the node runs in /clock time. No cycle while the clock reads 0 (no /clock yet) or has not
  advanced since the last cycle; when it jumps back (bag loop) the monitor restarts its filter.
- Outputs (reliable, depth 10), every cycle: ``skid_risk`` (Bool, always published; false while
  an input is stale or the result is invalid); ``epsilon_z``, ``v_xstab``, ``slip_ratio``,
  ``front_slip_angle``, ``sideslip_angle`` (Float64) are published only when the value exists:
  a ``nan`` (not evaluated this cycle — no data, not moving, stale, invalid) is skipped, never
  sent; ``v_xstab`` may be ``+inf`` (no speed is unstable).
- ``/diagnostics`` at 1 Hz (steady clock) and at once when level, status or the stale inputs change.
- Parameters: every entry of ``params.PARAMS`` with a descriptor; a bad value is refused with the
  reason, at start-up (one line, exit 2) and at ``ros2 param set`` (the old value stays).
- ``can.interface`` set: the input topics are not subscribed; ``can.live.CanInput`` feeds samples.
- Executor (env ``SKID_MONITOR_EXECUTOR``): rclpy's EventsExecutor by default, spun in a thread by
  ``spin`` so that SIGINT/SIGTERM stop it; ``single`` and ``multi`` for rclpy's Python executors.
  See ``make_executor``.
"""

from __future__ import annotations

import math
import os
import re
import sys
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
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
from skid_monitor.ros import messages as ros_io
from skid_monitor.ros.params import (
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

FLOAT_OUTPUTS = ("epsilon_z", "v_xstab", "slip_ratio", "front_slip_angle", "sideslip_angle")
MAX_QUEUE = 20000  # samples waiting for the next cycle; beyond this, new samples are dropped (counted)
DIAG_PERIOD = 1.0  # s, steady clock


def _with_profile(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` over the CAN profile's parameters (its car's ``steering_ratio``, ``drive``,
    wheel radius) when ``can.interface`` and ``can.profile`` are set, merged before validation as
    ``skid-monitor canlog --profile`` does; else ``overrides`` as they are."""
    profile = overrides.get("can.profile")
    if not (overrides.get("can.interface") and isinstance(profile, str) and profile):
        return dict(overrides)
    from skid_monitor.can.config import profile_overlay

    return {**profile_overlay(profile), **overrides}


class SkidMonitorNode(Node):
    """Wraps one ``Monitor``: subscriptions push samples, a timer runs the cycle and publishes."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        overrides = monitor_overrides({n: p.value for n, p in self._parameter_overrides.items()})
        # ParameterError / UserError → caller: one line, exit 2
        self._values: dict[str, Value] = validate(_with_profile(overrides))
        declare_all(self, self._values)
        self._lock = threading.Lock()  # monitor + parameters (the CAN sink and the executor may differ)
        self._queue: deque[Sample] = deque()
        self._in_counts = ros_io.InputCounts()
        self.monitor = Monitor(self._values)
        self._last_t: float | None = None
        self._last: CycleResult | None = None
        self._last_key: tuple | None = None
        self._cycle_error = ""  # the last failure of Monitor.cycle (a bug), for /diagnostics
        self._cycles_failed = 0  # since start
        self._failed_unreported = 0  # since the last /diagnostics: any → that message is ERROR
        self._t_failure_said = -math.inf  # steady s: a failure is logged and reported at once ≤ 1/DIAG_PERIOD
        self._joints = self._joint_index()
        self._imu = ros_io.ImuReader(bool(self._values["imu.use_acceleration"]))

        self._pub = {name: self.create_publisher(Bool if name == "skid_risk" else Float64, name, 10,
                                                 event_callbacks=no_pub_event_callbacks())
                     for name in ros_io.OUTPUT_TOPICS}
        self._pub_float = [(name, self._pub[name], Float64()) for name in FLOAT_OUTPUTS]
        self._risk_msg = Bool()
        self._diag_pub = self.create_publisher(DiagnosticArray, ros_io.DIAGNOSTICS_TOPIC, 10)

        self._can: Any = None
        self._polled: list[PolledSubscription] = []
        self._t_read = 0.0
        if self._values["can.interface"]:
            self._can = self._make_can_input()
        else:
            self._subscribe()

        self._cycle_timer = self.create_timer(1.0 / float(self._values["rate_hz"]),
                                              timer_callback(self._on_cycle, self))
        self._diag_timer = self.create_timer(DIAG_PERIOD, timer_callback(self._publish_diagnostics, self),
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_pre_set_parameters_callback(self._coerce_params)
        self.add_on_set_parameters_callback(self._check_params)
        self.add_post_set_parameters_callback(self._apply_params)
        source = f"CAN {self._values['can.interface']}" if self._can else "topics"
        self.get_logger().info(f"monitoring at {self._values['rate_hz']:g} Hz from {source}")

    # ---- inputs -------------------------------------------------------------------------------
    def _subscribe(self) -> None:
        """Input subscriptions. They are read once per cycle (``PolledSubscription``): no executor
        wake-up per message, which keeps 1 kHz inputs cheap; plain callbacks if that is unavailable."""
        base = qos_profile_sensor_data if self._values["qos.inputs"] == "sensor_data" else QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)
        qos = QoSProfile(depth=INPUT_DEPTH, reliability=base.reliability, durability=base.durability,
                         history=HistoryPolicy.KEEP_LAST)
        # Every input is taken serialized and decoded by bag.fastcdr (the fields ros_io reads), rclpy
        # as the fallback: bytes that neither can read are counted (`undecodable`), not lost in a typed take.
        inputs = [(JointState, "wheel_speeds", self._on_wheels, decode_joint_state),
                  (Imu, "imu", self._on_imu, decode_imu),
                  (Float64, "steering_angle", self._on_steering, decode_float64),
                  (Float64, "road_friction", self._on_friction, decode_float64)]
        try:
            self._polled = [PolledSubscription(self, t, name, qos, cb, decode, self._undecodable(name))
                            for t, name, cb, decode in inputs]
        except Exception as exc:  # a future rclpy without this internal API: callbacks
            self.get_logger().warning(f"polled subscriptions unavailable ({exc!r}); using callbacks")
            self._polled = []
            for t, name, cb, _ in inputs:
                self.create_subscription(t, name, cb, qos, event_callbacks=no_sub_event_callbacks())

    def _undecodable(self, topic: str) -> Any:
        """Counts a message on ``topic`` that could not be deserialized (it is dropped)."""
        def count() -> None:
            self._in_counts.add(topic, "received")
            self._in_counts.add(topic, "undecodable")
        return count

    def _make_can_input(self) -> Any:
        try:
            from skid_monitor.can.live import CanInput
        except ImportError as exc:
            raise UserError(f"can.interface is set but CAN input is not available: {exc}") from None
        return CanInput(dict(self._values), sink=self._enqueue, log=self._can_log)

    def _can_log(self, message: str, *_: Any) -> None:
        if self.context.ok():  # not after shutdown (rosout is gone then)
            self.get_logger().info(message)

    def _joint_index(self) -> ros_io.WheelJointIndex:
        v = self._values
        return ros_io.WheelJointIndex(v["joints.fl"], v["joints.fr"], v["joints.rl"], v["joints.rr"])

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _receive_time(self) -> float:
        """Stamp of a message without one: the cycle that reads it (polled) or the callback's time."""
        return self._t_read if self._polled else self._now()

    def _stamp(self, header: Any) -> float:
        t = ros_io.stamp_seconds(header)
        return self._receive_time() if t is None else t

    def _enqueue(self, sample: Sample, topic: str = "can") -> None:
        """Hand one sample to the next cycle; thread-safe (deque.append), callable from the CAN thread."""
        if len(self._queue) >= MAX_QUEUE:
            self._in_counts.add(topic, "dropped_queue_full")
            return
        self._queue.append(sample)

    def _on_wheels(self, msg: JointState) -> None:
        self._in_counts.add("wheel_speeds", "received")
        s = ros_io.wheel_speeds(msg, self._stamp(msg.header), self._joints)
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
        self._enqueue(ros_io.steering(msg, self._receive_time()), "steering_angle")

    def _on_friction(self, msg: Float64) -> None:
        self._in_counts.add("road_friction", "received")
        self._enqueue(ros_io.road_friction(msg, self._receive_time()), "road_friction")

    # ---- cycle ----------------------------------------------------------------------------------
    def _on_cycle(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:
            return  # use_sim_time and no /clock yet
        t = now_ns * 1e-9
        with self._lock:
            if self._last_t is not None and t <= self._last_t:
                if t == self._last_t:
                    return  # the clock has not advanced (sim time paused or the timer caught up)
                # the monitor restarts its filter itself when the jump exceeds estimator.time_jump_back
                self.get_logger().warning(f"time jumped back from {self._last_t:.3f} s to {t:.3f} s")
            self._last_t = t
            self._t_read = t
            for sub in self._polled:
                sub.drain()
            queue, push = self._queue, self.monitor.push
            while queue:
                push(queue.popleft())
            try:
                r = self.monitor.cycle(t)
            except Exception as exc:  # a bug must not take the node down silently: ERROR diagnostics
                now = time.monotonic()
                first = now - self._t_failure_said >= DIAG_PERIOD
                if first:
                    self._t_failure_said = now
                self._cycle_error = f"monitor cycle failed: {exc!r}"
                self._cycles_failed += 1
                self._failed_unreported += 1
                self._risk_msg.data = False
                self._pub["skid_risk"].publish(self._risk_msg)
                failed = True
            else:
                failed = False
        if failed:
            if first:  # at most once per diagnostics period: the log and /diagnostics at once
                self.get_logger().error(self._cycle_error)
                self._publish_diagnostics()
            return
        self._publish(r)

    def _publish(self, r: CycleResult) -> None:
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
        st = DiagnosticStatus(name=ros_io.DIAGNOSTIC_NAME, hardware_id=ros_io.HARDWARE_ID)
        r = self._last
        values: list[tuple[str, str]] = []
        if self._failed_unreported:  # even when the cycles in between succeeded
            level = Level.ERROR
            message = f"{self._failed_unreported} cycle(s) failed since the last report; last: {self._cycle_error}"
        elif r is None:
            level = Level.STALE
            message = "waiting for /clock (use_sim_time)" if self._last_t is None else "no cycle yet"
        else:
            level, message = Level(r.level), ros_io.diagnostic_message(r)
            values = ros_io.diagnostic_values(r)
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
    def _coerce_params(self, params: list[Parameter]) -> list[Parameter]:
        """``ros2 param set skid_monitor phi 1`` sends an integer: make it the declared double."""
        out = []
        for p in params:
            v = coerce(p.name, p.value)
            out.append(p if v is p.value else Parameter(p.name, Parameter.Type.DOUBLE, v))
        return out

    def _changes(self, params: list[Parameter]) -> dict[str, Any]:
        return {p.name: p.value for p in params if not is_ros_own(p.name)}

    def _check_params(self, params: list[Parameter]) -> SetParametersResult:
        """Refuses what ``params.validate`` refuses; read-only ones (can.*, qos.inputs) rclpy has
        refused already, from their descriptors."""
        changes = self._changes(params)
        try:
            validate(changes, self._values)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_params(self, params: list[Parameter]) -> None:
        changes = self._changes(params)
        if not changes:
            return
        with self._lock:
            old_rate = self._values["rate_hz"]
            self._values = validate(changes, self._values)
            self.monitor.set_params(self._values)
            self._joints = self._joint_index()
            self._imu.use_acceleration = bool(self._values["imu.use_acceleration"])
        if self._values["rate_hz"] != old_rate:  # same timer, new period (from now)
            self._cycle_timer.timer_period_ns = round(1e9 / float(self._values["rate_hz"]))
            self._cycle_timer.reset()
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    # ---- life cycle -----------------------------------------------------------------------------
    def start(self) -> None:
        """Start what runs outside the executor (the CAN reader thread)."""
        if self._can is not None:
            self._can.start()

    def stop(self) -> None:
        if self._can is not None:
            self._can.stop()
        for sub in self._polled:
            sub.destroy()
        self._polled = []


EXECUTORS = ("events", "single", "multi")  # SKID_MONITOR_EXECUTOR; the first is the default


def make_executor(kind: str | None = None) -> Any:
    """The executor that spins the node: ``kind``, else env SKID_MONITOR_EXECUTOR, else ``events``.

    - ``events``: rclpy's EventsExecutor (``rclpy.experimental``, C++). Timers, services and
      /clock are dispatched from C++, with no wait set rebuilt in Python per wake-up: half the CPU
      of ``single`` at 100 Hz (bench/node.py). Spin it with ``spin`` below. Where rclpy has no
      EventsExecutor, ``single`` (with a warning).
    - ``single`` (and any other value): SingleThreadedExecutor, the reference.
    - ``multi``: MultiThreadedExecutor(2); the inputs are polled once per cycle, so the executor only
      wakes for the cycle timer, the 1 Hz diagnostics and parameter services: it brings nothing.
    """
    kind = kind or os.environ.get("SKID_MONITOR_EXECUTOR") or EXECUTORS[0]
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=2)
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError as exc:
            print(f"{NODE_NAME}: warning: EventsExecutor unavailable ({exc}); using single", file=sys.stderr)
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


def spin(executor: Any) -> None:
    """Spin ``executor`` until the context is shut down (SIGINT, SIGTERM).

    A Python executor: its ``spin()``. The EventsExecutor: its own ``spin()`` does not return on
    SIGINT/SIGTERM (it keeps spinning on the dead context), and a KeyboardInterrupt raised inside a
    callback it runs would be logged as a fatal callback error. So it spins in a thread, in steps of
    at most 1 s until its context is shut down, while this thread — the one Python runs signal
    handlers in — waits: SIGINT raises KeyboardInterrupt here, as ``rclpy.spin`` does; SIGTERM
    returns. rclpy's signal handlers shut the context down, which wakes the executor at once.
    """
    if isinstance(executor, Executor):
        executor.spin()
        return
    failed: list[BaseException] = []
    done = threading.Event()

    def run() -> None:
        never = executor.create_future()
        try:
            while executor.context.ok():
                executor.spin_until_future_complete(never, timeout_sec=1.0)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # handed to the caller, below
            failed.append(exc)
        finally:
            done.set()

    thread = threading.Thread(target=run, name="executor")
    thread.start()
    # Wait on an Event, not thread.join(): in Python 3.11 a KeyboardInterrupt that interrupts join()
    # marks the still running thread as stopped, and the process would exit under its feet.
    try:
        done.wait()
    finally:
        if not done.is_set():  # KeyboardInterrupt (SIGINT): the thread ends with the context
            executor.context.try_shutdown()  # already done by rclpy's signal handler, if installed
            done.wait()
        thread.join()
    if failed:
        raise failed[0]


def _fail(message: str) -> int:
    print(f"{NODE_NAME}: error: {message}", file=sys.stderr)
    return 2


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run skid_monitor node``; returns the exit status (0 on SIGINT/SIGTERM)."""
    argv = list(sys.argv if args is None else args)
    try:
        check_domain_id()
        check_params_files(argv)
    except UserError as exc:
        return _fail(str(exc))
    try:
        rclpy.init(args=argv)  # installs the SIGINT and SIGTERM handlers: both shut the context down
    except Exception as exc:  # RCLError: unparsable arguments or parameter file
        return _fail(f"cannot start: {_first_line(exc)}")
    node: SkidMonitorNode | None = None
    executor: Any = None
    status = 0
    try:
        node = SkidMonitorNode()
        executor = make_executor()
        executor.add_node(node)
        node.start()
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except UserError as exc:
        status = _fail(str(exc))
    except Exception as exc:
        if type(exc).__name__ != "RCLError":
            raise
        if node is None or rclpy.ok():
            status = _fail(f"cannot start: {_first_line(exc)}")
        # else: SIGINT/SIGTERM shut the context down while a callback was publishing: a clean stop
    finally:
        if executor is not None:
            executor.shutdown()  # stop the executor before the node it runs goes
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def _first_line(exc: BaseException) -> str:
    """The first line of an rcl error without its source locations (", at /project/src/x.c:800")."""
    text = re.sub(r",? at /\S+:\d+", "", str(exc)).strip()
    return text.splitlines()[0] if text else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
