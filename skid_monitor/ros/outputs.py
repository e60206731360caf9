"""The node's per-cycle output publishers: what ``skid_monitor.io.outputs`` decides, sent as CDR bytes.

Every message of a cycle carries, or is sent at, the cycle's time (the ``t`` of ``Monitor.cycle``,
node clock). The bytes are packed by ``io.outputs`` (the output bag packs the same ones) and
published serialized (``Publisher.publish(bytes)``): no rclpy message conversion per cycle. A topic
that no subscription matches is not published to: its publisher is volatile (durability cannot be
overridden), so DDS would drop the message anyway, and the publish costs ~10 µs of the cycle.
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
from skid_monitor.io import messages, outputs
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

        types = {"skid_risk": Bool, **dict.fromkeys(outputs.FLOAT_OUTPUTS, Float64), "skid_state": DiagnosticArray,
                 "velocity_estimate": TwistStamped}
        self.publishers = {topic: pub(msg_type, topic) for topic, msg_type in types.items()}
        self.state_name, self.hardware_id, self.frame_id = state_name, hardware_id, frame_id

    def publish(self, r: CycleResult, t_ns: int) -> None:
        """The outputs of cycle ``r`` at ``t_ns`` (ns, node clock), as ``io.outputs.cycle_messages``
        gives them: Bool only while valid, Float64 NaN while blind, the stamped two always; to the
        topics that a subscription matches."""
        pubs = self.publishers
        for topic, data in outputs.cycle_messages(r, t_ns, self.state_name, messages.diagnostic_message(r),
                                                  self.hardware_id, self.frame_id):
            pub = pubs[topic]
            if pub.get_subscription_count():  # volatile: with no reader matched, the message would go nowhere
                pub.publish(data)
