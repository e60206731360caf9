"""An output subscribed to while the node runs gets every cycle's message from then on, and one
whose subscriber leaves stops without disturbing the others (the node publishes only to topics a
subscription matches: ``ros.outputs``).

One node, ``use_sim_time`` (``lockstep``): the test publishes the inputs of tick k + LEAD, then
/clock = t_k, and waits for that cycle's ``skid_state``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from lockstep import LEAD, STAMPED_STEERING, SimClock, StraightDrive, assert_one_state_per_tick, reliable

pytestmark = pytest.mark.dds

K0 = 100_000  # first tick: t = 1000 s
TICK_NS = 1_000_000_000 // 100


def _params(path: Path) -> Path:
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"use_sim_time": True, **STAMPED_STEERING}}}))
    return path


def test_a_late_subscriber_gets_every_cycle_from_then_on(start_node, dds_peer, ros_domain, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64

    node = start_node(ros_domain, ["--params-file", str(_params(tmp_path / "p.yaml"))])
    peer = dds_peer(ros_domain)
    drive = StraightDrive(peer)
    state = peer.subscribe(DiagnosticArray, "skid_state", reliable())
    clock = SimClock(peer, [state])
    assert peer.wait_matched([*drive.pubs.values(), clock.pub, state]), node.stderr()
    k0 = K0
    for k in range(k0, k0 + LEAD):
        drive.send(k * TICK_NS)
    drive.delivered()

    def run(n: int) -> None:
        nonlocal k0
        for k in range(k0, k0 + n):
            drive.send((k + LEAD) * TICK_NS)
            clock.tick(k * TICK_NS)
        k0 += n

    run(20)  # nobody reads epsilon_z yet
    eps = peer.subscribe(Float64, "epsilon_z", reliable())
    assert peer.wait_matched([eps]), node.stderr()
    run(30)
    values = [float({kv.key: kv.value for kv in m.status[0].values}["epsilon_z"]) for m in state.msgs]

    def every_cycle_since_the_first(msgs: list) -> bool:
        got = [m.data for m in msgs]
        return len(got) >= 20 and got == values[len(values) - len(got):]

    # the node's writer matches the late reader within a few cycles; from then on, each cycle's value
    assert eps.wait_for(every_cycle_since_the_first, timeout=5), (len(eps.msgs), node.stderr())
    # the subscriber leaves: the other outputs go on, one skid_state per cycle
    peer.node.destroy_subscription(eps.subscription)
    run(10)
    assert_one_state_per_tick(state, clock.ticks)
