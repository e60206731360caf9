"""The fast output bag (records packed straight into rosbags' pending mcap chunk, CDR packed
by hand) writes the same files, byte for byte, as every message through rosbags; the result table
the same text as before (floats with repr); the replay's read-ahead keeps the items before an error."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import pytest

from skid_monitor.bag.writer import OutputBag, diagnostic_array, diagnostic_array_cdr, typestore
from skid_monitor.core.result import CycleResult, Level, Status


def _results(n: int, every_diag: bool) -> list[CycleResult]:
    out = []
    for i in range(n):
        nan_some = i % 7 == 3
        out.append(CycleResult(
            t=1_767_225_600.0 + i * 0.01, v_x=10.0 + i * 1e-3, omega_z=0.1, slip_ratio=math.nan if nan_some else 0.02,
            front_slip_angle=-0.01 * i, rear_slip_angle=0.0, sideslip_angle=math.inf if i % 11 == 0 else 1e-3,
            phi=0.8, epsilon_z=math.nan if i % 5 == 0 else 0.5, v_xstab=math.inf if i % 3 else 25.0,
            raw_risk=i % 4 == 0, skid_risk=i % 6 == 0,
            status=(Status.OK, Status.STALE)[i % 2] if every_diag else Status.OK,
            level=Level.WARN if i % 9 == 0 else Level.OK,
            message="ünïcode, \"quoted\"" if i % 13 == 0 else "",
            stale=("imu", "steering_angle") if i % 10 == 1 else (),
            extras={"x": 1.0} if i % 17 == 0 else {}))
    return out


@pytest.mark.parametrize("n, every_diag", [(300, False), (2500, True)])  # the second one fills > 1 chunk
def test_fast_output_bag_is_byte_identical_to_rosbags_writes(tmp_path, n, every_diag):
    res = _results(n, every_diag)
    res.insert(n // 2, replace(res[n // 2], t=res[n // 2].t - 5.0))  # a time going back
    files = {}
    for fast in (True, False):
        path = tmp_path / str(fast) / "bag"  # the same name: the bag's file names are inside its files
        with OutputBag(path, fast=fast) as ob:
            assert ob.fast is fast
            for r in res:
                ob.write(r)
        files[fast] = {p.name: p.read_bytes() for p in path.iterdir()}
    assert set(files[True]) == {"metadata.yaml", "bag.mcap"}
    assert files[True] == files[False]
    ref_mcap = files[False]["bag.mcap"]
    if every_diag:
        assert len(ref_mcap) > 2**20  # really more than one chunk


@pytest.mark.parametrize("n, every_diag, sizes", [
    (300, False, [97]),  # batches that do not divide the drive
    (2500, True, [1, 256, 0, 1000]),  # > 1 chunk, a chunk full inside a batch; an empty batch
    (1, True, [256]),
])
def test_batches_write_the_files_of_rosbags_writes(tmp_path, n, every_diag, sizes):
    """``OutputBag.write_batch`` on batches of any size, mixed with ``write`` of single cycles, with
    blind cycles (STALE, ERROR) among them: the files, byte for byte, of every message through
    rosbags' ``Writer.write``."""
    res = [replace(r, level=Level.STALE) if i % 23 == 5 else
           replace(r, valid=False, level=Level.ERROR) if i % 29 == 7 else r
           for i, r in enumerate(_results(n, every_diag))]
    if n > 2:
        res.insert(n // 2, replace(res[n // 2], t=res[n // 2].t - 5.0))  # a time going back
    files = {}
    for mode in ("reference", "batches"):
        path = tmp_path / mode / "bag"
        with OutputBag(path, fast=mode == "batches") as ob:
            if mode == "reference":
                for r in res:
                    ob.write(r)
            else:
                i, k = 0, 0
                while i < len(res):
                    size = sizes[k % len(sizes)]
                    ob.write_batch(res[i:i + size])
                    i += size
                    if k % 3 == 2 and i < len(res):  # now and then one cycle alone
                        ob.write(res[i])
                        i += 1
                    k += 1
        files[mode] = {p.name: p.read_bytes() for p in path.iterdir()}
    assert files["batches"] == files["reference"]


def test_state_encoder_is_cycle_messages_skid_state():
    """``io.outputs.StateEncoder`` (the output bag's skid_state) gives the bytes of ``cycle_messages``
    (the node's, the reference) for any status, message, reason and φ source text: empty, quoted,
    non-ASCII, over 255 bytes, and the same text again (its caches)."""
    from skid_monitor.io import messages as ros_io
    from skid_monitor.io import outputs

    texts = ["", "r", "ω rule", "x" * 300, "φ" * 130, "learned"]
    enc = outputs.StateEncoder("/car1/skid_monitor: skid state", "hw ω")
    for i, r in enumerate(_results(400, True) * 2):
        r = replace(r, reason=texts[i % 6], phi_source=texts[(i // 6) % 6], status=texts[(i // 36) % 6] or r.status,
                    phi_std=(math.nan, 0.0, 0.45)[i % 3], rear_slip_angle=-1e-300 * i)
        t_ns = round(r.t * 1e9) + i
        msg = ros_io.diagnostic_message(r)
        ref = dict(outputs.cycle_messages(r, t_ns, enc.state_name, msg, "hw ω", "base_link"))["skid_state"]
        assert enc.cdr(r, t_ns, msg) == ref, i


def test_diagnostic_array_cdr_is_what_rosbags_serializes():
    ts = typestore()
    for i, r in enumerate(_results(40, True)):
        t_ns = round(r.t * 1e9) + i
        ref = bytes(ts.serialize_cdr(diagnostic_array(ts.types, r, t_ns), "diagnostic_msgs/msg/DiagnosticArray"))
        assert diagnostic_array_cdr(r, t_ns) == ref


def test_any_diagnostic_array_packs_as_rosbags_serializes_it():
    """io.outputs.diagnostic_array_cdr on statuses of any text — empty, ASCII, non-ASCII (ω, φ, an
    emoji: UTF-8 of 2–4 bytes), 254–300 bytes long, any count — is rosbags' serialization, byte for byte."""
    import random

    from skid_monitor.io.outputs import diagnostic_array_cdr as pack

    ts = typestore()
    T = ts.types
    rng = random.Random(11)
    alphabet = "abcXYZ_ 0.9|ω_z|φσ°δ€😀"

    def text() -> str:
        return "".join(rng.choice(alphabet) for _ in range(rng.choice([0, 1, 3, 60, 127, 254, 255, 256, 300])))

    for i in range(300):
        statuses = [(rng.randrange(4), text(), text(), text(), [(text(), text()) for _ in range(rng.randrange(4))])
                    for _ in range(rng.randrange(3))]
        frame_id = rng.choice(["", "base_link", "ω"])
        t_ns = rng.randrange(0, 2**31 * 10**9)
        msg = T["diagnostic_msgs/msg/DiagnosticArray"](
            header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9,
                                                                                 nanosec=t_ns % 10**9),
                                            frame_id=frame_id),
            status=[T["diagnostic_msgs/msg/DiagnosticStatus"](
                level=level, name=name, message=message, hardware_id=hw,
                values=[T["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in values])
                for level, name, message, hw, values in statuses])
        ref = bytes(ts.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))
        assert pack(t_ns, statuses, frame_id) == ref, (i, statuses)


def _old_num(x: float) -> str:  # the formatting of the hand-written CsvWriter before
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def _old_row(r: CycleResult) -> list[str]:
    """The row as text, as it was written before the table went through csv.writer with floats."""
    return [_old_num(r.t), _old_num(r.v_x), _old_num(r.omega_z), _old_num(r.slip_ratio),
            _old_num(r.front_slip_angle), _old_num(r.sideslip_angle), _old_num(r.phi), _old_num(r.epsilon_z),
            _old_num(r.v_xstab), "1" if r.skid_risk else "0", r.status, "1" if r.raw_risk else "0",
            _old_num(r.rear_slip_angle), r.level.name, r.message, r.reason,
            _old_num(r.phi_std), r.phi_source]  # the φ's σ and source, appended since


def test_csv_is_what_csv_writer_writes_for_the_rows():
    import csv
    import io

    from skid_monitor.io.table import COLUMNS, TableWriter, row

    res = _results(200, True)
    odd = ["a,b", 'say "x"', "line\nbreak", "cr\r", " lead", "", "ü ω_z", "tab\tx", "'"]
    res = [replace(r, message=odd[i % len(odd)], status=odd[(i + 3) % len(odd)] if i % 5 == 0 else r.status,
                   t=-0.0 if i == 7 else (-math.inf if i == 8 else r.t), phi=1 if i == 9 else r.phi,
                   phi_std=(math.nan, 0.0, 0.45, 1)[i % 4], phi_source=("told", "learned", "prior")[i % 3])
           for i, r in enumerate(res)]
    got, ref = io.StringIO(), io.StringIO()
    w = TableWriter(got)
    ref_w = csv.writer(ref, lineterminator="\n")
    ref_w.writerow(COLUMNS)
    for r in res:
        w.write(r)
        ref_w.writerow(_old_row(r))
        floats = [getattr(r, c) for c in ("t", "v_x", "omega_z", "slip_ratio", "front_slip_angle",
                                          "sideslip_angle", "phi", "epsilon_z", "v_xstab")]
        assert [repr(x) for x in row(r)[:9]] == [_old_num(x) for x in floats]
        assert repr(row(r)[12]) == _old_num(r.rear_slip_angle)
    assert got.getvalue() == ref.getvalue()
    batches = io.StringIO()  # the same rows in batches of uneven sizes, one of them empty
    w = TableWriter(batches)
    for i, j in itertools.pairwise([0, 1, 1, 70, 199, 200]):
        w.write_batch(res[i:j])
    assert batches.getvalue() == ref.getvalue()


def test_read_ahead_keeps_the_items_before_an_error():
    from skid_monitor.io.batches import batched, read_ahead

    def items():
        yield from range(5)
        raise ValueError("truncated")

    got = []
    with pytest.raises(ValueError, match="truncated"):
        for x in read_ahead(items(), 3):
            got.append(x)
    assert got == [0, 1, 2, 3, 4]
    assert list(batched(range(7), 3)) == [[0, 1, 2], [3, 4, 5], [6]] and list(batched([], 3)) == []
