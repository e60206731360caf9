"""What the node publishes for one cycle, as values and as CDR bytes, without ROS: the node and the
output bag (``bag.writer``) both take them from here, so a replay's bag holds what the node sends.

Validity (docs/INTERFACE.md, "Outputs"): a cycle is *valid* when its state describes the car, i.e.
its level is OK or WARN; STALE (no data, a stale input) and ERROR (invalid state, a failed cycle)
are blind. While blind: ``skid_risk`` is not published, each Float64 output is NaN, the stamped
``skid_state`` says ``valid: 0`` with the level, and ``velocity_estimate`` is NaN.

The CDR encoders write plain little-endian CDR (encapsulation ``00 01 00 00``), the bytes rclpy's
``serialize_message`` and rosbags' ``serialize_cdr`` give (checked by the tests). Stamps are
integer nanoseconds.
"""

from __future__ import annotations

import math
import operator
import struct
from collections.abc import Sequence

from skid_monitor.core.result import CycleResult, Level
from skid_monitor.io.batches import NUMBER_FIELDS, number_texts

__all__ = [
    "BOOL_CDR",
    "CDR_LE",
    "FLOAT_OUTPUTS",
    "RISK_TASK",
    "STAMPED_TOPICS",
    "STATE_KEYS",
    "STATE_TASK",
    "StateEncoder",
    "bool_cdr",
    "cycle_messages",
    "diagnostic_array_cdr",
    "float64_cdr",
    "float_output",
    "is_valid",
    "node_fqn",
    "state_values",
    "status_name",
    "twist_stamped_cdr",
    "velocity",
]

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: CDR, little endian
BOOL_CDR = (CDR_LE + b"\x00", CDR_LE + b"\x01")
FLOAT_OUTPUTS = ("epsilon_z", "v_xstab", "slip_ratio", "front_slip_angle", "sideslip_angle")
# skid_state's key values, in this order (the CSV's column names where there is one); new ones are appended
STATE_KEYS = ("valid", "status", "skid_risk", "raw_risk", "v_x", "v_xstab", "epsilon_z", "slip_ratio",
              "front_slip_angle", "sideslip_angle", "rear_slip_angle", "omega_z", "v_y", "phi", "stale", "reason",
              "phi_std", "phi_source")
_pack_double = struct.Struct("<d").pack
_pack_u32 = struct.Struct("<I").pack
_pack_stamp = struct.Struct("<iI").pack
_pack_6d = struct.Struct("<6d").pack
_NAN = math.nan


def is_valid(r: CycleResult) -> bool:
    """True when the cycle's state describes the car: computed, and level OK or WARN."""
    return r.valid and int(r.level) <= Level.WARN


def float_output(r: CycleResult, name: str) -> float | None:
    """The value of Float64 output ``name`` for cycle ``r``: NaN while blind, None (not sent) when
    the value does not exist in a valid cycle (not moving, singular, ...), else the value."""
    if not is_valid(r):
        return _NAN
    x = float(getattr(r, name))
    return None if math.isnan(x) else x


def velocity(r: CycleResult) -> tuple[float, float, float]:
    """(v_x m/s, v_y m/s, ω_z rad/s) of ``velocity_estimate``; NaN while blind."""
    if not is_valid(r):
        return _NAN, _NAN, _NAN
    return float(r.v_x), float(r.extras.get("v_y", _NAN)), float(r.omega_z)


def _num(x: float) -> str:
    return repr(float(x))  # the shortest text that reads back as the same double ('nan', 'inf')


def state_values(r: CycleResult) -> list[tuple[str, str]]:
    """skid_state's key values (``STATE_KEYS``): flags 0/1, numbers exact (``repr``), SI units."""
    return [
        ("valid", "1" if is_valid(r) else "0"),
        ("status", r.status),
        ("skid_risk", "1" if r.skid_risk else "0"),
        ("raw_risk", "1" if r.raw_risk else "0"),
        ("v_x", _num(r.v_x)),
        ("v_xstab", _num(r.v_xstab)),
        ("epsilon_z", _num(r.epsilon_z)),
        ("slip_ratio", _num(r.slip_ratio)),
        ("front_slip_angle", _num(r.front_slip_angle)),
        ("sideslip_angle", _num(r.sideslip_angle)),
        ("rear_slip_angle", _num(r.rear_slip_angle)),
        ("omega_z", _num(r.omega_z)),
        ("v_y", _num(r.extras.get("v_y", _NAN))),
        ("phi", _num(r.phi)),
        ("stale", ",".join(r.stale)),
        ("reason", r.reason),  # the gate's rule that raised or holds the flag, or what keeps it down
        ("phi_std", _num(r.phi_std)),  # σ of phi: 0 told by road_friction (exact), nan unknown
        ("phi_source", r.phi_source),  # told, learned or prior
    ]


# ---- CDR ----------------------------------------------------------------------------------------
def bool_cdr(x: bool) -> bytes:
    """std_msgs/Bool."""
    return BOOL_CDR[bool(x)]


def float64_cdr(x: float) -> bytes:
    """std_msgs/Float64."""
    return CDR_LE + _pack_double(x)


_PAD = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")
_pieces: dict[str, bytes] = {}  # CDR strings of the names and keys that repeat every cycle


def _piece(s: str) -> bytes:
    """A CDR string without its alignment: uint32 length incl. the NUL, the UTF-8 bytes, NUL."""
    data = s.encode()
    return _pack_u32(len(data) + 1) + data + b"\x00"


def _known(s: str) -> bytes:
    """``_piece`` of a string that repeats (a key, a status name), kept."""
    p = _pieces.get(s)
    if p is None:
        if len(_pieces) < 4096:
            p = _pieces[s] = _piece(s)
        else:
            p = _piece(s)
    return p


def _header(t_ns: int, frame_id: str) -> list[bytes]:
    """Encapsulation, stamp and frame_id; their length is 12 + len(piece)."""
    return [CDR_LE, _pack_stamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000), _known(frame_id)]


Status = tuple[int, str, str, str, Sequence[tuple[str, str]]]  # level, name, message, hardware_id, values


_SPAD = ("", "\x00", "\x00\x00", "\x00\x00\x00")
_LEN = [chr(n) + "\x00\x00\x00" for n in range(256)]  # uint32 little endian of n < 256, as latin-1 text


def _text_strings(out: list[str], pos: int, strings: Sequence[str]) -> int:
    """Append the CDR strings of ``strings`` to ``out`` as latin-1 text, one character per byte (a
    non-ASCII string as its UTF-8 bytes), encoded once at the end; returns the new offset."""
    add, spad, lens = out.append, _SPAD, _LEN
    for s in strings:
        if not s.isascii():
            s = s.encode().decode("latin-1")  # its UTF-8 bytes, one character each
        n = len(s) + 1
        pad = -pos % 4
        add(spad[pad])
        add(lens[n] if n < 256 else _pack_u32(n).decode("latin-1"))
        add(s)
        add("\x00")
        pos += pad + 4 + n
    return pos


def diagnostic_array_cdr(t_ns: int, statuses: Sequence[Status], frame_id: str = "") -> bytes:
    """diagnostic_msgs/DiagnosticArray stamped ``t_ns`` with ``statuses``
    (level, name, message, hardware_id, [(key, value)]). Offsets count from the buffer's start:
    the encapsulation header is 4 bytes, so 4-alignment there is the payload's."""
    parts = _header(t_ns, frame_id)
    pos = 12 + len(parts[2])
    pad = -pos % 4
    text = [(_PAD[pad] + _pack_u32(len(statuses))).decode("latin-1")]
    pos += pad + 4
    for level, name, message, hardware_id, values in statuses:
        text.append(chr(int(level)))
        pos = _text_strings(text, pos + 1, (name, message, hardware_id))
        pad = -pos % 4
        text.append(_SPAD[pad] + _pack_u32(len(values)).decode("latin-1"))
        pos = _text_strings(text, pos + pad + 4, [x for kv in values for x in kv])
    parts.append("".join(text).encode("latin-1"))
    return b"".join(parts)


def twist_stamped_cdr(t_ns: int, frame_id: str, linear: tuple[float, float, float],
                      angular: tuple[float, float, float]) -> bytes:
    """geometry_msgs/TwistStamped: linear (m/s) and angular (rad/s) velocity in ``frame_id``."""
    parts = _header(t_ns, frame_id)
    pos = 12 + len(parts[2])
    parts.append(b"\x00" * (-(pos - 4) % 8))  # doubles: 8-aligned in the payload
    parts.append(_pack_6d(*linear, *angular))
    return b"".join(parts)


def cycle_messages(r: CycleResult, t_ns: int, state_name: str, message: str, hardware_id: str,
                   frame_id: str) -> list[tuple[str, bytes]]:
    """(topic, CDR) of every output of cycle ``r`` at ``t_ns`` (ns), in the order the node publishes
    them: ``skid_risk`` only while valid, the Float64 outputs (NaN while blind, none where the value
    does not exist), ``skid_state`` (status ``state_name``, ``message``) and ``velocity_estimate``
    in ``frame_id``. The node publishes these bytes and the output bag writes them."""
    out = [("skid_risk", BOOL_CDR[bool(r.skid_risk)])] if is_valid(r) else []
    for name in FLOAT_OUTPUTS:
        x = float_output(r, name)
        if x is not None:
            out.append((name, float64_cdr(x)))
    out.append(("skid_state", diagnostic_array_cdr(t_ns, [(int(r.level), state_name, message, hardware_id,
                                                           state_values(r))])))
    vx, vy, wz = velocity(r)
    out.append(("velocity_estimate", twist_stamped_cdr(t_ns, frame_id, (vx, vy, 0.0), (0.0, 0.0, wz))))
    return out


class StateEncoder:
    """``skid_state``'s DiagnosticArray of cycle after cycle for one node's names, the bytes of
    :func:`cycle_messages` (its reference), packed faster for the output bag of a whole drive.

    In this message every string starts 4-aligned (the header's stamp is 8 bytes, every other item
    before a string is a uint32 or the level byte with its padding), so each string's CDR — length,
    UTF-8 bytes, NUL and the padding to the next item — does not depend on where it lands: the
    constant ones (keys, names, the status and reason texts) are made once, each number's is its
    ``repr`` with a length prefix, and a cycle's message is one join, encoded once (latin-1 text,
    one character per byte).
    """

    _END = ("\x00", "\x00\x00\x00\x00", "\x00\x00\x00", "\x00\x00")  # NUL + padding, by (length + 1) % 4

    def __init__(self, state_name: str, hardware_id: str, frame_id: str = "") -> None:
        self.state_name, self.hardware_id, self.frame_id = state_name, hardware_id, frame_id
        keys = [self._piece(k) for k in STATE_KEYS]
        self._keys = keys
        # key i's text with the length prefix of a value of n - 1 characters, for the numbers' keys
        self._num_keys = [[k + ln for ln in _LEN[:32]] for k in keys[4:14]]
        self._std_key = [keys[16] + ln for ln in _LEN[:32]]
        # the texts that repeat, by what they depend on: (level, message) → frame_id to the values'
        # count; (valid, status, skid_risk, raw_risk) → the first four values; (stale, reason) → those
        # two; phi_source → the last value (unpadded)
        self._heads: dict[tuple[int, str], str] = {}
        self._flags: dict[tuple[bool, str, bool, bool], str] = {}
        self._texts: dict[tuple[tuple[str, ...], str], str] = {}
        self._lasts: dict[str, str] = {}

    def _piece(self, s: str, pad: bool = True) -> str:
        """The CDR of string ``s`` as latin-1 text, padded to 4 unless ``pad`` is False (the last item)."""
        if not s.isascii():
            s = s.encode().decode("latin-1")
        n = len(s) + 1
        return (_LEN[n] if n < 256 else _pack_u32(n).decode("latin-1")) + s + (self._END[n & 3] if pad else "\x00")

    @staticmethod
    def _keep(cache: dict, key: object, text: str) -> str:  # type: ignore[type-arg]
        if len(cache) < 4096:
            cache[key] = text
        return text

    def _head(self, level: int, message: str) -> str:
        return self._keep(self._heads, (level, message), (
            self._piece(self.frame_id) + _LEN[1] + chr(level) + "\x00\x00\x00" + self._piece(self.state_name)
            + self._piece(message) + self._piece(self.hardware_id) + _LEN[len(STATE_KEYS)]))

    def _flag_text(self, key: tuple[bool, str, bool, bool]) -> str:
        valid, status, skid, raw = key
        k, p = self._keys, self._piece
        return self._keep(self._flags, key, k[0] + p("1" if valid else "0") + k[1] + p(status) + k[2]
                          + p("1" if skid else "0") + k[3] + p("1" if raw else "0"))

    def _stale_text(self, key: tuple[tuple[str, ...], str]) -> str:
        k, p = self._keys, self._piece
        return self._keep(self._texts, key, k[14] + p(",".join(key[0])) + k[15] + p(key[1]))

    def _last(self, source: str) -> str:
        return self._keep(self._lasts, source, self._keys[17] + self._piece(source, pad=False))

    def cdr(self, r: CycleResult, t_ns: int, message: str) -> bytes:
        """The CDR of cycle ``r``'s skid_state at ``t_ns`` (ns) with DiagnosticStatus.message ``message``."""
        return self.cdr_texts(r, t_ns, message, number_texts((r,))[0])

    def cdr_texts(self, r: CycleResult, t_ns: int, message: str, numbers: Sequence[str]) -> bytes:
        """:meth:`cdr` with the ``repr`` of the cycle's numbers given (``io.batches.number_texts``)."""
        end = self._END
        level = int(r.level)
        key = (bool(r.valid) and level <= Level.WARN, r.status, bool(r.skid_risk), bool(r.raw_risk))
        texts = (r.stale, r.reason)
        s = numbers[10]
        n = len(s) + 1
        parts = [self._heads.get((level, message)) or self._head(level, message),
                 self._flags.get(key) or self._flag_text(key)]
        parts += [kl[(m := len(x) + 1)] + x + end[m & 3]
                  for kl, x in zip(self._num_keys, _state_numbers(numbers), strict=True)]
        parts += (self._texts.get(texts) or self._stale_text(texts), self._std_key[n] + s + end[n & 3],
                  self._lasts.get(r.phi_source) or self._last(r.phi_source))
        return CDR_LE + _pack_stamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000) + "".join(parts).encode("latin-1")


# skid_state's numbers (v_x, v_xstab, epsilon_z, slip_ratio, front/sideslip/rear angles, omega_z, v_y,
# phi) out of io.batches.NUMBER_FIELDS
_state_numbers = operator.itemgetter(*(NUMBER_FIELDS.index(k) for k in STATE_KEYS[4:14]))


# ---- names --------------------------------------------------------------------------------------
# Stamped outputs (relative names) beside the original six of io.messages.OUTPUT_TOPICS.
STAMPED_TOPICS: dict[str, str] = {
    "skid_state": "diagnostic_msgs/msg/DiagnosticArray",
    "velocity_estimate": "geometry_msgs/msg/TwistStamped",
}
RISK_TASK = "skid risk"  # /diagnostics: the monitor's status
STATE_TASK = "skid state"  # skid_state: the cycle's status


def node_fqn(namespace: str = "", name: str = "skid_monitor") -> str:
    """The fully qualified node name in ``namespace`` ('' or '/': none), e.g. '/car1/skid_monitor'."""
    ns = namespace.strip("/")
    return f"/{ns}/{name}" if ns else f"/{name}"


def status_name(fqn: str, task: str, use_fqn: bool = True) -> str:
    """A DiagnosticStatus name as diagnostic_updater forms it, '<node>: <task>': <node> the fully
    qualified name ``fqn`` ('/car1/skid_monitor') with ``use_fqn`` (its parameter
    ``diagnostic_updater.use_fqn``; here ``diagnostics.use_fqn``), else the node's name alone
    ('skid_monitor', diagnostic_updater's default)."""
    return f"{fqn if use_fqn else fqn.rsplit('/', 1)[-1]}: {task}"
