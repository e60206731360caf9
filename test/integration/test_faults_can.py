"""Fault: the CAN interface vanishes under a running CanInput and comes back (python-can ``virtual``).

The live path of the node without ROS: frames of a simulated steady bend (BMW E9x profile, rear
drive) are sent in real time on a virtual bus; ``CanInput`` decodes them into a queue; the Monitor
cycles on host time, as the node's timer does. Once the monitor is OK, the bus is shut down
underneath the reader: the Monitor must go STALE naming the CAN-fed inputs with the flag false,
``CanInput.status()`` must say ERROR, and after the reopen both must return to OK.

No wall-clock window is asserted: each phase waits for its event (a generous deadline only guards
against a hang), and every cycle's stale inputs are checked against the stamps of the samples the
monitor was given by then (the documented rule: an input silent for ``input_timeout`` is stale), so
a loaded machine that runs fewer cycles, or later, still tests the same thing.
"""

from __future__ import annotations

import math
import threading
import time
import uuid
from collections import deque

import can
import pytest

from skid_monitor.can import live
from skid_monitor.core.result import Level, Status
from skid_monitor.sim import simulator as sim


def test_can_bus_vanishes_and_returns():
    from skid_monitor.core.monitor import Monitor
    from skid_monitor.core.samples import CHANNEL_NAMES
    from skid_monitor.sim.can_drive import simulated_drive

    setup, _run, frames = simulated_drive("bmw_e9x", seed=4, scenario=sim.standard_steady_bend())
    ch = f"skid_fault_{uuid.uuid4().hex}"
    params = {**setup.params, "can.interface": "virtual", "can.channel": ch, "can.profile": "bmw_e9x"}
    queue: deque = deque()
    lines: list[str] = []
    backoff = (1.0, 2.0)  # s: the reader's first retry after the failure, the longest wait between retries
    inp = live.CanInput(params, queue.append, log=lines.append, backoff=backoff)
    monitor = Monitor(setup.params)
    timeout = float(monitor.params["input_timeout"])  # s
    margin = 0.05  # s either side of the stale threshold where a cycle is not judged (stamp rounding)
    stop = threading.Event()
    t_first = frames[0].timestamp
    held = [m for m in frames if m.timestamp - t_first >= 2.0]  # the bend held steady (steering ramp done)

    def feeder() -> None:
        """Send the drive in real time, stamped with the host clock (as a live bus does), then its steady
        part again and again until stopped."""
        with can.Bus(interface="virtual", channel=ch, receive_own_messages=False) as bus:
            part, start = frames, time.time()
            while not stop.is_set():
                t0 = part[0].timestamp
                for m in part:
                    if stop.is_set():
                        return
                    delay = (m.timestamp - t0) - (time.time() - start)
                    if delay > 0:
                        time.sleep(delay)
                    bus.send(can.Message(timestamp=time.time(), arbitration_id=m.arbitration_id,
                                         is_extended_id=m.is_extended_id, data=m.data, dlc=m.dlc))
                part, start = held, time.time() + 0.01

    newest: dict[str, float] = {}  # channel name → the newest stamp given to the monitor
    log: list[tuple[float, object, tuple, dict]] = []  # (cycle time, CycleResult, CanInput status, newest)

    def step():
        while queue:
            s = queue.popleft()
            monitor.push(s)
            name = CHANNEL_NAMES[s.channel]
            newest[name] = max(newest.get(name, -math.inf), s.t)
        t = time.time()
        r = monitor.cycle(t)
        st = inp.status()[:2]
        log.append((t, r, st, dict(newest)))
        time.sleep(0.01)
        return r, st

    def run_until(done, limit: float, what: str) -> None:
        """Cycle until ``done(r, st)``; ``limit`` s is a hang guard, not a measurement."""
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            if done(*step()):
                return
        pytest.fail(f"{what}: not within {limit:g} s; CAN log {lines}; last {log[-1][1:3] if log else None}")

    def ok(r, st) -> bool:
        return r.status == Status.OK and not r.stale and st[0] == Level.OK

    def ok_for(n: int):
        seen = [0]

        def done(r, st) -> bool:
            seen[0] = seen[0] + 1 if ok(r, st) else 0
            return seen[0] >= n
        return done

    inp.start()
    th = threading.Thread(target=feeder, daemon=True)
    try:
        run_until(lambda r, st: inp._bus is not None, 20.0, "the bus opens")
        th.start()
        run_until(ok_for(20), 30.0, "the monitor OK on the CAN inputs for 20 cycles")
        i_vanish = len(log)
        inp._bus._bus.shutdown()  # the interface disappears under the reader
        run_until(lambda r, st: st[0] == Level.ERROR, 10.0, "CAN status ERROR after the shutdown")
        assert "CAN receive failed" in log[-1][2][1], log[-1][2]
        run_until(lambda r, st: {"wheel_speeds", "yaw_rate", "steering_angle"} <= set(r.stale), timeout + 10.0,
                  "the CAN-fed inputs stale without the bus")
        i_stale = len(log) - 1
        run_until(lambda r, st: inp.reconnects >= 1 and st[0] == Level.OK, backoff[1] + 20.0, "the bus reopened")
        run_until(ok_for(30), 30.0, "the monitor OK again for 30 cycles")
    finally:
        stop.set()
        th.join(5)
        inp.stop()
    # while the bus is gone: blind, the flag down, every CAN-fed required input named, CAN status ERROR
    _, r, st, _ = log[i_stale]
    assert r.status == Status.STALE and r.level == Level.STALE and not r.skid_risk
    assert st[0] == Level.ERROR and "CAN receive failed" in st[1]
    # every cycle: an input is stale exactly when its newest sample is older than input_timeout
    required = ["wheel_speeds", "yaw_rate", "steering_angle"] + (["acceleration"] if "acceleration" in newest else [])
    judged = 0
    for t, r, _st, last in log:
        for name in required:
            age = t - last.get(name, -math.inf)
            if name == "wheel_speeds" and t - last.get("vehicle_speed", -math.inf) <= timeout - margin:
                continue  # a fresh vehicle speed stands in for the wheels (speed_only)
            if age > timeout + margin:
                assert name in r.stale and r.level == Level.STALE and not r.skid_risk, (name, age, r)
                judged += 1
            elif age < timeout - margin and name in last:
                assert name not in r.stale, (name, age, r)
    assert judged >= 3  # the gap was judged
    assert all(not r.skid_risk for _, r, _, _ in log[i_vanish:i_stale + 1] if r.stale)
    assert inp.bus_errors >= 1 and inp.reconnects >= 1
    assert any("reopening" in line for line in lines) and sum("open (listen only)" in line for line in lines) >= 2
