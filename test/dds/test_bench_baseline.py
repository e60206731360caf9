"""``benchmarks/node.py``'s baseline of the node's CPU: the bare rclpy node subscribes to what the node
subscribes to (the same topics, types and QoS), so their CPU shares compare the same traffic."""

from __future__ import annotations

import time

import pytest

from benchmarks import node as bench

pytestmark = pytest.mark.dds

NODE, BARE = "skid_monitor", "skid_bench_bare"
INPUTS = {"/wheel_speeds", "/imu", "/steering_angle", "/road_friction", "/vehicle_speed"}  # docs/INTERFACE.md


def test_the_bare_baseline_has_the_nodes_subscriptions(start_node, dds_peer, ros_domain):
    node = start_node(ros_domain)
    bare = bench.start_bare_node(100.0, ros_domain, bench.node_subscriptions())
    try:
        g = dds_peer(ros_domain).node

        def subscriptions(name: str) -> dict[str, tuple]:
            out = {}
            for topic, _ in g.get_topic_names_and_types():
                for info in g.get_subscriptions_info_by_topic(topic):
                    if info.node_name == name:
                        q = info.qos_profile
                        out[topic] = (info.topic_type, q.reliability, q.durability)
            return out

        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            ours, theirs = subscriptions(NODE), subscriptions(BARE)
            if set(ours) >= INPUTS and set(theirs) >= INPUTS:
                break
            time.sleep(0.2)
        assert bare.poll() is None, "the bare node exited"
        inputs = {t: v for t, v in ours.items() if t != "/parameter_events"}
        assert set(inputs) >= INPUTS, node.stderr()
        assert {t: v for t, v in theirs.items() if t != "/parameter_events"} == inputs
    finally:
        bench.stop_process(bare)
