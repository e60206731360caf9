"""The node's per-cycle output publishers: what ``skid_monitor.io.outputs`` decides, sent as CDR bytes.

Every message of a cycle carries, or is sent at, the cycle's time (the ``t`` of ``Monitor.cycle``,
node clock). The bytes are packed by ``io.outputs`` (the output bag packs the same ones) and
published serialized (``Publisher.publish(bytes)``): no rclpy message conversion per cycle.
QoS: reliable, depth 10, overridable through ``qos_overrides.<topic>.publisher.*``.
"""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from std_msgs.msg import Bool, Float64

from skid_monitor.core.result import CycleResult
from skid_monitor.io import outputs
from skid_monitor.ros import messages
from skid_monitor.ros.polled import no_pub_event_callbacks

__all__ = ["OUTPUT_DEPTH", "CycleOutputs", "overridable"]

OUTPUT_DEPTH = 10


def overridable() -> QoSOverridingOptions:
    """History, depth and reliability overridable by ``qos_overrides.<topic>.<entity>.<policy>``."""
    return QoSOverridingOptions.with_default_policies()


class CycleOutputs:
    """The publishers of ``skid_risk``, the five Float64 outputs, ``skid_state`` and ``velocity_estimate``."""

    def __init__(self, node: Node, state_name: str, hardware_id: str, frame_id: str) -> None:
        def pub(msg_type: Any, topic: str) -> Any:
            return node.create_publisher(msg_type, topic, OUTPUT_DEPTH, event_callbacks=no_pub_event_callbacks(),
                                         qos_overriding_options=overridable())

        self.risk = pub(Bool, "skid_risk")
        self.floats = [(name, pub(Float64, name)) for name in outputs.FLOAT_OUTPUTS]
        self.state = pub(DiagnosticArray, "skid_state")
        self.twist = pub(TwistStamped, "velocity_estimate")
        self.state_name, self.hardware_id, self.frame_id = state_name, hardware_id, frame_id

    def publish(self, r: CycleResult, t_ns: int) -> None:
        """The outputs of cycle ``r`` at ``t_ns`` (ns, node clock): Bool only while valid, Float64 NaN
        while blind, the stamped two always."""
        if outputs.is_valid(r):
            self.risk.publish(outputs.BOOL_CDR[bool(r.skid_risk)])
        f64 = outputs.float64_cdr
        for name, pub in self.floats:
            x = outputs.float_output(r, name)
            if x is not None:
                pub.publish(f64(x))
        self.state.publish(outputs.diagnostic_array_cdr(t_ns, [(
            int(r.level), self.state_name, messages.diagnostic_message(r), self.hardware_id,
            outputs.state_values(r))]))
        vx, vy, wz = outputs.velocity(r)
        self.twist.publish(outputs.twist_stamped_cdr(t_ns, self.frame_id, (vx, vy, 0.0), (0.0, 0.0, wz)))
