"""Live CAN input on python-can's ``virtual`` interface: samples arrive with the frames' stamps,
nothing is ever transmitted, bus failures are reported and retried.

Reusable by the node tests: ``live_params(channel)`` and ``skid_monitor.can.encode.feed_bus``.
"""

from __future__ import annotations

import time
import uuid

import can
import pytest

from skid_monitor.can.config import profile_overlay
from skid_monitor.can.encode import feed_bus
from skid_monitor.can.live import CanInput, ReadOnlyBus, SendRefusedError, open_bus
from skid_monitor.core import params as sm_params
from skid_monitor.core.result import Level
from skid_monitor.errors import UserError
from skid_monitor.sim.can_drive import simulated_drive


def live_params(channel: str, profile: str = "toyota", **extra) -> dict:
    """Validated node parameters for a CAN input on virtual channel ``channel``."""
    return sm_params.validate({**profile_overlay(profile), "can.interface": "virtual", "can.channel": channel,
                               "can.profile": profile, **extra})


def _wait(cond, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


@pytest.fixture(scope="module")
def frames():
    setup, _, fr = simulated_drive("toyota", seed=2, traffic_hz=300.0)
    dec = setup.decoder()
    n_samples = sum(len(dec.message(m) or []) for m in fr[:600])
    return fr[:600], n_samples


def test_live_input_produces_samples_and_never_transmits(frames):
    fr, n_expected = frames
    ch = f"skid_{uuid.uuid4().hex}"
    got, lines = [], []
    spy = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    inp = CanInput(live_params(ch), got.append, log=lines.append)
    inp.start()
    try:
        assert _wait(lambda: inp.status()[0] in (Level.OK, Level.WARN))
        t_before = time.time()
        sent = feed_bus(fr, ch)
        t_after = time.time()
        assert _wait(lambda: len(got) >= n_expected)
        time.sleep(0.2)
        level, msg, counts = inp.status()
        assert len(got) == n_expected and counts["samples"] == n_expected
        assert counts["frames_read"] == sent and counts["decoded"] + counts["ignored"] == sent
        assert level == Level.OK, msg
        assert all(t_before <= s.t <= t_after for s in got)  # the frames' host-time stamps
        with pytest.raises(SendRefusedError):
            inp._bus.send(can.Message(arbitration_id=0x1, data=b"\x00"))
        seen = []
        while (m := spy.recv(0.05)) is not None:
            seen.append(m)
        assert len(seen) == sent  # only the test's own frames are on the bus
        assert [m.arbitration_id for m in seen] == [m.arbitration_id for m in fr]
        time.sleep(1.2)  # silence
        assert inp.status()[0] == Level.WARN and "no frames" in inp.status()[1]
    finally:
        inp.stop()
        spy.shutdown()
    assert inp.status()[0] == Level.STALE
    assert any("listen only" in line for line in lines)


def test_read_only_bus_refuses_every_transmission():
    bus = open_bus("virtual", f"skid_{uuid.uuid4().hex}", 500000)
    try:
        assert isinstance(bus, ReadOnlyBus)
        msg = can.Message(arbitration_id=0x123, data=b"\x01")
        with pytest.raises(SendRefusedError):
            bus.send(msg)
        with pytest.raises(SendRefusedError):
            bus.send_periodic(msg, 0.1)
        with pytest.raises(SendRefusedError):
            bus._send_periodic_internal  # noqa: B018 - attribute access itself refuses
        assert bus.recv(0.01) is None
    finally:
        bus.shutdown()


def test_unavailable_interface_is_reported_and_retried_never_a_crash():
    lines = []
    inp = CanInput(live_params("can_nowhere", **{"can.interface": "socketcan"}) | {"can.channel": "nocan9"},
                   lambda s: None, log=lines.append, backoff=(0.05, 0.2))
    inp.start()
    try:
        assert _wait(lambda: inp.reconnects >= 3)
        level, msg, counts = inp.status()
        assert level == Level.ERROR and "cannot open CAN socketcan:nocan9" in msg and "retry" in msg
        assert counts["bus_errors"] >= 3
    finally:
        inp.stop()


def test_unknown_interface_type_is_refused_at_start_not_retried():
    """A bus that is missing may come back (retried above); an interface python-can does not have
    (a typo) never will."""
    with pytest.raises(UserError, match=r"^can\.interface: python-can has no interface 'socketcam' \(it has: "):
        CanInput(live_params("can_typo", **{"can.interface": "socketcam"}), lambda s: None)


def test_bus_that_vanishes_is_reopened(frames):
    fr, _ = frames
    ch = f"skid_{uuid.uuid4().hex}"
    got = []
    inp = CanInput(live_params(ch), got.append, backoff=(0.05, 0.2))
    inp.start()
    try:
        assert _wait(lambda: inp._bus is not None)
        inp._bus._bus.shutdown()  # the interface goes away under the reader
        assert _wait(lambda: inp.bus_errors >= 1 and inp._bus is not None and inp.status()[0] != Level.ERROR)
        feed_bus(fr[:200], ch)
        assert _wait(lambda: len(got) > 0)
        assert inp.reconnects >= 1
    finally:
        inp.stop()
