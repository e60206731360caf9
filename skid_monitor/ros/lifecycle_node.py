"""The managed (lifecycle) node ``skid_monitor``: the plain node's machinery behind ROS 2's node life cycle.

``ros2 run skid_monitor lifecycle_node [--ros-args --params-file FILE]``, or
``python -m skid_monitor.ros.lifecycle_node``. It starts unconfigured, with nothing but the
lifecycle services (``~/change_state``, ``~/get_state``, ...) and ``~/transition_event``:

- configure: read and validate the parameters (``SkidMonitorNode._read_params``: the same rules
  and reasons as the plain node), declare them, build the monitor, the publishers (managed: they
  send only while active), the input subscriptions (read by the cycle only) or the CAN reader (not
  started), ``~/reset``. A refused value: FAILURE, one ERROR line, the node stays unconfigured.
- activate: the publishers, the cycle timer and the /diagnostics timer, the CAN reader.
- deactivate: the timers and the CAN reader stop, the publishers go silent; nothing is published.
- cleanup: every entity configure made is destroyed (back to unconfigured; the parameters stay
  declared with their current values, read again by the next configure).
- shutdown (from any state): what is running is stopped, everything released (finalized).

SIGINT/SIGTERM end it as the plain node (``ros.node.main``: exit 0). Topics, states and what is
published when: docs/INTERFACE.md, "The managed node".
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Sequence
from typing import Any

from rclpy.lifecycle import LifecycleNodeMixin, LifecyclePublisher, State, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.timer import Timer

from skid_monitor.core.params import NODE_NAME, PARAMS, validate
from skid_monitor.errors import UserError
from skid_monitor.ros import node as plain
from skid_monitor.ros.node import SkidMonitorNode
from skid_monitor.ros.params import NodeConfig, node_argv

__all__ = ["SkidMonitorLifecycleNode", "main"]

SUCCESS, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                           TransitionCallbackReturn.ERROR)
# the parameter callbacks SkidMonitorNode._setup adds, by the method that removes each
PARAM_CALLBACKS = (("remove_pre_set_parameters_callback", "_coerce_params"),
                   ("remove_on_set_parameters_callback", "_check_params"),
                   ("remove_post_set_parameters_callback", "_apply_params"))


class SkidMonitorLifecycleNode(LifecycleNodeMixin, SkidMonitorNode):
    """``SkidMonitorNode`` as a managed node: set up on configure, cycling only while active.

    Built as rclpy's ``LifecycleNode`` is (``Node.__init__``, then ``LifecycleNodeMixin.__init__``),
    skipping ``SkidMonitorNode.__init__``: its steps (``_read_params``, ``_setup``,
    ``_start_timers``) run in the transitions instead. Every publisher the node creates after
    construction is a ``LifecyclePublisher`` (enabled on activate, silent otherwise); the
    publishers rclpy makes itself (/rosout, /parameter_events) stay plain.
    """

    _managed_publishers = False  # True once constructed: create_publisher makes LifecyclePublishers

    def __init__(self, *, argv: Sequence[str] | None = None, **node_kwargs: Any) -> None:
        Node.__init__(self, NODE_NAME, **node_kwargs)
        LifecycleNodeMixin.__init__(self)
        self._argv = node_argv(argv, node_kwargs)  # for _read_params: the parameter files' sections
        self._managed_publishers = True
        self._declared = False  # our parameters, declared at the first successful configure
        self._configured = False
        self._active = False
        self._made: dict[str, list[Any]] = {}  # kind → the entities configure created
        self._cycle_timer = None
        self._running: list[Timer] = []  # the timers _start_timers made, while active
        self._can = None  # what _setup makes
        self._polled = []
        self.get_logger().info("unconfigured: waiting for the configure transition")

    def create_publisher(self, msg_type: Any, topic: str, qos_profile: QoSProfile | int,
                         **kwargs: Any) -> Any:
        """A ``LifecyclePublisher`` once the node is constructed (``Node.create_publisher`` before)."""
        if not self._managed_publishers:
            return super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        return self.create_lifecycle_publisher(msg_type, topic, qos_profile, **kwargs)

    # ---- transitions ------------------------------------------------------------------------------
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        """Read and validate the parameters, then set everything up; FAILURE (one ERROR line) for a
        refused parameter or input set-up, with whatever was made released again."""
        before = self._entities()
        try:
            self._take_params()
            self._setup()
        except UserError as exc:
            self._made = self._new_entities(before)
            self._release()
            self.get_logger().error(f"configure failed: {exc}")
            return FAILURE
        except Exception as exc:  # a bug: rclpy would swallow it; on_error releases what was made
            self._made = self._new_entities(before)
            self.get_logger().error(f"configure failed: {exc!r}")
            return ERROR
        self._made = self._new_entities(before)
        self._configured = True
        self.get_logger().info(f"configured: {self._config.rate_hz:g} Hz from {self._source()}; inactive")
        return SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        """The publishers, then the timers and the CAN reader: the cycles start."""
        ret = super().on_activate(state)  # enables the managed publishers
        if ret != SUCCESS:
            return ret
        self._start_timers()
        self._running = [self._cycle_timer, self._diag_timer] if self._cycle_timer is not None else []
        if self._can is not None:
            self._can.start()
        self._active = True
        self.get_logger().info(f"active: monitoring at {self._config.rate_hz:g} Hz from {self._source()}")
        return SUCCESS

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        """Stop the timers and the CAN reader, then silence the publishers."""
        self._stop_running()
        self.get_logger().info("inactive: cycles stopped, no outputs")
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        """Release everything configure made: back to unconfigured."""
        self._release()
        self.get_logger().info("unconfigured: released")
        return SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        """From any state: stop what runs, release everything (the node is finalized)."""
        self._stop_running()
        self._release()
        self.get_logger().info("finalized")
        return SUCCESS

    def on_error(self, state: State) -> TransitionCallbackReturn:
        """After a transition raised: release everything, back to unconfigured."""
        self._stop_running()
        self._release()
        return SUCCESS

    # ---- steps --------------------------------------------------------------------------------
    def _take_params(self) -> None:
        """The first time, the overrides (``_read_params``: validated, then declared); after a
        cleanup, the declared parameters' current values, validated again."""
        if not self._declared:
            self._read_params()
            self._declared = True
            return
        self._values = validate({spec.name: self.get_parameter(spec.name).value for spec in PARAMS})
        self._config = NodeConfig.from_params(self._values)

    def _stop_running(self) -> None:
        """The timers and the CAN reader (what ``on_activate`` started), when running."""
        timers, self._running, self._cycle_timer = self._running, [], None
        for timer in timers:
            self.destroy_timer(timer)
        if self._active and self._can is not None:
            self._can.stop()
        self._active = False

    def _release(self) -> None:
        """Destroy every entity configure made (polled inputs, CAN reader, publishers, services,
        subscriptions, timers) and remove the parameter callbacks; the parameters stay declared."""
        if any(self._made.values()):
            SkidMonitorNode.stop(self)  # the CAN reader and the polled subscriptions
            self._can = None
            for pub in self._made.get("publishers", ()):
                if isinstance(pub, LifecyclePublisher):
                    self.destroy_lifecycle_publisher(pub)
                else:
                    self.destroy_publisher(pub)
            for sub in self._made.get("subscriptions", ()):
                self.destroy_subscription(sub)
            for srv in self._made.get("services", ()):
                self.destroy_service(srv)
            for timer in self._made.get("timers", ()):
                self.destroy_timer(timer)
        self._made = {}
        for remove, callback in PARAM_CALLBACKS:  # those that were added (a failed configure: maybe none)
            method = getattr(self, remove, None)
            if method is not None:
                with contextlib.suppress(ValueError):
                    method(getattr(self, callback))
        self._configured = False

    def _entities(self) -> dict[str, set[Any]]:
        return {"publishers": set(self.publishers), "subscriptions": set(self.subscriptions),
                "services": set(self.services), "timers": set(self.timers)}

    def _new_entities(self, before: dict[str, set[Any]]) -> dict[str, list[Any]]:
        """What was created since ``before`` (``_entities()``), by kind."""
        return {kind: [e for e in now if e not in before[kind]] for kind, now in self._entities().items()}

    # ---- run_node's hooks -----------------------------------------------------------------------
    def start(self) -> None:
        """Nothing: the CAN reader starts on activate."""

    def last_report(self, why: str) -> None:
        """The plain node's last /diagnostics, while active (nothing is published otherwise)."""
        if self._active:
            super().last_report(why)

    def stop(self) -> None:
        """At process end (SIGINT/SIGTERM), in any state: stop and release what there is."""
        self._stop_running()
        self._release()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run skid_monitor lifecycle_node``: as ``ros.node.main`` (exit 0 on SIGINT/SIGTERM; 2,
    with one line, for a bad parameter file, ROS argument or ROS_DOMAIN_ID)."""
    return plain.main(args, node_class=SkidMonitorLifecycleNode)


if __name__ == "__main__":
    sys.exit(main())
