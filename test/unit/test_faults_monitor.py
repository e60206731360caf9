"""Faults through the pure Monitor on simulated drives: what the flag and the diagnostics say.

Drives: ``standard_steady_bend`` (μ 0.5, 15 m/s, no skid: status ok from ~0.7 s) and
``standard_power_oversteer`` (μ 0.3: the flag is up while the rear breaks away). Each fault is
injected into the sample stream; the checks read the CycleResult and the /diagnostics key values
built from it (``ros_io.diagnostic_values``), i.e. what a user of the node sees.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import pytest

from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.result import Level, PhiSource, Status
from skid_monitor.core.samples import CHANNEL_NAMES, Channel, RoadFriction
from skid_monitor.errors import ParameterError
from skid_monitor.io import messages as ros_io
from skid_monitor.sim import simulator as sim


@cache
def drive(name: str):
    scenario = {"bend": sim.standard_steady_bend, "oversteer": sim.standard_power_oversteer}[name]()
    run = sim.simulate(scenario)
    return tuple(run.samples), run.params()


def results(samples, params, monitor: Monitor | None = None) -> dict[float, object]:
    return {round(r.t, 2): r for r in run_offline(samples, params if monitor is None else None, monitor)}


def diag(r) -> dict[str, str]:
    return dict(ros_io.diagnostic_values(r))


def flagged_window(res) -> tuple[float, float]:
    ts = [t for t, r in res.items() if r.skid_risk]
    return min(ts), max(ts)


CHANNELS = [Channel.WHEELS, Channel.YAW_RATE, Channel.STEERING, Channel.ACCEL]


@pytest.mark.parametrize("channel", CHANNELS, ids=[CHANNEL_NAMES[c] for c in CHANNELS])
def test_input_dropout_forces_flag_false_names_the_input_and_recovers(channel):
    samples, params = drive("oversteer")
    clean = results(samples, params)
    t_on, t_off = flagged_window(clean)
    assert t_off - t_on > 1.0  # the drive does flag: a dropout has something to switch off
    gap0, gap1 = t_on + 0.2, t_on + 0.9
    cut = [s for s in samples if not (s.channel == channel and gap0 <= s.t < gap1)]
    res = results(cut, params)
    name = CHANNEL_NAMES[channel]
    timeout = float(Monitor(params).params["input_timeout"])
    inside = [r for t, r in res.items() if gap0 + timeout + 0.02 <= t < gap1]
    assert inside
    for r in inside:
        assert r.status == Status.STALE and r.level == Level.STALE, (r.t, r.status)
        assert name in r.stale and not r.skid_risk
        d = diag(r)
        assert d["status"] == "stale" and name in d["stale inputs"].split(",") and d["skid_risk"] == "false"
        assert name in ros_io.diagnostic_message(r)
    assert any(clean[round(r.t, 2)].skid_risk for r in inside)  # without the fault the flag was up
    # back: not stale any more within a few cycles of the input's return
    after = [r for t, r in res.items() if gap1 + 0.05 <= t < gap1 + 0.5]
    assert after and all(name not in r.stale for r in after)
    assert all(r.status != Status.STALE for r in after)


@pytest.mark.parametrize("channel", CHANNELS, ids=[CHANNEL_NAMES[c] for c in CHANNELS])
def test_dropout_on_a_plain_bend_returns_to_ok(channel):
    samples, params = drive("bend")
    gap0, gap1 = 3.0, 4.0
    res = results([s for s in samples if not (s.channel == channel and gap0 <= s.t < gap1)], params)
    assert res[3.5].status == Status.STALE and CHANNEL_NAMES[channel] in res[3.5].stale
    late = [r for t, r in res.items() if t >= gap1 + 1.0]
    assert late and all(r.status == Status.OK and r.level == Level.OK and not r.stale for r in late), \
        sorted({(r.status, r.stale) for r in late})


def test_time_jump_back_resets_the_filter_cleanly():
    """A looped bag: the drive, then the same drive again from its first stamp."""
    samples, params = drive("bend")
    t_end = samples[-1].t
    m = Monitor(params)
    out = list(run_offline(list(samples) + list(samples), monitor=m))
    k = next(i for i in range(1, len(out)) if out[i].t < out[i - 1].t - 1.0)  # first cycle after the jump
    after = out[k:]
    assert after[0].t < 1.0 <= t_end
    reset = [r for r in after if r.t <= after[0].t + 0.3]
    assert reset and all(r.status == Status.FILTER_RESET and r.level == Level.WARN for r in reset), \
        [(r.t, r.status, r.stale) for r in reset]
    assert all(not r.stale and not r.skid_risk for r in reset)
    assert "reset" in ros_io.diagnostic_message(reset[0])
    # then the second lap behaves like the first
    first = {round(r.t, 2): r for r in out[:k]}
    late = [r for r in after if r.t >= 2.0]
    assert late and all(r.status == first[round(r.t, 2)].status for r in late)
    assert max(abs(r.v_x - first[round(r.t, 2)].v_x) for r in late) < 0.2
    counts = m.counts()
    assert all(c["received"] == c["used"] + sum(v for n, v in c.items() if n.startswith("rejected"))
               + c["buffered"] + c.get("standby", 0) for c in counts.values())


@pytest.mark.parametrize("learn", [False, True])
def test_road_friction_topic_overrides_phi_then_goes_stale_and_falls_back(learn):
    """Stale, φ falls back to the parameter (friction.learn off) or to the friction learned from the
    drive, which took the told value as a reading and relaxes from it toward the parameter."""
    samples, params = drive("bend")
    phi_param = float(params["phi"])
    extra = [RoadFriction(round(1.0 + 0.1 * k, 3), 0.25) for k in range(21)]  # 1.0 … 3.0 s at 10 Hz
    m = Monitor({**params, "friction.learn": learn})
    timeout = float(m.params["friction_timeout"])
    res = results(sorted([*samples, *extra], key=lambda s: s.t), None, m)
    assert res[0.8].phi_source != PhiSource.TOLD and (res[0.8].phi == phi_param or learn)
    assert res[2.0].phi == 0.25 and diag(res[2.0])["phi"] == "0.25" and res[2.0].phi_source == PhiSource.TOLD
    assert res[3.0 + timeout - 0.05].phi == 0.25  # fresh for friction_timeout after the last message
    late = [res[round(t, 2)] for t in (3.0 + timeout + 0.05, 6.0)]
    for r in late:
        assert r.status == Status.OK and not r.stale  # not a required input
        if learn:
            assert r.phi_source == PhiSource.LEARNED and 0.25 < r.phi < phi_param
        else:
            assert r.phi == phi_param and r.phi_source == PhiSource.PRIOR
    assert late[0].phi <= late[1].phi  # relaxing toward the prior
    # the grip changes the answer: V_Xstab with φ = 0.25 differs from the parameter's
    assert res[2.0].v_xstab != res[6.0].v_xstab
    assert m.counts()["road_friction"]["used"] == len(extra)


def test_parameters_changed_mid_drive():
    samples, params = drive("bend")
    m = Monitor({**params, "friction.learn": False})  # φ as the parameter says, nothing learned
    mid = [s for s in samples if s.t < 4.0]
    rest = [s for s in samples if s.t >= 4.0]
    before = list(run_offline(mid, monitor=m))[-1]
    assert before.status == Status.OK and before.phi == params["phi"]
    with pytest.raises(ParameterError, match="phi"):
        m.set_params({"phi": -1.0})
    assert m.params["phi"] == params["phi"]  # a refused value leaves the old one in force
    m.set_params({"phi": 0.2})
    after = list(run_offline(rest, monitor=m))
    assert after and all(r.phi == 0.2 for r in after)
    assert all(r.status in (Status.OK, Status.FILTER_RESET) for r in after[5:])
    ref = results(samples, params)
    assert any(r.v_xstab != ref[round(r.t, 2)].v_xstab for r in after)  # the model uses the new φ
    m.set_params({"drive": "front"})
    front = list(run_offline([replace(s, t=s.t + 8.0) for s in samples if s.t >= 1.0], monitor=m))
    late = [r for r in front if r.t > 10.0]
    assert late and all(r.status == Status.OUTSIDE_MODEL and r.level == Level.WARN for r in late)
    assert "rear" in late[0].message and diag(late[0])["status"] == "outside_model"


def test_nan_and_inf_inputs_are_rejected_and_counted_not_used():
    samples, params = drive("bend")
    bad = []
    for s in samples:
        if 3.0 <= s.t < 3.5 and s.channel == Channel.YAW_RATE:
            s = replace(s, r=math.nan)
        elif 3.0 <= s.t < 3.5 and s.channel == Channel.STEERING:
            s = replace(s, angle=math.inf)
        bad.append(s)
    m = Monitor(params)
    res = results(bad, None, m)
    c = m.counts()
    n_yaw = sum(1 for s in samples if 3.0 <= s.t < 3.5 and s.channel == Channel.YAW_RATE)
    assert c["yaw_rate"]["rejected_nonfinite"] == n_yaw
    assert c["steering_angle"]["rejected_nonfinite"] == n_yaw
    r = res[3.45]
    assert r.status == Status.STALE and {"yaw_rate", "steering_angle"} <= set(r.stale) and not r.skid_risk
    assert all(math.isfinite(x.v_x) for x in res.values() if x.valid)
    assert res[4.5].status == Status.OK


def test_out_of_order_and_duplicate_samples():
    samples, params = drive("bend")
    shuffled = list(samples)
    # swap neighbours pairwise (late by ≤ 10 ms) and duplicate every 50th sample
    for i in range(0, len(shuffled) - 1, 2):
        shuffled[i], shuffled[i + 1] = shuffled[i + 1], shuffled[i]
    shuffled = [x for i, s in enumerate(shuffled) for x in ((s, s) if i % 50 == 0 else (s,))]
    m = Monitor(params)
    res = results(shuffled, None, m)
    ref = results(samples, params)
    late = [t for t in res if t >= 2.0]
    assert all(res[t].status == Status.OK for t in late)
    assert max(abs(res[t].v_x - ref[t].v_x) for t in late) < 0.05
    c = m.counts()
    assert sum(x["received"] for x in c.values()) == len(shuffled)


@pytest.mark.parametrize(("channel", "field", "value"), [
    (Channel.ACCEL, "ay", 1000.0), (Channel.ACCEL, "ax", 1e6), (Channel.ACCEL, "ay", 1e308),
    (Channel.STEERING, "angle", 100.0), (Channel.STEERING, "angle", -1e6),
    (Channel.WHEELS, "rl", 1e6), (Channel.WHEELS, "fl", 1e308), (Channel.YAW_RATE, "r", 1e3),
])
def test_one_absurd_sample_is_rejected_and_leaves_the_flag_alone(channel, field, value):
    """A single corrupted sample (bad scaling, bit error) beyond any physical range, in the middle of
    the flagged part of a power-oversteer drive: rejected and counted; flag and status unchanged."""
    samples, params = drive("oversteer")
    clean = results(samples, params)
    t_on, _ = flagged_window(clean)
    i = next(i for i, s in enumerate(samples) if s.channel == channel and s.t >= t_on + 0.3)
    bad = list(samples)
    bad[i] = replace(bad[i], **{field: value})
    m0 = Monitor(params)
    results(samples, None, m0)
    c0 = m0.counts()[CHANNEL_NAMES[channel]]  # the clean drive's own rejections (its end: a spun car)
    m = Monitor(params)
    res = results(bad, None, m)
    c = m.counts()[CHANNEL_NAMES[channel]]
    assert c["used"] == c0["used"] - 1, (c, c0)
    assert c.get("rejected_implausible", 0) == c0.get("rejected_implausible", 0) + 1, (c, c0)
    assert sum(v for k, v in c.items() if k.startswith("rejected")) == sum(
        v for k, v in c0.items() if k.startswith("rejected")) + 1, (c, c0)
    flips = [t for t in clean if res[t].skid_risk != clean[t].skid_risk]
    assert not flips, flips
    assert all(res[t].status == clean[t].status for t in clean)


def test_one_stray_old_stamp_is_rejected_and_changes_nothing():
    samples, params = drive("oversteer")
    clean = results(samples, params)
    i = len(samples) // 2
    stray = replace(samples[i], t=samples[i].t - 5.0)  # older than estimator.time_jump_back
    res = results((*samples[:i], stray, *samples[i:]), params)
    assert res.keys() == clean.keys()
    assert all(res[t].skid_risk == clean[t].skid_risk and res[t].status == clean[t].status for t in clean)
    m = Monitor(params)
    list(run_offline((*samples[:i], stray, *samples[i:]), None, m))
    assert m.counts()[CHANNEL_NAMES[stray.channel]].get("rejected_too_old") == 1


def test_absurd_forward_stamp_is_bounded_not_a_hang():
    samples, params = drive("bend")
    absurd = replace(samples[-1], t=samples[-1].t + 1e8)  # a corrupt log line, ~3 years ahead
    m = Monitor(params)
    out = list(run_offline((*samples, absurd), None, m))
    clean = list(run_offline(samples, params))
    rate = float(m.params["rate_hz"])
    from skid_monitor.core.monitor import OFFLINE_MAX_GAP

    assert len(out) <= len(clean) + OFFLINE_MAX_GAP * rate + 2
    silent = [r for r in out if clean[-1].t + 1.0 < r.t < clean[-1].t + OFFLINE_MAX_GAP]
    assert silent and all(r.status == Status.STALE and not r.skid_risk for r in silent)
    c = m.counts()
    assert sum(v for ch in c.values() for key, v in ch.items() if key != "received") == sum(
        ch["received"] for ch in c.values())


@pytest.mark.parametrize("phi", [0.8, 0.02, 1e-9])
def test_accelerometer_stuck_at_zero_in_a_bend_never_raises(phi):
    """An accelerometer reading 0 (a stuck CAN signal) while the car turns at 15 m/s, 0.2 rad/s: the
    friction in use it implies is 0, which says nothing about the road: φ stays the parameter's (the
    tyre model's peak D = μ·F_z would divide by 0), a low or tiny φ included. Every cycle comes out."""
    from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

    samples, t = [], 1000.0
    for _ in range(500):
        samples += [WheelSpeeds(t, *[15 / 0.29] * 4), YawRate(t, 0.2), Acceleration(t, 0.0, 0.0), Steering(t, 0.05)]
        t += 0.01
    monitor = Monitor({"phi": phi})
    res = list(run_offline(samples, monitor=monitor))
    assert len(res) == 500 and all(r.valid for r in res[1:])
    assert all(r.phi == phi for r in res)
    assert monitor.counts()["acceleration"]["used"] == 500
