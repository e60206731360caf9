"""DBC frames → monitor samples, decoding only the mapped frame ids, with exact frame accounting.

Each mapped message is precompiled: for every needed signal the bit position, length, byte order,
sign and the DBC's scale/offset are read from cantools once, and a frame is decoded with two integer
conversions and shifts (the same ``raw * scale + offset`` cantools computes; the tests check that
the physical values equal ``cantools decode_message``). The physical value is then converted to SI
and REP-103 signs by the signal map: ``si = phys · unit · factor · sign (+ bias)``, wheel speeds
÷ ``vehicle.wheel_radius``. Wheels (and a_x/a_y) that come in separate frames are combined with
the latest value of the others (``nan`` until known).

Accounting: every frame lands in exactly one of ``decoded``, ``ignored`` (id not mapped),
``rejected[reason]`` (``length``, ``undecodable``, ``range``, ``nonfinite``, ``unreadable``),
``error_frames`` or ``remote_frames``; per id as well.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from skid_monitor.can.signal_map import ACCEPTS, INPUTS, UNITS, SignalMap
from skid_monitor.core.samples import Acceleration, Sample, Steering, VehicleSpeed, WheelSpeeds, YawRate
from skid_monitor.errors import UserError

EXT_FLAG = 0x80000000  # added to the key of an extended (29-bit) frame id
NAN = math.nan
_WHEEL_INDEX = {"wheel_fl": 0, "wheel_fr": 1, "wheel_rl": 2, "wheel_rr": 3}
_ACCEL_INDEX = {"accel_x": 0, "accel_y": 1}
_OWN_SAMPLE = {"yaw_rate": YawRate, "steering_angle": Steering, "steering_wheel_angle": Steering,
               "speed": VehicleSpeed}
_TO_WHEEL, _TO_ACCEL, _TO_SAMPLE = 0, 1, 2  # where a decoded input goes (Plan.routes)


def frame_key(arbitration_id: int, is_extended: bool) -> int:
    """Dictionary key of a frame id: 11- and 29-bit ids with the same number are different."""
    return arbitration_id | EXT_FLAG if is_extended else arbitration_id


def key_name(key: int) -> str:
    """'0x0AA' for a standard id, '0x18FEF100x' for an extended one."""
    return f"0x{key & 0x1FFFFFFF:08X}x" if key & EXT_FLAG else f"0x{key:03X}"


@dataclass(slots=True)
class Accounting:
    """What happened to every frame read (see the module docstring)."""

    read: int = 0
    decoded: int = 0
    ignored: int = 0
    error_frames: int = 0
    remote_frames: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    per_id: dict[int, Counter[str]] = field(default_factory=dict)
    samples: Counter[str] = field(default_factory=Counter)  # samples produced per input channel name
    notes: list[str] = field(default_factory=list)  # e.g. 'truncated after frame 1234'

    def total_rejected(self) -> int:
        return sum(self.rejected.values())

    def balanced(self) -> bool:
        """True when every frame read is in exactly one count."""
        return self.read == (self.decoded + self.ignored + self.error_frames + self.remote_frames
                             + self.total_rejected())

    def reject(self, key: int | None, reason: str) -> None:
        self.read += 1
        self.rejected[reason] += 1
        if key is not None:
            self.per_id.setdefault(key, Counter())[f"rejected_{reason}"] += 1

    def as_dict(self) -> dict[str, Any]:
        return {
            "frames_read": self.read, "decoded": self.decoded, "ignored": self.ignored,
            "rejected": dict(sorted(self.rejected.items())), "rejected_total": self.total_rejected(),
            "error_frames": self.error_frames, "remote_frames": self.remote_frames,
            "samples": dict(sorted(self.samples.items())),
            "per_id": {key_name(k): dict(sorted(v.items())) for k, v in sorted(self.per_id.items())},
            "notes": list(self.notes),
        }

    def lines(self) -> list[str]:
        """Human-readable accounting, a few lines."""
        rej = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"
        out = [f"frames read {self.read}: decoded {self.decoded}, ignored (unmapped id) {self.ignored}, "
               f"rejected {self.total_rejected()} ({rej}), error frames {self.error_frames}, "
               f"remote frames {self.remote_frames}",
               "samples: " + (", ".join(f"{k} {v}" for k, v in sorted(self.samples.items())) or "none")]
        mapped = {k: v for k, v in self.per_id.items() if set(v) - {"ignored"}}
        for k, v in sorted(mapped.items()):
            out.append(f"  {key_name(k)}: " + ", ".join(f"{n} {c}" for n, c in sorted(v.items())))
        out.extend(self.notes)
        return out


@dataclass(slots=True)
class _Field:
    signal: str
    input: str
    big: bool
    shift: int
    mask: int
    signbit: int  # 0 for unsigned signals
    full: int
    scale: float
    offset: float
    k: float  # physical value → SI


class Plan:
    """A precompiled mapped message."""

    __slots__ = ("accel", "bias", "counts", "extract", "fallback", "fields", "inputs", "key", "length", "limits",
                 "message", "name", "need_b", "need_l", "ranges", "routes", "sample_names", "wheel")

    def __init__(self, key: int, message: Any) -> None:
        self.key = key
        self.name = message.name
        self.message = message
        self.length = int(message.length)
        self.fields: list[_Field] = []
        self.inputs: list[str] = []
        self.ranges: dict[str, tuple[float, float]] = {}
        self.bias: dict[str, float] = {}
        self.need_l = self.need_b = False
        self.fallback = bool(message.is_multiplexed())
        self.counts: Counter[str] = Counter()
        self.wheel = False
        self.accel = False
        # filled by compile() once all fields are known: the per-frame work as flat tuples
        self.extract: list[tuple[bool, int, int, int, int, float, float, float, str]] = []
        self.limits: list[tuple[str, float, float]] = []
        self.routes: list[tuple[str, int, Any]] = []
        self.sample_names: tuple[str, ...] = ()

    def compile(self) -> None:
        """The per-frame work as flat tuples (no attribute lookups per frame): the fields' extraction
        constants, the range checks, and where each input goes (a wheel slot, an accelerometer slot,
        or a sample of its own), with the names of the samples one frame produces."""
        self.extract = [(f.big, f.shift, f.mask, f.signbit, f.full, f.scale, f.offset, f.k, f.input)
                        for f in self.fields]
        self.limits = [(inp, lo, hi) for inp, (lo, hi) in self.ranges.items()]
        routes: list[tuple[str, int, Any]] = []
        names: list[str] = []
        for inp in self.inputs:
            if inp in _WHEEL_INDEX:
                routes.append((inp, _TO_WHEEL, _WHEEL_INDEX[inp]))
            elif inp in _ACCEL_INDEX:
                routes.append((inp, _TO_ACCEL, _ACCEL_INDEX[inp]))
            elif inp in _OWN_SAMPLE:
                routes.append((inp, _TO_SAMPLE, _OWN_SAMPLE[inp]))
                names.append(_OWN_SAMPLE[inp].__name__)
        if self.wheel:  # the frame's wheels and accelerations each make one combined sample
            names.append(WheelSpeeds.__name__)
        if self.accel:
            names.append(Acceleration.__name__)
        self.routes = routes
        self.sample_names = tuple(names)


def _field(sig: Any, length: int, k: float, inp: str) -> tuple[_Field, bool]:
    """Shift/mask extraction of one cantools signal; returns (field, needs the cantools fallback)."""
    n = sig.length
    big = sig.byte_order == "big_endian"
    if big:
        msb = 8 * (sig.start // 8) + (7 - sig.start % 8)  # index from the first bit of byte 0
        shift = 8 * length - (msb + n)
    else:
        shift = sig.start
    fallback = bool(sig.is_float) or shift < 0 or shift + n > 8 * length
    signbit = 1 << (n - 1) if sig.is_signed else 0
    return _Field(sig.name, inp, big, shift, (1 << n) - 1, signbit, 1 << n, sig.scale, sig.offset, k), fallback


class Decoder:
    """Decodes frames of the mapped ids into samples. ``params``: the validated monitor parameters.

    ``db``: a cantools ``Database`` or the cached :class:`~skid_monitor.can.dbc_cache.DbcLayout`
    (the same lookups; cantools is then imported only for a message it has to decode itself).
    ``fast`` False: every message through cantools' ``Message.decode`` (the reference of the
    shift/mask extraction; ``python -m benchmarks.can`` times both).
    """

    def __init__(self, db: Any, smap: SignalMap, params: Mapping[str, Any], *, fast: bool = True) -> None:
        # what cantools' Message.decode raises on a payload its layout does not fit (an unknown mux
        # value); cantools' own Error is added below when a message is decoded by cantools
        self._decode_errors: tuple[type[Exception], ...] = (ValueError, KeyError, IndexError)
        self.smap = smap
        self.acc = Accounting()
        self.plans: dict[int, Plan] = {}
        self.warnings: list[str] = []
        radius = float(params.get("vehicle.wheel_radius", 0.29))
        ratio = float(params.get("steering_ratio", 1.0))
        inputs = smap.inputs()
        if "steering_angle" in inputs and ratio != 1.0:
            raise UserError(f"the signal map feeds the road-wheel angle (steering_angle) but steering_ratio = "
                            f"{ratio:g}; set steering_ratio to 1")
        if "steering_wheel_angle" in inputs and ratio == 1.0:
            raise UserError("the signal map feeds the steering-wheel angle but steering_ratio = 1; "
                            "set the parameter steering_ratio to the car's ratio")
        for e in smap.entries:
            try:
                msg = (db.get_message_by_frame_id(e.message) if isinstance(e.message, int)
                       else db.get_message_by_name(e.message))
            except KeyError:
                raise UserError(f"signal map: message {e.message!r} is not in the DBC") from None
            try:
                sig = msg.get_signal_by_name(e.signal)
            except KeyError:
                raise UserError(f"signal map: message {msg.name} has no signal {e.signal!r}") from None
            kind, lo, hi = INPUTS[e.input]
            unit = e.unit if e.unit is not None else (sig.unit or "")
            if unit not in UNITS:
                raise UserError(f"signal map: {msg.name}.{sig.name} has unit {unit!r} in the DBC; "
                                "give 'unit' in the map")
            dim, to_si = UNITS[unit]
            if dim not in ACCEPTS[kind]:
                raise UserError(f"signal map: {msg.name}.{sig.name} in {unit} cannot feed {e.input}")
            k = to_si * e.factor * e.sign
            if kind == "wheel" and dim == "speed":
                k /= radius
            key = msg.frame_id | (EXT_FLAG if msg.is_extended_frame else 0)
            plan = self.plans.get(key)
            if plan is None:
                plan = self.plans[key] = Plan(key, msg)
            f, fb = _field(sig, plan.length, k, e.input)
            plan.fallback |= fb
            plan.fields.append(f)
            if f.big:
                plan.need_b = True
            else:
                plan.need_l = True
            if e.input not in plan.inputs:
                plan.inputs.append(e.input)
            plan.bias[e.input] = plan.bias.get(e.input, 0.0) + e.bias
            plan.ranges[e.input] = (lo if e.lo is None else e.lo, hi if e.hi is None else e.hi)
            plan.wheel |= kind == "wheel"
            plan.accel |= kind == "accel"
            if e.assumed:
                self.warnings.append(f"{msg.name}.{sig.name} → {e.input}: {e.assumed}")
        for plan in self.plans.values():
            plan.fallback |= not fast
            plan.compile()
        if any(plan.fallback for plan in self.plans.values()):
            from cantools.database.errors import Error as CantoolsError

            self._decode_errors = (CantoolsError, *self._decode_errors)
            for plan in self.plans.values():
                if plan.fallback and hasattr(plan.message, "cantools_message"):  # a cached layout (dbc_cache)
                    plan.message = plan.message.cantools_message()
        self._wheels = [NAN, NAN, NAN, NAN]
        self._accel = [NAN, NAN]

    # -- decoding -----------------------------------------------------------------------------
    def physical(self, key: int, data: bytes) -> dict[str, float]:
        """The DBC physical values (before unit conversion) of the mapped signals of one frame."""
        plan = self.plans[key]
        if plan.fallback:
            d = plan.message.decode(bytes(data), decode_choices=False)
            return {f.signal: d[f.signal] for f in plan.fields}
        xl = int.from_bytes(data, "little")
        xb = int.from_bytes(data, "big")
        out = {}
        for f in plan.fields:
            raw = ((xb if f.big else xl) >> f.shift) & f.mask
            if raw & f.signbit:
                raw -= f.full
            out[f.signal] = raw * f.scale + f.offset
        return out

    def frame(self, t: float, key: int, data: bytes | bytearray) -> list[Sample] | None:
        """Decode one data frame (``key`` from ``frame_key``); None when it is ignored or rejected."""
        plan = self.plans.get(key)
        acc = self.acc
        if plan is None:
            acc.read += 1
            acc.ignored += 1
            c = acc.per_id.get(key)
            if c is None:
                c = acc.per_id[key] = Counter()
            c["ignored"] += 1
            return None
        return self.decode(plan, t, data)

    def decode(self, plan: Plan, t: float, data: bytes | bytearray) -> list[Sample] | None:
        acc = self.acc
        if len(data) != plan.length:
            acc.reject(plan.key, "length")
            return None
        values = dict(plan.bias)
        if plan.fallback:
            try:
                d = plan.message.decode(bytes(data), decode_choices=False)
                for f in plan.fields:
                    values[f.input] += d[f.signal] * f.k
            except self._decode_errors:
                acc.reject(plan.key, "undecodable")
                return None
        else:
            xl = int.from_bytes(data, "little") if plan.need_l else 0
            xb = int.from_bytes(data, "big") if plan.need_b else 0
            for big, shift, mask, signbit, full, scale, offset, k, inp in plan.extract:
                raw = ((xb if big else xl) >> shift) & mask
                if raw & signbit:
                    raw -= full
                values[inp] += (raw * scale + offset) * k
        for inp, lo, hi in plan.limits:
            v = values[inp]
            if not lo <= v <= hi:
                acc.reject(plan.key, "range" if math.isfinite(v) and math.isfinite(t) else "nonfinite")
                return None
        if not math.isfinite(t):
            acc.reject(plan.key, "nonfinite")
            return None
        acc.read += 1
        acc.decoded += 1
        plan.counts["decoded"] += 1
        return self._samples(plan, t, values)

    def _samples(self, plan: Plan, t: float, values: dict[str, float]) -> list[Sample]:
        out: list[Sample] = []
        for inp, kind, arg in plan.routes:
            if kind == _TO_WHEEL:
                self._wheels[arg] = values[inp]
            elif kind == _TO_ACCEL:
                self._accel[arg] = values[inp]
            else:
                out.append(arg(t, values[inp]))
        if plan.wheel:
            out.append(WheelSpeeds(t, *self._wheels))
        if plan.accel:
            out.append(Acceleration(t, *self._accel))
        samples = self.acc.samples
        for name in plan.sample_names:
            samples[name] += 1
        return out

    def message(self, msg: Any) -> list[Sample] | None:
        """Decode a python-can Message (error and remote frames are counted, not decoded)."""
        acc = self.acc
        if msg.is_error_frame:
            acc.read += 1
            acc.error_frames += 1
            return None
        key = msg.arbitration_id | EXT_FLAG if msg.is_extended_id else msg.arbitration_id
        if msg.is_remote_frame:
            acc.read += 1
            acc.remote_frames += 1
            acc.per_id.setdefault(key, Counter())["remote"] += 1
            return None
        return self.frame(msg.timestamp, key, msg.data)

    def finish(self) -> Accounting:
        """Fold the per-message counters into the accounting and return it."""
        for key, plan in self.plans.items():
            if plan.counts:
                self.acc.per_id.setdefault(key, Counter()).update(plan.counts)
                plan.counts.clear()
        return self.acc
