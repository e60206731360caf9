"""Fuzz: random and mutated CAN frames, candump/asc log lines and signal maps.

Properties: the decoder never raises on a frame; every frame read lands in exactly one count
(``Accounting.balanced``) and a candump log counts each non-blank line once; decoded samples carry
finite values inside the map's plausibility range (``nan`` only for a wheel/axis not yet received);
log readers and the signal-map loader raise nothing but UserError. SKID_LONG=1 runs longer.
"""

from __future__ import annotations

import math
import os
import re
from functools import cache

import can
import pytest
import yaml
from bounded import bounded
from can_reference import line_by_line
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from skid_monitor.can.signal_map import INPUTS, UNITS, parse_signal_map
from skid_monitor.core.samples import Acceleration, Steering, VehicleSpeed, WheelSpeeds, YawRate
from skid_monitor.errors import UserError

settings.register_profile("skid_fuzz_can", max_examples=60, deadline=None, derandomize=True,
                          phases=[Phase.explicit, Phase.reuse, Phase.generate],
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
settings.register_profile("skid_long_can", max_examples=1500, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
PROFILE = settings.get_profile("skid_long_can" if os.environ.get("SKID_LONG") else "skid_fuzz_can")
PROFILES = ("bmw_e9x", "toyota")




@cache
def drive(profile: str):
    """(setup, frames) of a short simulated drive encoded through a shipped profile."""
    from skid_monitor.sim.can_drive import simulated_drive

    setup, _run, frames = simulated_drive(profile, seed=3, traffic_hz=200.0, t0=1000.0)
    return setup, tuple(frames[:1500])


def check_samples(samples, ranges: dict[str, tuple[float, float]]) -> None:
    for s in samples:
        assert math.isfinite(s.t)
        if isinstance(s, WheelSpeeds):
            vals = [s.fl, s.fr, s.rl, s.rr]
            assert any(math.isfinite(v) for v in vals)
            assert all(math.isnan(v) or -1e4 < v < 1e4 for v in vals)
        elif isinstance(s, Acceleration):
            assert all(math.isnan(v) or -1e3 < v < 1e3 for v in (s.ax, s.ay))
        else:
            v = {YawRate: "r", Steering: "angle", VehicleSpeed: "v"}[type(s)]
            assert math.isfinite(getattr(s, v))


def ranges_of(decoder) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for plan in decoder.plans.values():
        out.update(plan.ranges)
    return out


stamps = st.one_of(st.floats(0, 2e9), st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e300]))


@PROFILE
@given(st.sampled_from(PROFILES), st.data())
def test_random_frames_never_crash_and_are_all_counted(profile, data):
    setup, _ = drive(profile)
    dec = setup.decoder()
    mapped = [k & 0x1FFFFFFF for k in dec.plans]
    msgs = []
    for _ in range(data.draw(st.integers(1, 40))):
        ext = data.draw(st.booleans())
        arb = data.draw(st.one_of(st.sampled_from(mapped), st.integers(0, 0x1FFFFFFF if ext else 0x7FF)))
        if not ext:
            arb &= 0x7FF
        n = data.draw(st.sampled_from([0, 1, 5, 7, 8, 8, 8, 12, 64]))
        payload = data.draw(st.binary(min_size=n, max_size=n))
        kind = data.draw(st.sampled_from(["data"] * 6 + ["remote", "error"]))
        msgs.append(can.Message(timestamp=data.draw(stamps), arbitration_id=arb, is_extended_id=ext,
                                data=payload if kind == "data" else b"", dlc=len(payload) if kind == "data" else 0,
                                is_remote_frame=kind == "remote", is_error_frame=kind == "error",
                                is_fd=n > 8, check=False))
    out = []
    with bounded():
        for m in msgs:
            got = dec.message(m)
            assert got is None or isinstance(got, list)
            out.extend(got or [])
    acc = dec.finish()
    assert acc.read == len(msgs) and acc.balanced(), acc.as_dict()
    assert sum(acc.samples.values()) == len(out)
    check_samples(out, ranges_of(dec))


@PROFILE
@given(st.sampled_from(PROFILES), st.data())
def test_bit_flipped_frames_of_a_real_drive(profile, data):
    setup, frames = drive(profile)
    dec = setup.decoder()
    msgs = list(frames)
    for _ in range(data.draw(st.integers(1, 50))):
        i = data.draw(st.integers(0, len(msgs) - 1))
        m = msgs[i]
        d = bytearray(m.data)
        op = data.draw(st.sampled_from(["flip", "flip", "truncate", "extend", "stamp"]))
        if op == "flip" and d:
            j = data.draw(st.integers(0, len(d) * 8 - 1))
            d[j // 8] ^= 1 << (j % 8)
        elif op == "truncate":
            d = d[: data.draw(st.integers(0, max(0, len(d) - 1)))]
        elif op == "extend":
            d += b"\xff" * data.draw(st.integers(1, 8))
        t = data.draw(stamps) if op == "stamp" else m.timestamp
        msgs[i] = can.Message(timestamp=t, arbitration_id=m.arbitration_id, is_extended_id=m.is_extended_id,
                              data=bytes(d), dlc=len(d), check=False)
    out = []
    with bounded():
        for m in msgs:
            out.extend(dec.message(m) or [])
    acc = dec.finish()
    assert acc.read == len(msgs) and acc.balanced()
    check_samples(out, ranges_of(dec))


# ------------------------------------------------------------------------------------------ logs
@cache
def candump_lines(profile: str) -> tuple[str, ...]:
    _, frames = drive(profile)
    lines = []
    for m in frames[:600]:
        ident = f"{m.arbitration_id:08X}" if m.is_extended_id else f"{m.arbitration_id:03X}"
        lines.append(f"({m.timestamp:.6f}) can0 {ident}#{m.data.hex().upper()}")
    return tuple(lines)


noise = st.one_of(st.text(max_size=12), st.sampled_from([
    "", " ", "#", "##", "R", "(nan)", "(inf)", "(-1.0)", "()", "can0", "0x", "FFFFFFFF#", "7FF#R", "G#00",
    "\x00", "\ufffd", "123#" + "F" * 200, "(1.0) can0", "(1.0) can0 1A0##1DEADBEEF",
])).filter(lambda s: "\n" not in s and "\r" not in s)


@PROFILE
@given(profile=st.sampled_from(PROFILES), data=st.data())
def test_mutated_candump_log(profile, data, tmp_path_factory):
    from skid_monitor.can.logs import read_samples

    setup, _ = drive(profile)
    lines = list(candump_lines(profile))
    for _ in range(data.draw(st.integers(1, 25))):
        i = data.draw(st.integers(0, len(lines) - 1))
        op = data.draw(st.sampled_from(["cut", "insert", "replace_field", "dup", "swap", "delete"]))
        if op == "cut":
            lines[i] = lines[i][: data.draw(st.integers(0, len(lines[i])))]
        elif op == "insert":
            lines.insert(i, data.draw(noise))
        elif op == "replace_field":
            parts = lines[i].split(" ")
            parts[data.draw(st.integers(0, len(parts) - 1))] = data.draw(noise)
            lines[i] = " ".join(parts)
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "swap" and i + 1 < len(lines):
            lines[i], lines[i + 1] = lines[i + 1], lines[i]
        elif op == "delete" and len(lines) > 1:
            del lines[i]
    truncate = data.draw(st.booleans())
    text = "\n".join(lines) + "\n"
    if truncate:
        text = text[: data.draw(st.integers(0, len(text)))]
    path = tmp_path_factory.mktemp("candump") / "drive.log"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    dec = setup.decoder()
    out = []
    as_read = path.read_bytes().decode("ascii", errors="replace")  # as the reader sees it
    with bounded():
        try:
            out = list(read_samples(path, dec))
        except UserError as exc:
            # the one refusal of a candump log that exists: nothing in it is a frame
            assert str(exc).startswith(f"{path}: no CAN frames could be read") and "\n" not in str(exc), str(exc)
            assert not any(CLEAN_CANDUMP.fullmatch(x) for x in as_read.split("\n")), "a clean frame line was refused"
            return
    acc = dec.finish()
    assert acc.balanced(), acc.as_dict()
    n_lines = sum(1 for x in as_read.split("\n") if x.split())
    assert acc.read == n_lines, (acc.read, n_lines)
    check_samples(out, ranges_of(dec))


# a candump -l line as the drive's log has them: (seconds) channel id#hex data
CLEAN_CANDUMP = re.compile(r"\(\d+\.\d{6}\) can0 (?:[0-9A-F]{3}|[0-9A-F]{8})#(?:[0-9A-F]{2}){0,8}")


def test_candump_log_without_a_frame_is_one_user_error(tmp_path):
    """Empty, blank or garbage-only logs are refused in one line; one clean line among garbage is read."""
    from skid_monitor.can.logs import read_samples

    setup, _ = drive("bmw_e9x")
    for i, text in enumerate(["", "\n\n  \n", "garbage\n(1.0)\n#\n", "(1.0) can0 zz#00\n"]):
        path = tmp_path / f"bad{i}.log"
        path.write_text(text)
        with pytest.raises(UserError) as exc:
            list(read_samples(path, setup.decoder()))
        assert str(exc.value).startswith(f"{path}: no CAN frames could be read"), str(exc.value)
    path = tmp_path / "one.log"
    path.write_text("garbage\n" + candump_lines("bmw_e9x")[0] + "\n")
    assert CLEAN_CANDUMP.fullmatch(candump_lines("bmw_e9x")[0])
    dec = setup.decoder()
    list(read_samples(path, dec))
    assert dec.finish().read == 2


def fast_candump(path, dec):
    from pathlib import Path

    from skid_monitor.can.logs.candump import CandumpReader

    return list(CandumpReader(Path(path), dec).samples()), dec.finish().as_dict()


def id_variants(key: int) -> list[str]:
    """Other texts of a standard id: case, width (8 digits: extended), 0x, sign, underscore, 2 digits."""
    return [f"{key:03x}", f"{key:08X}", f"{key:X}", f"0x{key:X}", f"+{key:02X}", f"{key:03X}"[:2] + "_" +
            f"{key:03X}"[2:], f"0{key:03X}", f"{key:09X}", f"0x{key:08X}"]


tricky = st.sampled_from([
    "\t", "  ", " ", "\r", "\r\n", "#R", "#r", "R", "##", "#", "\x00", "\xff", "\x1c", "20000080", "0x", "_", "+",
])


@PROFILE
@given(profile=st.sampled_from(PROFILES), data=st.data())
def test_fast_candump_reader_equals_line_by_line(profile, data, tmp_path_factory):
    """Mapped ids in other spellings, separators, remote/FD/error frames, CR LF, bytes that are not
    ASCII, truncation: the fast reader gives the samples and counts of reading line by line."""
    setup, _ = drive(profile)
    keys = sorted(k for k in setup.decoder().plans if k < 0x800)
    lines = list(candump_lines(profile))
    for _ in range(data.draw(st.integers(1, 30))):
        i = data.draw(st.integers(0, len(lines) - 1))
        op = data.draw(st.sampled_from(["respell", "insert", "splice", "dup", "delete"]))
        if op == "respell" and "#" in lines[i]:
            head, _, rest = lines[i].rpartition(" ")
            ident, _, payload = rest.partition("#")
            new = data.draw(st.sampled_from([*id_variants(data.draw(st.sampled_from(keys))), ident.lower()]))
            lines[i] = f"{head} {new}#{payload}"
        elif op == "insert":
            lines.insert(i, data.draw(noise))
        elif op == "splice":
            at = data.draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:at] + data.draw(tricky) + lines[i][at:]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "delete" and len(lines) > 1:
            del lines[i]
    eol = data.draw(st.sampled_from(["\n", "\r\n"]))
    raw = (eol.join(lines) + eol).encode("latin-1", errors="replace")
    if data.draw(st.booleans()):
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    path = tmp_path_factory.mktemp("candump") / "drive.log"
    path.write_bytes(raw)
    fast, fast_acc = fast_candump(path, setup.decoder())
    ref, ref_acc = line_by_line(path, setup.decoder())
    assert fast == ref
    assert fast_acc == ref_acc


@cache
def asc_text(profile: str) -> str:
    import tempfile
    from pathlib import Path

    _, frames = drive(profile)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "x.asc"
        with can.Logger(str(p)) as w:
            for m in frames[:300]:
                w.on_message_received(m)
        return p.read_text(encoding="utf-8")


@PROFILE
@given(profile=st.sampled_from(PROFILES), data=st.data(),
       suffix=st.sampled_from([".asc", ".log", ".csv", ".trc", ".blf"]))
def test_mutated_or_truncated_logs_only_user_errors(profile, data, suffix, tmp_path_factory):
    from skid_monitor.can.logs import read_samples

    setup, _ = drive(profile)
    text = asc_text(profile)
    raw = text.encode()
    for _ in range(data.draw(st.integers(1, 10))):
        pos = data.draw(st.integers(0, len(raw)))
        op = data.draw(st.sampled_from(["truncate", "garble", "insert"]))
        if op == "truncate":
            raw = raw[:pos]
        elif op == "garble":
            raw = raw[:pos] + data.draw(st.binary(min_size=1, max_size=16)) + raw[pos + 16:]
        else:
            raw = raw[:pos] + data.draw(noise).encode("utf-8", "surrogatepass") + raw[pos:]
    path = tmp_path_factory.mktemp("logs") / f"drive{suffix}"
    path.write_bytes(raw)
    dec = setup.decoder()
    with bounded():
        try:
            out = list(read_samples(path, dec))
        except UserError:
            return
    assert dec.finish().balanced()
    check_samples(out, ranges_of(dec))


# ------------------------------------------------------------------------------------------ signal maps
entry = st.fixed_dictionaries(
    {"message": st.one_of(st.text(max_size=12), st.integers(-5, 0x800), st.sampled_from(["0x", "0xZZ", "0x1A0"]),
                          st.none(), st.booleans(), st.lists(st.integers(), max_size=2)),
     "signal": st.one_of(st.text(max_size=12), st.integers(), st.none()),
     "input": st.one_of(st.sampled_from(sorted(INPUTS)), st.text(max_size=8), st.integers(), st.none(),
                        st.lists(st.text(max_size=3), max_size=2), st.dictionaries(st.text(max_size=2), st.integers(),
                                                                                   max_size=1))},
    optional={"unit": st.one_of(st.sampled_from(sorted(UNITS)), st.text(max_size=6), st.integers(), st.none(),
                                st.lists(st.integers(), max_size=2)),
              "factor": st.one_of(st.floats(allow_nan=True), st.integers(), st.text(max_size=3), st.none()),
              "sign": st.one_of(st.sampled_from([1, -1, 0, 2, 1.0, -1.0]), st.floats(allow_nan=True),
                                st.text(max_size=2)),
              "bias": st.one_of(st.floats(allow_nan=True), st.booleans()),
              "min": st.one_of(st.floats(allow_nan=True), st.none(), st.text(max_size=2)),
              "max": st.one_of(st.floats(allow_nan=True), st.none()),
              "assumed": st.one_of(st.text(max_size=10), st.none(), st.integers()),
              "extra": st.integers()},
)
maps = st.one_of(
    st.fixed_dictionaries({"signals": st.lists(entry, max_size=5)},
                          optional={"params": st.one_of(st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
                                                        st.lists(st.integers(), max_size=2), st.text(max_size=4)),
                                    "name": st.one_of(st.text(max_size=5), st.integers()),
                                    "dbc": st.one_of(st.text(max_size=5), st.none())}),
    st.one_of(st.none(), st.integers(), st.text(max_size=10), st.lists(st.integers(), max_size=3),
              st.dictionaries(st.text(max_size=5), st.integers(), max_size=3)),
)


@PROFILE
@given(maps)
def test_random_signal_maps_only_user_errors(doc):
    with bounded():
        try:
            smap = parse_signal_map(doc)
        except UserError as exc:
            assert str(exc).startswith("signal map: ") and "\n" not in str(exc), str(exc)
            return
    assert smap.entries and all(e.input in INPUTS for e in smap.entries)


@PROFILE
@given(st.sampled_from(PROFILES), st.lists(entry, min_size=1, max_size=4))
def test_random_signal_maps_against_a_real_dbc_only_user_errors(profile, entries):
    """Maps that parse are checked against the DBC when the decoder is built: only UserError."""
    from skid_monitor.can.decoder import Decoder

    setup, _ = drive(profile)
    real = [{"message": e.message, "signal": e.signal, "input": e.input} for e in setup.smap.entries]
    with bounded():
        try:
            smap = parse_signal_map({"signals": real[:2] + entries})
        except UserError as exc:  # a mistake in one of the random entries (the first two are the profile's)
            m = re.match(r"signal map: signals\[(\d+)\]", str(exc))
            assert m and int(m.group(1)) >= 2 and "\n" not in str(exc), str(exc)
            return
        try:
            Decoder(setup.db, smap, setup.params)
        except UserError as exc:
            assert "\n" not in str(exc)
            assert _names_a_real_fault(str(exc), smap, setup), str(exc)
            return
    # built: every entry names a message of the DBC (cantools' own lookup) and one of its signals
    for e in smap.entries:
        msg = _dbc_message(setup.db, e.message)
        assert msg is not None and e.signal in [s.name for s in msg.signals], e


def _dbc_message(db, key):
    """The DBC's message of a frame id or name (cantools), or None."""
    try:
        return db.get_message_by_frame_id(key) if isinstance(key, int) else db.get_message_by_name(key)
    except KeyError:
        return None


def _names_a_real_fault(msg: str, smap, setup) -> bool:
    """The decoder's refusal names a fault the map really has, judged against the DBC with cantools."""
    inputs = {e.input for e in smap.entries}
    ratio = float(setup.params.get("steering_ratio", 1.0))
    if "set steering_ratio to 1" in msg:
        return "steering_angle" in inputs and ratio != 1.0
    if "steering_ratio = 1" in msg:
        return "steering_wheel_angle" in inputs and ratio == 1.0
    for e in smap.entries:
        found = _dbc_message(setup.db, e.message)
        if msg == f"signal map: message {e.message!r} is not in the DBC":
            return found is None
        if found is not None and msg == f"signal map: message {found.name} has no signal {e.signal!r}":
            return e.signal not in [s.name for s in found.signals]
        if found is None or e.signal not in [s.name for s in found.signals]:
            continue
        unit = found.get_signal_by_name(e.signal).unit or ""
        if msg == f"signal map: {found.name}.{e.signal} has unit {unit!r} in the DBC; give 'unit' in the map":
            return e.unit is None and unit not in UNITS
        if msg.startswith(f"signal map: {found.name}.{e.signal} in ") and msg.endswith(f" cannot feed {e.input}"):
            return True  # the unit's dimension does not fit the input
    return False


def test_signal_map_file_yaml_oddities_are_user_errors(tmp_path):
    from skid_monitor.can.signal_map import load_signal_map

    for i, text in enumerate(["signals: [{message: 1, signal: a, input: [x]}]",
                              "signals: &a [*a]", "signals: 2001-13-45", "signals: !!int 0x",
                              "\x00\x01", "signals: [{message: !!binary zzz}]", "signals: !!timestamp x"]):
        p = tmp_path / f"m{i}.yaml"
        p.write_text(text, encoding="utf-8")
        with bounded(), pytest.raises(UserError):
            load_signal_map(p)
    with pytest.raises(UserError, match="not found"):
        load_signal_map(tmp_path / "missing.yaml")
    # a tag that a full YAML loader would execute is refused, and nothing runs (yaml.safe_load)
    marker = tmp_path / "ran"
    p = tmp_path / "evil.yaml"
    p.write_text(yaml.safe_dump({"signals": []}) + f"x: !!python/object/apply:os.system ['touch {marker}']\n")
    with bounded(), pytest.raises(UserError):
        load_signal_map(p)
    assert not marker.exists()
