"""Samples → CAN frames through a signal map and its DBC (cantools encode): the inverse of the
decoder, for tests, benchmarks and virtual-bus demos. Frames carry the sample's own timestamp.

A message is sent whenever a sample of its first mapped input arrives, with the latest value of
every other input mapped into the same message (0 until known). Signals of a message that the map does not
use are sent as 0; without VehicleSpeed samples the speed signal is the mean wheel speed.
Several signals feeding one input (coarse + fine) are filled coarse first.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from skid_monitor.can.decoder import EXT_FLAG, Decoder
from skid_monitor.can.signal_map import SignalMap
from skid_monitor.core.samples import Acceleration, Sample, Steering, VehicleSpeed, WheelSpeeds, YawRate


def _sample_inputs(s: Sample, steer_input: str) -> dict[str, float]:
    if isinstance(s, WheelSpeeds):
        return {"wheel_fl": s.fl, "wheel_fr": s.fr, "wheel_rl": s.rl, "wheel_rr": s.rr}
    if isinstance(s, YawRate):
        return {"yaw_rate": s.r}
    if isinstance(s, Steering):
        return {steer_input: s.angle}
    if isinstance(s, Acceleration):
        return {"accel_x": s.ax, "accel_y": s.ay}
    if isinstance(s, VehicleSpeed):
        return {"speed": s.v}
    return {}


class Encoder:
    """Encodes samples into frames of the mapped messages (``params`` as for the Decoder)."""

    def __init__(self, db: Any, smap: SignalMap, params: Mapping[str, Any]) -> None:
        self.dec = Decoder(db, smap, params)  # same resolution of messages, units and factors
        self.steer_input = "steering_wheel_angle" if "steering_wheel_angle" in smap.inputs() else "steering_angle"
        ratio = float(params.get("steering_ratio", 1.0))
        # The monitor divides a steering-wheel angle by steering_ratio: a road-wheel Steering
        # sample (ratio 1, e.g. from the simulator) is encoded as road-wheel × ratio.
        self.steer_scale = ratio if self.steer_input == "steering_wheel_angle" else 1.0
        self.values: dict[str, float] = {}
        self.radius = float(params.get("vehicle.wheel_radius", 0.29))
        self.speed_seen = False
        self.by_input: dict[str, list[int]] = {}
        for key, plan in self.dec.plans.items():
            for inp in plan.inputs:
                self.by_input.setdefault(inp, []).append(key)

    def _data(self, key: int) -> bytes:
        plan = self.dec.plans[key]
        sig_values: dict[str, float] = {s.name: 0 for s in plan.message.signals}
        for inp in plan.inputs:
            fields = sorted((f for f in plan.fields if f.input == inp), key=lambda f: -abs(f.scale * f.k))
            rest = self.values.get(inp, 0.0) - plan.bias[inp]  # SI
            for f in fields:
                lo = -(f.full >> 1) if f.signbit else 0
                hi = (f.full >> 1) - 1 if f.signbit else f.full - 1
                phys = rest / f.k
                raw = round((phys - f.offset) / f.scale)
                raw = min(max(raw, lo), hi)
                value = raw * f.scale + f.offset
                sig_values[f.signal] = value
                rest -= value * f.k
        return plan.message.encode(sig_values, scaling=True, padding=False, strict=False)

    def encode(self, s: Sample) -> list[Any]:
        """The frames (python-can Messages) that carry sample ``s``."""
        import can

        vals = _sample_inputs(s, self.steer_input)
        if self.steer_input in vals:
            vals[self.steer_input] *= self.steer_scale
        if isinstance(s, VehicleSpeed):
            self.speed_seen = True
        elif isinstance(s, WheelSpeeds) and not self.speed_seen and "speed" in self.by_input:
            # no speed samples: the car's own speed signal is the mean wheel speed (as ABS computes it)
            w = [x for x in (s.fl, s.fr, s.rl, s.rr) if math.isfinite(x)]
            if w:
                self.values["speed"] = sum(w) / len(w) * self.radius
        keys: list[int] = []
        for inp, v in vals.items():
            if inp in self.by_input and math.isfinite(v):
                self.values[inp] = v
                for k in self.by_input[inp]:
                    # a message is sent at the rate of its first input (as an ECU sends at its own
                    # period); the other inputs in it only update their latest value
                    if k not in keys and self.dec.plans[k].inputs[0] == inp:
                        keys.append(k)
        return [can.Message(timestamp=s.t, arbitration_id=k & 0x1FFFFFFF, is_extended_id=bool(k & EXT_FLAG),
                            data=self._data(k), dlc=self.dec.plans[k].length, channel="can0")
                for k in keys]


def encode_samples(samples: Iterable[Sample], db: Any, smap: SignalMap, params: Mapping[str, Any],
                   t0: float = 0.0) -> list[Any]:
    """All frames of a drive, time-ordered, timestamps shifted by ``t0`` s."""
    enc = Encoder(db, smap, params)
    out = []
    for s in samples:
        for m in enc.encode(s):
            m.timestamp += t0
            out.append(m)
    return out


def other_traffic(db: Any, exclude: Iterable[int], t_start: float, t_end: float, rate: float,
                  seed: int = 0) -> Iterator[Any]:
    """Unrelated frames at ``rate`` frames/s in total: random payloads of the DBC's other messages
    plus ids the DBC does not know, evenly spread."""
    import can

    rng = random.Random(seed)
    skip = set(exclude)
    msgs = [m for m in db.messages if m.frame_id not in skip and not m.is_extended_frame]
    ids = [(m.frame_id, m.length) for m in msgs] + [(0x7A0 + i, 8) for i in range(8)]
    n = int((t_end - t_start) * rate)
    for i in range(n):
        fid, length = ids[i % len(ids)]
        yield can.Message(timestamp=t_start + i / rate, arbitration_id=fid, is_extended_id=False,
                          data=bytes(rng.getrandbits(8) for _ in range(length)), dlc=length, channel="can0")


def merge_by_time(*streams: Iterable[Any]) -> list[Any]:
    """Frames of several streams in timestamp order (stable)."""
    import heapq

    return list(heapq.merge(*streams, key=lambda m: m.timestamp))


def feed_bus(frames: Iterable[Any], channel: str, interface: str = "virtual", realtime: bool = False,
             restamp: bool = True) -> int:
    """Send frames on a bus (e.g. python-can ``virtual`` channel, or vcan0); returns how many were sent.

    ``realtime``: keep the frames' spacing; ``restamp``: stamp them with the host time when sent (a
    live bus gives host-time stamps).
    """
    import time

    import can

    n = 0
    with can.Bus(interface=interface, channel=channel, receive_own_messages=False) as bus:
        start = time.time()
        first = None
        for m in frames:
            if first is None:
                first = m.timestamp
            if realtime:
                delay = (m.timestamp - first) - (time.time() - start)
                if delay > 0:
                    time.sleep(delay)
            msg = can.Message(timestamp=time.time() if restamp else m.timestamp, arbitration_id=m.arbitration_id,
                              is_extended_id=m.is_extended_id, data=m.data, dlc=m.dlc,
                              is_remote_frame=m.is_remote_frame, is_error_frame=m.is_error_frame)
            bus.send(msg)
            n += 1
    return n
