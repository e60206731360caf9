"""The YAML signal map: which DBC signal feeds which monitor input, with its unit, factor and sign.

A map is a mapping with a list ``signals`` (and, in a shipped profile, ``dbc``, ``params``, ``notes``)::

    signals:
      - {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_FL, input: wheel_fl, unit: km/h}
      - {message: 0x24, signal: YAW_RATE, input: yaw_rate, unit: deg/s, sign: 1}

Per entry: ``message`` (DBC name or frame id), ``signal`` (DBC signal name), ``input`` (one of
``INPUTS``), optional ``unit`` (default: the DBC signal's unit), ``factor`` (default 1; multiplies the
DBC's physical value before the unit conversion, for signals whose DBC scale is missing or wrong),
``sign`` (+1 or -1: applied so that the result follows REP-103, positive left / counter-clockwise),
``bias`` (SI, added last), ``min``/``max`` (SI plausibility range; a frame outside it is rejected) and
``assumed`` (a note: the scale or sign is not verified; the CLI prints it). Several entries of one
message that feed the same input are added (e.g. Toyota's coarse STEER_ANGLE + STEER_FRACTION).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skid_monitor.errors import UserError
from skid_monitor.io.text_files import load_yaml

# input name -> (kind, default plausibility range in SI)
INPUTS: dict[str, tuple[str, float, float]] = {
    "wheel_fl": ("wheel", -100.0, 400.0),  # rad/s after conversion (-30 … 120 m/s at r = 0.3 m)
    "wheel_fr": ("wheel", -100.0, 400.0),
    "wheel_rl": ("wheel", -100.0, 400.0),
    "wheel_rr": ("wheel", -100.0, 400.0),
    "yaw_rate": ("rate", -5.0, 5.0),  # rad/s
    "steering_angle": ("angle", -1.5, 1.5),  # road-wheel, rad
    "steering_wheel_angle": ("angle", -20.0, 20.0),  # steering wheel, rad
    "accel_x": ("accel", -50.0, 50.0),  # m/s²
    "accel_y": ("accel", -50.0, 50.0),
    "speed": ("speed", -30.0, 150.0),  # m/s
}

# unit spelling -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "km/h": ("speed", 1 / 3.6), "kph": ("speed", 1 / 3.6), "kmh": ("speed", 1 / 3.6),
    "m/s": ("speed", 1.0), "mph": ("speed", 0.44704),
    "rad/s": ("rate", 1.0), "deg/s": ("rate", math.pi / 180), "degree/s": ("rate", math.pi / 180),
    "°/s": ("rate", math.pi / 180), "rpm": ("rate", 2 * math.pi / 60),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180), "degree": ("angle", math.pi / 180),
    "°": ("angle", math.pi / 180),
    "m/s^2": ("accel", 1.0), "m/s2": ("accel", 1.0), "m/s²": ("accel", 1.0), "g": ("accel", 9.80665),
}

# which unit dimensions an input kind accepts
ACCEPTS: dict[str, tuple[str, ...]] = {
    "wheel": ("speed", "rate"),  # wheel speed (÷ wheel radius) or wheel angular speed
    "rate": ("rate",),
    "angle": ("angle",),
    "accel": ("accel",),
    "speed": ("speed",),
}


@dataclass(frozen=True, slots=True)
class MapEntry:
    """One signal → input line of a signal map (units resolved later against the DBC)."""

    message: str | int
    signal: str
    input: str
    unit: str | None = None
    factor: float = 1.0
    sign: float = 1.0
    bias: float = 0.0
    lo: float | None = None
    hi: float | None = None
    assumed: str = ""


@dataclass(frozen=True, slots=True)
class SignalMap:
    """A parsed signal map; ``dbc`` and ``params`` are set by shipped profiles."""

    entries: tuple[MapEntry, ...]
    name: str = ""
    dbc: str = ""
    params: Mapping[str, Any] | None = None
    notes: str = ""

    def inputs(self) -> set[str]:
        return {e.input for e in self.entries}


def _number(v: Any, what: str, source: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise UserError(f"{source}: {what} must be a finite number, got {v!r}")
    return float(v)


def _message_key(v: Any, source: str, i: int) -> str | int:
    if isinstance(v, bool):
        raise UserError(f"{source}: signals[{i}].message must be a name or a frame id")
    if isinstance(v, int):
        return v
    if isinstance(v, str) and v.strip():
        s = v.strip()
        if s.lower().startswith("0x"):
            try:
                return int(s, 16)
            except ValueError:
                raise UserError(f"{source}: signals[{i}].message: bad frame id {s!r}") from None
        return s
    raise UserError(f"{source}: signals[{i}].message must be a name or a frame id, got {v!r}")


def parse_signal_map(doc: Any, source: str = "signal map") -> SignalMap:
    """Check a loaded YAML document and return the SignalMap; mistakes raise UserError."""
    if not isinstance(doc, Mapping) or not isinstance(doc.get("signals"), list) or not doc["signals"]:
        raise UserError(f"{source}: expected a mapping with a non-empty list 'signals'")
    known = {"message", "signal", "input", "unit", "factor", "sign", "bias", "min", "max", "assumed"}
    entries = []
    for i, raw in enumerate(doc["signals"]):
        if not isinstance(raw, Mapping):
            raise UserError(f"{source}: signals[{i}] must be a mapping")
        extra = set(raw) - known
        if extra:
            raise UserError(f"{source}: signals[{i}]: unknown key(s) {', '.join(sorted(map(str, extra)))}")
        for key in ("message", "signal", "input"):
            if key not in raw:
                raise UserError(f"{source}: signals[{i}] has no '{key}'")
        inp = raw["input"]
        if not isinstance(inp, str) or inp not in INPUTS:  # a YAML list/mapping here is not hashable
            raise UserError(f"{source}: signals[{i}].input must be one of {', '.join(INPUTS)}, got {inp!r}")
        unit = raw.get("unit")
        if unit is not None and str(unit) not in UNITS:
            raise UserError(f"{source}: signals[{i}].unit {unit!r} unknown (known: {', '.join(UNITS)})")
        sign = _number(raw.get("sign", 1), f"signals[{i}].sign", source)
        if sign not in (1.0, -1.0):
            raise UserError(f"{source}: signals[{i}].sign must be 1 or -1, got {sign:g}")
        lo = None if raw.get("min") is None else _number(raw["min"], f"signals[{i}].min", source)
        hi = None if raw.get("max") is None else _number(raw["max"], f"signals[{i}].max", source)
        entries.append(MapEntry(
            message=_message_key(raw["message"], source, i), signal=str(raw["signal"]), input=inp,
            unit=None if unit is None else str(unit),
            factor=_number(raw.get("factor", 1.0), f"signals[{i}].factor", source), sign=sign,
            bias=_number(raw.get("bias", 0.0), f"signals[{i}].bias", source), lo=lo, hi=hi,
            assumed=str(raw.get("assumed") or ""),
        ))
    if "steering_angle" in {e.input for e in entries} and "steering_wheel_angle" in {e.input for e in entries}:
        raise UserError(f"{source}: map either steering_angle (road wheel) or steering_wheel_angle, not both")
    params = doc.get("params") or {}
    if not isinstance(params, Mapping):
        raise UserError(f"{source}: 'params' must be a mapping of parameter names to values")
    return SignalMap(tuple(entries), name=str(doc.get("name") or ""), dbc=str(doc.get("dbc") or ""),
                     params=dict(params), notes=str(doc.get("notes") or ""))


def load_signal_map(path: str | Path) -> SignalMap:
    """Read a signal-map YAML file."""
    return parse_signal_map(load_yaml(path, "signal map"), str(path))
