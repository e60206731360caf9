"""CAN decoding: precompiled extraction vs cantools, units and signs, accounting, map mistakes."""

from __future__ import annotations

import math
import random
import textwrap

import cantools
import pytest

from skid_monitor.can.config import resolve
from skid_monitor.can.decoder import Decoder
from skid_monitor.can.profiles import load_dbc, load_profile, profile_names
from skid_monitor.can.signal_map import parse_signal_map
from skid_monitor.core import params as sm_params
from skid_monitor.core.samples import Acceleration, Steering, VehicleSpeed, WheelSpeeds, YawRate
from skid_monitor.errors import UserError


def test_shipped_profiles_load_and_resolve_against_their_dbc():
    assert {"bmw_e9x", "toyota"} <= set(profile_names())
    for name in ("bmw_e9x", "toyota"):
        setup = resolve(profile=name)
        assert setup.dbc_path.is_file()
        assert {"wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "yaw_rate"} <= setup.smap.inputs()
    assert resolve(profile="toyota").params["drive"] in ("front", "all")  # the RAV4 is not rear-drive
    assert resolve(profile="bmw_e9x").params["drive"] == "rear"
    assert resolve(profile="bmw_e9x").warnings  # the assumed yaw-rate scale is said out loud


@pytest.mark.parametrize("name", ["bmw_e9x", "toyota"])
def test_fast_extraction_equals_cantools_decode_message(name):
    setup = resolve(profile=name)
    dec = setup.decoder()
    rng = random.Random(5)
    for key, plan in dec.plans.items():
        assert not plan.fallback  # the shipped profiles use the precompiled path
        for _ in range(3000):
            data = bytes(rng.getrandbits(8) for _ in range(plan.length))
            ref = setup.db.decode_message(key, data, decode_choices=False)
            ours = dec.physical(key, data)
            for sig, v in ours.items():
                assert v == ref[sig], (plan.name, sig, data.hex())


def _frame(db, name, values):
    msg = db.get_message_by_name(name)
    full = {s.name: 0 for s in msg.signals}
    full.update(values)
    return msg.frame_id, msg.encode(full, strict=False)


def test_toyota_units_and_signs():
    setup = resolve(profile="toyota")
    dec, db, p = setup.decoder(), setup.db, setup.params
    fid, data = _frame(db, "WHEEL_SPEEDS", {"WHEEL_SPEED_FL": 36.0, "WHEEL_SPEED_FR": 72.0,
                                            "WHEEL_SPEED_RL": 18.0, "WHEEL_SPEED_RR": 0.0})
    (w,) = dec.frame(12.5, fid, data)
    r = p["vehicle.wheel_radius"]
    assert isinstance(w, WheelSpeeds) and w.t == 12.5
    assert w.fl == pytest.approx(10.0 / r, abs=1e-6) and w.fr == pytest.approx(20.0 / r, abs=1e-6)
    assert w.rl == pytest.approx(5.0 / r, abs=1e-6) and w.rr == pytest.approx(0.0, abs=1e-6)
    fid, data = _frame(db, "STEER_ANGLE_SENSOR", {"STEER_ANGLE": 9.0, "STEER_FRACTION": 0.3})
    (s,) = dec.frame(1.0, fid, data)
    assert isinstance(s, Steering) and s.angle == pytest.approx(math.radians(9.3))  # summed, in rad
    fid, data = _frame(db, "KINEMATICS", {"YAW_RATE": 522 * 0.244 - 125, "ACCEL_Y": 1.0, "ACCEL_X": -2.0})
    out = dec.frame(1.0, fid, data)
    yaw = next(x for x in out if isinstance(x, YawRate))
    acc = next(x for x in out if isinstance(x, Acceleration))
    assert yaw.r == pytest.approx(math.radians(522 * 0.244 - 125), abs=1e-9)  # raw 522: +2.37 deg/s
    assert acc.ay == pytest.approx(1.0, abs=0.036) and acc.ax == pytest.approx(-2.0, abs=0.036)
    fid, data = _frame(db, "SPEED", {"SPEED": 90.0})
    (v,) = dec.frame(1.0, fid, data)
    assert isinstance(v, VehicleSpeed) and v.v == pytest.approx(25.0)


def test_bmw_units():
    setup = resolve(profile="bmw_e9x")
    dec, db, p = setup.decoder(), setup.db, setup.params
    fid, data = _frame(db, "WheelSpeeds", {"Wheel_FL": 36.0, "Wheel_FR": 36.0, "Wheel_RL": 36.0, "Wheel_RR": 36.0})
    (w,) = dec.frame(0.0, fid, data)
    assert w.rr == pytest.approx(10.0 / p["vehicle.wheel_radius"], rel=1e-9)
    fid, data = _frame(db, "SteeringWheelAngle", {"SteeringPosition": -90.0})
    (s,) = dec.frame(0.0, fid, data)
    assert s.angle == pytest.approx(math.radians(-90.0), abs=math.radians(0.043))
    fid, data = _frame(db, "Speed", {"YawRate": 200, "VehicleSpeed": 51.5})
    out = dec.frame(0.0, fid, data)
    yaw = next(x for x in out if isinstance(x, YawRate))
    assert yaw.r == pytest.approx(math.radians(200 * 0.05))  # the profile's assumed 0.05 deg/s per bit


DBC_SPLIT = textwrap.dedent("""\
    VERSION ""
    BS_:
    BU_: XXX
    BO_ 256 FRONT: 4 XXX
     SG_ FL : 0|16@1+ (0.01,0) [0|300] "km/h" XXX
     SG_ FR : 16|16@1+ (0.01,0) [0|300] "km/h" XXX
    BO_ 257 REAR: 4 XXX
     SG_ RL : 0|16@1+ (0.01,0) [0|300] "km/h" XXX
     SG_ RR : 16|16@1+ (0.01,0) [0|300] "km/h" XXX
    BO_ 258 YAW: 2 XXX
     SG_ R : 7|16@0- (0.01,0) [-300|300] "deg/s" XXX
    """)


def _split_decoder():
    db = cantools.database.load_string(DBC_SPLIT, database_format="dbc", strict=False)
    smap = parse_signal_map({"signals": [
        {"message": "FRONT", "signal": "FL", "input": "wheel_fl"},
        {"message": "FRONT", "signal": "FR", "input": "wheel_fr"},
        {"message": 0x101, "signal": "RL", "input": "wheel_rl", "unit": "m/s", "factor": 1 / 3.6},
        {"message": "0x101", "signal": "RR", "input": "wheel_rr"},
        {"message": "YAW", "signal": "R", "input": "yaw_rate", "sign": -1},
    ]})
    return db, Decoder(db, smap, sm_params.defaults())


def test_wheels_in_separate_frames_are_combined_latest_value_nan_until_known():
    db, dec = _split_decoder()
    r = sm_params.defaults()["vehicle.wheel_radius"]
    (a,) = dec.frame(1.0, 256, db.encode_message("FRONT", {"FL": 36.0, "FR": 36.0}))
    assert a.fl == pytest.approx(10 / r) and math.isnan(a.rl) and math.isnan(a.rr)
    (b,) = dec.frame(1.01, 257, db.encode_message("REAR", {"RL": 72.0, "RR": 72.0}))
    assert b.t == 1.01 and b.fl == pytest.approx(10 / r) and b.rl == pytest.approx(20 / r)
    assert b.rr == pytest.approx(20 / r)
    (y,) = dec.frame(1.02, 258, db.encode_message("YAW", {"R": 10.0}))
    assert y.r == pytest.approx(-math.radians(10.0))  # sign -1 from the map; big-endian signed signal


def test_accounting_every_frame_in_exactly_one_count():
    db, dec = _split_decoder()
    good = db.encode_message("FRONT", {"FL": 36.0, "FR": 36.0})
    dec.frame(0.0, 256, good)
    dec.frame(0.0, 256, good[:3])  # wrong length
    dec.frame(0.0, 256, good + b"\0")  # wrong length
    dec.frame(0.0, 256, b"\xff\xff\xff\xff")  # 655 km/h: out of range
    dec.frame(float("nan"), 256, good)  # non-finite stamp
    dec.frame(0.0, 0x7FF, b"")  # unmapped
    dec.frame(0.0, 0x7FF, b"\x01")
    acc = dec.finish()
    assert acc.read == 7 and acc.decoded == 1 and acc.ignored == 2
    assert acc.rejected == {"length": 2, "range": 1, "nonfinite": 1}
    assert acc.balanced()
    assert acc.per_id[256] == {"decoded": 1, "rejected_length": 2, "rejected_range": 1, "rejected_nonfinite": 1}
    assert acc.per_id[0x7FF] == {"ignored": 2}


@pytest.mark.parametrize("entry, match", [
    ({"message": "FRONT", "signal": "FL", "input": "wheel_xx"}, "input must be one of"),
    ({"message": "NOPE", "signal": "FL", "input": "wheel_fl"}, "not in the DBC"),
    ({"message": "FRONT", "signal": "NOPE", "input": "wheel_fl"}, "no signal"),
    ({"message": "FRONT", "signal": "FL", "input": "yaw_rate"}, "cannot feed"),
    ({"message": "FRONT", "signal": "FL", "input": "wheel_fl", "unit": "furlong"}, "unknown"),
    ({"message": "FRONT", "signal": "FL", "input": "wheel_fl", "sign": 2}, "sign must be"),
    ({"message": "FRONT", "signal": "FL", "input": "steering_wheel_angle", "unit": "deg"}, "steering_ratio"),
])
def test_signal_map_mistakes_are_one_line_user_errors(entry, match):
    db = cantools.database.load_string(DBC_SPLIT, database_format="dbc", strict=False)
    with pytest.raises(UserError, match=match) as info:
        Decoder(db, parse_signal_map({"signals": [entry]}), sm_params.defaults())
    assert "\n" not in str(info.value)


def test_profile_overlay_applies_unless_the_user_overrides(tmp_path):
    assert resolve(profile="toyota").params["steering_ratio"] == load_profile("toyota").params["steering_ratio"]
    f = tmp_path / "p.yaml"
    f.write_text("skid_monitor:\n  ros__parameters:\n    steering_ratio: 15.5\n    drive: rear\n")
    s = resolve(profile="toyota", params_file=f, overrides={"phi": 0.4})
    assert s.params["steering_ratio"] == 15.5 and s.params["drive"] == "rear" and s.params["phi"] == 0.4
    f.write_text("skid_monitor:\n  ros__parameters:\n    can:\n      profile: bmw_e9x\n")
    assert resolve(params_file=f).source == "profile bmw_e9x"  # can.profile from the parameter file
    with pytest.raises(UserError, match="unknown CAN profile"):
        resolve(profile="lada")
    with pytest.raises(UserError, match="either --profile"):
        resolve(profile="toyota", dbc="x.dbc", signals="y.yaml")


def test_toyota_dbc_needs_non_strict_loading():
    path = resolve(profile="toyota").dbc_path
    with pytest.raises(Exception):  # noqa: B017 - cantools' own error type for strict mode
        cantools.database.load_file(str(path), strict=True)
    assert load_dbc(path).get_message_by_name("WHEEL_SPEEDS").frame_id == 0xAA
