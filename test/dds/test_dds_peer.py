"""test/conftest.py's DDS fixtures: an exception in a ``DdsPeer``'s spin thread (here a subscription
callback of the test's) fails the test at the next wait, at once, instead of showing as a timeout
later; the test's domains are its own while it runs."""

from __future__ import annotations

import time

import pytest
from conftest import PeerError


def test_a_failing_callback_raises_at_the_next_wait_and_at_close(dds_peer, ros_domain):
    from std_msgs.msg import Float64

    peer = dds_peer(ros_domain)
    rec = peer.subscribe(Float64, "/chatter")

    def broken(msg: Float64) -> None:
        raise ValueError(f"callback broke on {msg.data}")

    peer.node.create_subscription(Float64, "/chatter", broken, 10)
    pub = peer.publisher(Float64, "/chatter")
    assert peer.wait_matched([pub])
    t0 = time.monotonic()
    pub.publish(Float64(data=1.5))
    with pytest.raises(PeerError, match=r"the spin thread raised ValueError: callback broke on 1.5"):
        rec.wait_count(1000, timeout=30)
    assert time.monotonic() - t0 < 10  # at once, not after the wait's timeout
    with pytest.raises(PeerError, match="callback broke"):
        peer.wait_matched([pub])
    with pytest.raises(PeerError, match="callback broke"):
        peer.close()


def test_a_quiet_peer_closes_cleanly(dds_peer, ros_domain):
    from std_msgs.msg import Float64

    peer = dds_peer(ros_domain)
    rec = peer.subscribe(Float64, "/chatter")
    pub = peer.publisher(Float64, "/chatter")
    assert peer.wait_matched([pub, rec])
    pub.publish(Float64(data=2.0))
    assert rec.wait_count(1, timeout=10) and rec.msgs[0].data == 2.0
    peer.close()  # the shutdown's ExternalShutdownException is no error
    assert peer.error is None


def test_a_tests_domains_are_distinct_and_held_while_it_runs(ros_domain, ros_domains):
    """``ros_domain`` and ``ros_domains(n)``: distinct ids, each locked (as for any other process) until
    the test's teardown."""
    import fcntl
    import os

    from dds_domains import LOCK_DIR

    ids = [ros_domain, *ros_domains(2)]
    assert len(set(ids)) == 3
    for domain in ids:
        fd = os.open(LOCK_DIR / f"{domain}.lock", os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
