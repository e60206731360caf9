"""Fault: the CAN interface vanishes under a running CanInput and comes back (python-can ``virtual``).

The live path of the node without ROS: frames of a simulated steady bend (BMW E9x profile, rear
drive) are sent in real time on a virtual bus; ``CanInput`` decodes them into a queue; the Monitor
cycles at 100 Hz on host time, as the node's timer does. Two seconds in, the bus is shut down
underneath the reader: the Monitor must go STALE naming the CAN-fed inputs with the flag false,
``CanInput.status()`` must say ERROR, and after the reopen both must return to OK.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import deque

import can

from skid_monitor.can import live
from skid_monitor.core.result import Level, Status
from skid_monitor.sim import simulator as sim


def test_can_bus_vanishes_and_returns():
    from skid_monitor.can.encode import simulated_drive

    setup, _run, frames = simulated_drive("bmw_e9x", seed=4, scenario=sim.standard_steady_bend())
    ch = f"skid_fault_{uuid.uuid4().hex}"
    params = {**setup.params, "can.interface": "virtual", "can.channel": ch, "can.profile": "bmw_e9x"}
    queue: deque = deque()
    lines: list[str] = []
    inp = live.CanInput(params, queue.append, log=lines.append, backoff=(1.0, 2.0))
    from skid_monitor.core.monitor import Monitor

    monitor = Monitor(setup.params)
    stop = threading.Event()
    t_first = frames[0].timestamp

    def feeder() -> None:
        """Send the drive in real time, stamped with the host clock (as a live bus does)."""
        with can.Bus(interface="virtual", channel=ch, receive_own_messages=False) as bus:
            start = time.time()
            for m in frames:
                if stop.is_set():
                    return
                delay = (m.timestamp - t_first) - (time.time() - start)
                if delay > 0:
                    time.sleep(delay)
                bus.send(can.Message(timestamp=time.time(), arbitration_id=m.arbitration_id,
                                     is_extended_id=m.is_extended_id, data=m.data, dlc=m.dlc))

    inp.start()
    deadline = time.monotonic() + 5.0
    while inp._bus is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert inp._bus is not None, lines
    th = threading.Thread(target=feeder, daemon=True)
    log: list[tuple[float, object, tuple]] = []  # (seconds since start, CycleResult, CanInput status)
    t0 = time.time()
    th.start()
    vanished_at = None
    try:
        while (el := time.time() - t0) < 5.0:
            while queue:
                monitor.push(queue.popleft())
            r = monitor.cycle(time.time())
            log.append((el, r, inp.status()[:2]))
            if vanished_at is None and el >= 2.0:
                inp._bus._bus.shutdown()  # the interface disappears under the reader
                vanished_at = el
            time.sleep(0.01)
    finally:
        stop.set()
        th.join(5)
        inp.stop()
    assert vanished_at is not None
    before = [x for x in log if vanished_at - 0.5 <= x[0] < vanished_at]
    assert before and all(r.status == Status.OK and not r.stale for _, r, _ in before), \
        sorted({(r.status, r.stale) for _, r, _ in before})
    assert all(st[0] == Level.OK for _, _, st in before)
    # while the bus is gone (the reader retries after 1 s): stale, flag false, CAN status ERROR
    gone = [x for x in log if vanished_at + 0.4 <= x[0] < vanished_at + 0.9]
    assert gone
    for _, r, st in gone:
        assert r.status == Status.STALE and r.level == Level.STALE and not r.skid_risk
        assert {"wheel_speeds", "yaw_rate", "steering_angle"} <= set(r.stale)
        assert st[0] == Level.ERROR and "CAN receive failed" in st[1]
    # back: reopened, samples flow, the monitor is OK again
    back = [x for x in log if x[0] >= vanished_at + 2.0]
    assert back and inp.reconnects >= 1 and inp.bus_errors >= 1
    assert all(not r.stale and r.status == Status.OK for _, r, _ in back), \
        sorted({(r.status, r.stale) for _, r, _ in back})
    assert all(st[0] == Level.OK for _, _, st in back[5:])
    assert any("reopening" in line for line in lines) and sum("open (listen only)" in line for line in lines) >= 2
