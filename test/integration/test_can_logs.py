"""CAN logs in every python-can format, from a simulated drive encoded through both profiles, give
the same monitor results as the decoded samples fed directly; damage is counted, never fatal."""

from __future__ import annotations

import dataclasses
import gc
import itertools
import math
import sys
from pathlib import Path

import can
import pytest
from can_reference import line_by_line

from skid_monitor.can.encode import Encoder
from skid_monitor.can.logs import READERS, SUFFIXES, read_samples, reader_for
from skid_monitor.can.logs.asc import FastAscReader
from skid_monitor.can.logs.candump import CandumpReader
from skid_monitor.can.logs.csvlog import FastCsvReader
from skid_monitor.can.logs.formats import AscReader, CanutilsReader, CsvReader
from skid_monitor.can.offline import process_log
from skid_monitor.core.monitor import run_offline
from skid_monitor.core.samples import Steering, WheelSpeeds, YawRate
from skid_monitor.errors import UserError
from skid_monitor.sim.can_drive import simulated_drive

T0 = 1000.0
FORMATS = ["asc", "blf", "log", "trc", "csv", "mf4"]
N_BAD_DLC = 7
NUMERIC = ("v_x", "omega_z", "slip_ratio", "front_slip_angle", "sideslip_angle", "epsilon_z", "v_xstab")


def _specials(frames, mapped_id: int) -> list:
    """Wrong-DLC frames of a mapped id, remote/error frames and an extended frame, spread in time."""
    t = [frames[len(frames) * (i + 1) // 10].timestamp + 1e-4 for i in range(9)]
    out = [can.Message(timestamp=t[i], arbitration_id=mapped_id, data=b"\x01\x02\x03\x04\x05", dlc=5,
                       is_extended_id=False) for i in range(N_BAD_DLC)]
    out.append(can.Message(timestamp=t[7], arbitration_id=0x321, is_remote_frame=True, dlc=8, is_extended_id=False))
    out.append(can.Message(timestamp=t[8], arbitration_id=0x18FEF100, data=b"\x11\x22", dlc=2, is_extended_id=True))
    out.append(can.Message(timestamp=t[8] + 1e-4, is_error_frame=True))
    return out


@pytest.fixture(scope="module", params=["bmw_e9x", "toyota"])
def drive(request):
    setup, run, frames = simulated_drive(request.param, seed=1, traffic_hz=500.0, t0=T0)
    mapped_id = min(k for k in setup.decoder().plans)
    specials = _specials(frames, mapped_id)
    frames = sorted(frames + specials, key=lambda m: m.timestamp)
    return request.param, setup, run, frames


def _write(frames, path: Path) -> list:
    kept = [m for m in frames if not (path.suffix == ".trc" and (m.is_remote_frame or m.is_error_frame))]
    with can.Logger(str(path)) as w:  # TRCWriter cannot store remote/error frames
        for m in kept:
            w.on_message_received(m)
    return kept


def _decoded(setup, frames, shift: float = 0.0):
    dec = setup.decoder()
    out = [s for m in frames for s in (dec.message(m) or [])]
    return [dataclasses.replace(s, t=s.t + shift) for s in out], dec.finish()


def _same_results(a, b, tol: float, vstab_tol: float | None = None, fields: tuple[str, ...] = NUMERIC) -> None:
    """Same flags and statuses; values within ``tol``, V_Xstab within ``vstab_tol`` (its root finder
    stops within 1 mm/s, MODEL.md, so inputs that differ by 1e-13 s may move it that much)."""
    assert len(a) == len(b) and len(a) > 100
    for x, y in zip(a, b, strict=True):
        assert x.skid_risk == y.skid_risk and x.status == y.status, (x.t, x.status, y.status)
        assert x.t == pytest.approx(y.t, abs=1e-6)
        for name in fields:
            u, v = getattr(x, name), getattr(y, name)
            t = vstab_tol if name == "v_xstab" and vstab_tol is not None else tol
            same = (math.isnan(u) and math.isnan(v)) or (math.isinf(u) and u == v)
            assert same or u == pytest.approx(v, rel=t, abs=t), (name, x.t)


@pytest.mark.parametrize("fmt", FORMATS)
def test_log_file_gives_the_results_of_the_decoded_samples(drive, fmt, tmp_path):
    profile, setup, _run, frames = drive
    path = tmp_path / f"drive.{fmt}"
    kept = _write(frames, path)
    with can.LogReader(str(path)) as r:
        back = list(r)
    shift = back[0].timestamp - kept[0].timestamp  # .asc/.blf readers start the clock at 0
    from_file, file_acc = _decoded(setup, back)
    original, ref_acc = _decoded(setup, kept, shift)
    # the format keeps every decoded value; stamps within the format's resolution (≤ 1 µs)
    assert len(from_file) == len(original) > 1000
    for a, b in zip(from_file, original, strict=True):
        assert type(a) is type(b) and dataclasses.replace(a, t=0.0) == dataclasses.replace(b, t=0.0)
        assert a.t == pytest.approx(b.t, abs=1e-6)
    got = process_log(path, setup)
    _same_results(got.results, list(run_offline(from_file, setup.params)), tol=1e-12)
    if fmt in ("log", "csv", "asc"):  # stamps kept to < 1e-12 s: the same drive as the samples fed directly
        # (the state within 1e-3 only: the estimator's integration substep count, ceil(dt / MAX_STEP), jumps
        # when a 10 ms sample spacing moves by 1e-14 s, which .asc's relative stamps do; V_Xstab and ε_z
        # near ω_min amplify that, so only the flags and statuses are compared for them)
        _same_results(got.results, list(run_offline(original, setup.params)), tol=1e-3,
                      fields=("v_x", "omega_z", "slip_ratio", "sideslip_angle"))
    else:  # blf/mf4 move stamps by up to ~1e-7 s; V_Xstab is ill-conditioned near ω_min, flags are not
        direct = list(run_offline(original, setup.params))
        assert [x.skid_risk for x in got.results] == [y.skid_risk for y in direct]
    acc = got.accounting
    assert acc.balanced() and acc.as_dict() == file_acc.as_dict()
    assert acc.read == len(kept) and acc.decoded == ref_acc.decoded
    assert acc.rejected == {"length": N_BAD_DLC}
    assert acc.remote_frames == (0 if fmt == "trc" else 1) and acc.error_frames == (0 if fmt == "trc" else 1)
    assert acc.ignored == ref_acc.ignored > 1000
    assert got.n_samples == len(from_file)
    if profile == "bmw_e9x":  # the drive skids and the rear-drive BMW profile says so
        assert got.events


def test_decoded_values_match_the_simulator_within_one_quantisation_step(drive):
    profile, setup, run, frames = drive
    samples, _ = _decoded(setup, frames)
    p = setup.params
    r = p["vehicle.wheel_radius"]
    ratio = p["steering_ratio"]
    q = {"bmw_e9x": (0.0625 / 3.6 / r, math.radians(0.05), math.radians(0.0428316886) / ratio),
         "toyota": (0.01 / 3.6 / r, math.radians(0.244), math.radians(0.1) / ratio)}[profile]
    yaw_max = {"bmw_e9x": math.radians(2047 * 0.05), "toyota": math.radians(1023 * 0.244 - 125)}[profile]
    by_t: dict[tuple[type, float], object] = {}
    for s in samples:
        by_t[(type(s), s.t)] = s
    checked = 0
    for s in run.samples:
        d = by_t.get((type(s), s.t + T0))
        if isinstance(s, WheelSpeeds):
            for name in ("fl", "fr", "rl", "rr"):
                assert abs(getattr(d, name) - getattr(s, name)) <= q[0] * 0.5 + 1e-9
        elif isinstance(s, YawRate):
            if abs(s.r) < yaw_max:
                assert abs(d.r - s.r) <= q[1] * 0.5 + 1e-9
            else:  # beyond the signal's range (BMW: ±102 deg/s, 12 bits): the frame says full scale
                assert abs(d.r) >= yaw_max - q[1] and d.r * s.r > 0
        elif isinstance(s, Steering):  # sim: road-wheel angle; CAN: steering wheel, ÷ ratio by the monitor
            assert abs(d.angle / ratio - s.angle) <= q[2] * 0.5 + 1e-9
        else:
            continue
        checked += 1
    assert checked > 1000


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_format_s_reader_equals_python_can_logreader(drive, fmt, tmp_path):
    """The registry's reader of every format gives the samples and counts of python-can's LogReader
    decoded frame by frame, and of the python-can reader it is held to (``fast=False``)."""
    _, setup, _, frames = drive
    path = tmp_path / f"drive.{fmt}"
    _write(frames, path)
    cls = READERS[f".{fmt}"]
    assert cls.suffix == f".{fmt}" and reader_for(path) is cls
    assert reader_for(path, fast=False) is (cls.reference or cls)
    with can.LogReader(str(path)) as r:
        ref, ref_acc = _decoded(setup, list(r))
    dec_fast, dec_ref = setup.decoder(), setup.decoder()
    fast = list(read_samples(path, dec_fast, fast=True))
    slow = list(read_samples(path, dec_ref, fast=False))
    assert fast == ref == slow and len(fast) > 1000
    assert dec_fast.acc.as_dict() == dec_ref.acc.as_dict() == ref_acc.as_dict()


def test_one_reader_per_format_in_the_registry():
    assert tuple(sorted(READERS)) == tuple(sorted(SUFFIXES)) == tuple(sorted(f".{f}" for f in FORMATS))
    assert len(set(READERS.values())) == len(READERS)
    fast = {".log": (CandumpReader, CanutilsReader), ".asc": (FastAscReader, AscReader),
            ".csv": (FastCsvReader, CsvReader)}  # the text formats: our readers, python-can's as reference
    assert {suffix: (cls, cls.reference) for suffix, cls in READERS.items() if cls.reference} == fast
    assert all(cls.reference is None for suffix, cls in READERS.items() if suffix not in fast)


VECTOR_ASC = """\
date Thu Feb 3 14:31:11.510 pm 2020
base {base}  timestamps absolute
internal events logged
// version 9.0.0
Begin Triggerblock Thu Feb 3 14:31:11.510 pm 2020
   0.000000 Start of measurement
   0.001000 1  {aa}             Rx   d 8 {d8}  Length = 272000 BitCount = 140 ID = 170
   0.002000 1  Statistic: D 0 R 0 XD 0 XR 0 E 0 O 0 B 0.00%
   0.003000 1  {aa}             Rx   r
   0.004000 1  ErrorFrame
   0.005000 1  {ext}        Rx   d 2 {d2}
   0.006000 CANFD   1 Rx        {aa}                                   1 0 8  8 {d8}        0    0   1000        0 \
       0        0        0        0
   0.007000 1  {aa}             Tx   d 6 {d6}
   0.008000 2  {aa}             Rx   d 8 {d8}
End TriggerBlock
"""


@pytest.mark.parametrize("base", ["hex", "dec"])
def test_asc_reader_equals_python_can_on_a_vector_style_file(drive, base, tmp_path):
    _, setup, _, _ = drive
    (wheels,) = Encoder(setup.db, setup.smap, setup.params).encode(WheelSpeeds(0.0, 30.0, 30.1, 30.2, 30.3))
    key = wheels.arbitration_id
    fmt = (lambda b: f"{b:02X}") if base == "hex" else str
    path = tmp_path / "vector.asc"
    path.write_text(VECTOR_ASC.format(base=base, aa=f"{key:X}" if base == "hex" else str(key),
                                      ext=f"{0x18FEF100:X}x" if base == "hex" else f"{0x18FEF100}x",
                                      d8=" ".join(fmt(b) for b in wheels.data),
                                      d2=" ".join(fmt(b) for b in [1, 2]), d6=" ".join(fmt(b) for b in range(6))))
    dec_fast, dec_ref = setup.decoder(), setup.decoder()
    fast = list(read_samples(path, dec_fast, fast=True))
    ref = list(read_samples(path, dec_ref, fast=False))
    assert fast == ref and len(fast) >= 3
    assert dec_fast.acc.as_dict() == dec_ref.acc.as_dict()
    acc = dec_fast.acc
    assert acc.remote_frames == 1 and acc.error_frames == 1 and acc.rejected == {"length": 1} and acc.ignored == 1


def test_malformed_candump_lines_are_counted_and_reading_goes_on(drive, tmp_path):
    _, setup, _, frames = drive
    path = tmp_path / "drive.log"
    _write(frames, path)
    lines = path.read_text().splitlines(keepends=True)
    mid = len(lines) // 2
    mapped = f"{min(setup.decoder().plans):03X}"
    lines[mid:mid] = ["garbage\n", f"(1000.5) can0 {mapped}#ZZ11\n", "(1000.5) can0 #00\n", "\n"]
    path.write_text("".join(lines))
    dec = setup.decoder()
    n = len(list(read_samples(path, dec)))
    acc = dec.acc
    assert acc.rejected["unreadable"] == 3 and acc.balanced()
    assert acc.read == len(frames) + 3 and n > 1000  # the frames after the damage were read too


def _damaged_lines(fmt: str, stamp: str, key: int) -> list[str]:
    """Lines of a .asc/.csv log that cannot be read: a bad id, bad data of the mapped id ``key``, ..."""
    if fmt == "asc":
        return [f" {stamp} 1  ZZ9             Rx   d 8 00 01 02 03 04 05 06 07\n",
                f" {stamp} 1  {key:X}             Rx   d 8 00 GG 02 03 04 05 06 07\n"]
    return ["garbage\n", f"{stamp},0xZZ9,0,0,0,8,AAECAwQFBgc=\n", f"{stamp},0x{key:x},0,0,0,8,AAECA\n",
            f"x{stamp},0x{key:x},0,0,0,8,AAECAwQFBgc=\n"]


@pytest.mark.parametrize("fmt", ["asc", "csv"])
def test_malformed_asc_and_csv_lines_are_counted_and_reading_goes_on(drive, fmt, tmp_path):
    """Our .asc/.csv readers count each damaged line and read on; python-can's (``fast=False``) stop at
    the first one, with the same samples and counts up to there."""
    _, setup, _, frames = drive
    path = tmp_path / f"drive.{fmt}"
    _write(frames, path)
    lines = path.read_text().splitlines(keepends=True)
    mid = len(lines) // 2
    stamp = lines[mid].split()[0] if fmt == "asc" else lines[mid].split(",")[0]
    bad = _damaged_lines(fmt, stamp, min(k for k in setup.decoder().plans if k < 0x800))
    lines[mid:mid] = bad
    path.write_text("".join(lines))
    dec, dec_ref = setup.decoder(), setup.decoder()
    fast = list(read_samples(path, dec))
    acc = dec.acc
    assert acc.rejected["unreadable"] == len(bad) and acc.balanced()
    assert acc.read == len(frames) + len(bad)  # the frames after the damage were read too
    slow = list(read_samples(path, dec_ref, fast=False))
    ref = dec_ref.acc
    assert ref.rejected["unreadable"] == 1 and ref.balanced() and ref.read < 0.6 * len(frames)
    assert 100 < len(slow) < len(fast) and fast[: len(slow)] == slow


def _edge_lines(key: int, t: float, data: str) -> list[str]:
    """candump lines of a mapped standard id ``key`` that the fast reader must read as one reads a line."""
    k3, k2 = f"{key:03X}", f"{key:02X}"
    other = f"{(key + 1) % 0x800:03X}"
    return [
        f"({t}) can0 {k3.lower()}#{data.lower()}",  # lower case: the same id
        f"({t}) can0 {k2}#{data}", f"({t}) can0 {k2}0#{data}",  # a prefix of an id, and an id it is a prefix of
        f"({t}) can0 0{k3}#{data}", f"({t}) can0 {key:08X}#{data}",  # 4 or 8 digits: extended ids
        f"({t}) can0 {key:09X}#{data}", f"({t}) can0 0x{key:08X}#{data}",  # 9/10 characters (not packed)
        f"({t}) can0 0x{k2}#{data}", f"({t}) can0 +{k2}#{data}", f"({t}) can0 {k3[:2]}_{k3[2:]}#{data}",
        f"({t})  can0 {k3}#{data}", f"({t}) can0  {k3}#{data}", f" ({t}) can0 {k3}#{data}",  # extra spaces
        f"({t})\tcan0\t{k3}#{data}", f"({t}) can0 {k3}#{data}\t R", f"({t}) can0 {k3}#{data} R x y",
        f"({t})  can0 {other}#{data}", f" ({t}) can0 {other}#{data}", f"({t}) can0 {other}#{data}  ",
        f"({t})  {other}#{data}", f" can0 {other}#{data}", f"({t})  {k3}#{data}", f" can0 {k3}#{data}",  # 2 tokens
        f"({t}) can0 {k3}#R", f"({t}) can0 {k3}#r8", f"({t}) can0 {k3}#{data[:2]}R", f"({t}) can0 {other}#0R",
        f"({t}) can0 {other}#r", f"({t}) can0 {k3}##1{data}", f"({t}) can0 {other}##1{data}", f"({t}) can0 {k3}###1",
        f"({t}) can0 20000080#0000000000000000", f"({t}) can0 20000080#R", f"({t}) can0 G{k3}#{data}",
        f"({t}) can0 #{data}", f"({t}) can0", "", "   ", f"({t}) can0 {k3} #{data}", f"({t}) can0 {k3}#{data}#",
        f"({t}) can0 {k3}\x00#{data}", f"({t}) can0 {k3}#{data}\x1c1", f"({t}) c!n0 {k3}#{data}",
        f"({t}) can0 {k3}#{data}\r", f"({t}) can0 {k3}#{data}\r\n({t}) can0 {other}#00",
    ]


def test_fast_candump_reader_equals_reading_line_by_line(drive, tmp_path):
    """Mapped ids in other spellings, separators, remote/FD/error frames, CR LF, non-ASCII bytes, lines
    across the reader's 1 MB chunks, a line longer than a chunk, a truncated last line."""
    _, setup, _, frames = drive
    path = tmp_path / "drive.log"
    _write(frames, path)
    base = path.read_text().splitlines()
    key = min(k for k in setup.decoder().plans if k < 0x800)
    mapped = next(line for line in base if f" {key:03X}#" in line)
    t, data = mapped.split()[0][1:-1], mapped.split()[2].partition("#")[2]
    edges = _edge_lines(key, float(t) + 1e-4, data)
    lines = []
    while len("\n".join(lines)) < 2_600_000:  # several chunks; the edge lines again in each
        lines += base[: len(base) // 3] + edges
    lines.insert(len(lines) // 2, "x" * 1_200_000)
    raw = ("\n".join(lines)).encode("latin-1")
    raw = raw.replace(b"c!n0", b"c\xffn0") + b"\r\n" + mapped[:-3].encode()  # CR LF, then no line end
    path.write_bytes(raw)
    calls = []
    one_line = CandumpReader.line

    def counted(self, line):
        calls.append(line)
        return one_line(self, line)

    ref, ref_acc = line_by_line(path, setup.decoder())
    dec = setup.decoder()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(CandumpReader, "line", counted)
        fast = list(CandumpReader(path, dec).samples())
    assert fast == ref and len(fast) > 1000
    assert dec.finish().as_dict() == ref_acc
    assert ref_acc["decoded"] > 1000 and ref_acc["remote_frames"] > 10 and ref_acc["error_frames"] > 10
    assert ref_acc["rejected"]["unreadable"] > 10 and ref_acc["per_id"][f"0x{key:08X}x"]
    assert len(calls) < 0.5 * ref_acc["frames_read"]  # the plain lines of unmapped ids were counted in bulk


@pytest.mark.parametrize("fmt", FORMATS)
def test_truncated_file_is_counted_not_fatal(drive, fmt, tmp_path):
    _, setup, _, frames = drive
    path = tmp_path / f"drive.{fmt}"
    kept = _write(frames, path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6) + 3])
    unraisable = []  # errors of destructors, which Python prints as a traceback after our one line
    hook, sys.unraisablehook = sys.unraisablehook, unraisable.append
    try:
        got = process_log(path, setup)
    except UserError as exc:  # a format whose index lives at the end (mf4) may be unreadable as a whole
        assert fmt == "mf4", exc
        assert "no CAN frames could be read" in str(exc) or "cannot open" in str(exc)
        del exc
        gc.collect()
        assert not unraisable, [(u.object, u.exc_value) for u in unraisable]
        return
    finally:
        sys.unraisablehook = hook
    acc = got.accounting
    assert acc.balanced()
    assert 0 < acc.read < len(kept)
    assert got.results


@pytest.mark.parametrize("content", [b"", b"\x00\x01garbage" * 50])
@pytest.mark.parametrize("fmt", ["log", "blf", "asc"])
def test_unreadable_log_is_one_clear_error(drive, fmt, content, tmp_path):
    _, setup, _, _ = drive
    path = tmp_path / f"bad.{fmt}"
    path.write_bytes(content)
    with pytest.raises(UserError) as info:
        process_log(path, setup)
    assert "\n" not in str(info.value) and "bad." in str(info.value)


def test_the_cars_own_speed_signal_stands_by_beside_the_front_wheels(tmp_path):
    """A car's own vehicle-speed signal is computed from its wheels (``simulated_drive`` encodes the mean of
    all four). In a power oversteer on a dry road (φ 0.9) it climbs with the spinning rear wheels: fused
    beside them (``vehicle_speed.use: always``) it pulls the estimated v_x up by over 1 m/s for two cycles
    and splits the skid-risk event in two (the README's fleet example, van-03). By default it stands by
    while the front wheels are fresh: one event, v_x steady."""
    setup, _, frames = simulated_drive("bmw_e9x", seed=9)
    path = tmp_path / "drive.log"
    _write(frames, path)
    runs = {use: process_log(path, dataclasses.replace(setup, params={**setup.params, "phi": 0.9,
                                                                          "vehicle_speed.use": use}))
            for use in ("fallback", "always")}

    def jump(run) -> float:
        v = [r.v_x for r in run.results if r.valid]
        return max(abs(b - a) for a, b in itertools.pairwise(v))

    fallback, always = runs["fallback"], runs["always"]
    assert fallback.monitor_counts["vehicle_speed"]["standby"] > 0.9 * fallback.monitor_counts["vehicle_speed"][
        "received"]
    assert len(fallback.events) == 1 and jump(fallback) < 0.5
    assert len(always.events) == 2 and jump(always) > 1.0
