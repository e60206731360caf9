"""SIGINT and SIGTERM (``ros2 run``'s Ctrl-C, ``ros2 launch``, systemd) stop the installed node within
2 s with exit status 0 and no traceback, on every executor, with a last /diagnostics saying so."""

from __future__ import annotations

import signal
import time

import pytest

pytestmark = pytest.mark.dds
STOP_WITHIN = 2.0  # s
STALE = 3  # diagnostic_msgs/DiagnosticStatus.STALE


@pytest.mark.parametrize("executor", ["auto", "events", "single", "multi"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_node_within_2_s_after_a_last_report(sig, executor, start_node, dds_peer, ros_domain):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node = start_node(ros_domain, env={"SKID_MONITOR_EXECUTOR": executor})
    peer = dds_peer(ros_domain)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", qos)
    state = peer.subscribe(DiagnosticArray, "/skid_state", qos)  # every cycle
    assert diag.wait_count(1, timeout=20) and state.wait_count(1, timeout=20), node.stderr()  # up and publishing
    time.sleep(0.3)
    t0 = time.monotonic()
    node.proc.send_signal(sig)
    code = node.wait(timeout=10)
    took = time.monotonic() - t0
    err = node.stderr()
    assert code == 0, err
    assert took < STOP_WITHIN, f"stopped {took:.2f} s after {sig.name}"
    assert "Traceback" not in err and "Error" not in err, err
    if executor == "auto":  # on the wall clock the default is rclpy's EventsExecutor (Kilted and Jazzy have it)
        assert "executor EventsExecutor;" in err, err
    assert diag.wait_for(lambda msgs: msgs[-1].status[0].message.startswith(f"stopped ({sig.name})"), timeout=2), \
        [m.status[0].message for m in diag.msgs[-3:]]
    assert diag.msgs[-1].status[0].level == bytes([STALE])
