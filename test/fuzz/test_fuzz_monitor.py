"""Fuzz: random and mutated sample streams through the pure Monitor.

Properties (every example is bounded in time, SIGALRM):
- never raises, whatever the values (NaN, ±Inf, 1e308) or stamps (0, negative, duplicates, jumps back,
  jumps of hours);
- a cycle with ``valid=True`` has finite state outputs; ε_z and V_Xstab are NaN only when the model
  was not evaluated (not moving / not rotating); the flag is false when invalid or stale;
- every pushed sample is counted exactly once: received = used + rejected_* + buffered, per channel.
SKID_LONG=1 raises the example counts.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import replace
from functools import lru_cache

import pytest
from bounded import bounded
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from skid_monitor.core.monitor import Monitor, run_offline
from skid_monitor.core.result import Level, Status
from skid_monitor.core.samples import (
    CHANNEL_NAMES,
    Acceleration,
    RoadFriction,
    Steering,
    VehicleSpeed,
    WheelSpeeds,
    YawRate,
)

# quick profile: fixed seed, no shrinking (a failure prints its draws; rerun with SKID_LONG=1 to shrink)
settings.register_profile("skid_fuzz", max_examples=40, deadline=None, derandomize=True,
                          phases=[Phase.explicit, Phase.reuse, Phase.generate],
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("skid_long", max_examples=1500, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
PROFILE = settings.get_profile("skid_long" if os.environ.get("SKID_LONG") else "skid_fuzz")




STATE = ("v_x", "omega_z", "slip_ratio", "front_slip_angle", "rear_slip_angle", "sideslip_angle", "phi")
EVALUATED = {Status.OK, Status.BRAKING, Status.WHEEL_SPIN, Status.FILTER_RESET, Status.OUTSIDE_MODEL,
             Status.SINGULAR}


def check_result(r, t: float) -> None:
    assert r.t == t
    assert isinstance(r.skid_risk, bool) and isinstance(r.status, str) and isinstance(r.level, Level)
    if not r.valid:
        assert not r.skid_risk
        return
    for name in STATE:
        assert math.isfinite(getattr(r, name)), (name, r)
    assert not math.isnan(r.v_xstab) or not r.raw_risk, r
    if r.skid_risk:
        assert not r.stale and r.status not in (Status.NOT_MOVING, Status.NOT_ROTATING), r
        assert not math.isnan(r.v_xstab), r
        # ε_z is nan only where D ≤ 0 (singular; the status may show a more important WARN instead)
        assert not math.isnan(r.epsilon_z) or r.status in (Status.SINGULAR, Status.FILTER_RESET,
                                                           Status.OUTSIDE_MODEL), r
    if r.stale:
        assert not r.skid_risk and r.level == Level.STALE, r
    if r.status in (Status.OK, Status.BRAKING, Status.WHEEL_SPIN):
        # moving and rotating, so the model was evaluated: a number (V_Xstab may be +inf)
        assert not math.isnan(r.epsilon_z) and not math.isnan(r.v_xstab), r


def check_counts(m: Monitor, pushed: Counter) -> None:
    counts = m.counts()
    for name, c in counts.items():
        assert c["received"] == pushed[name], (name, c, pushed[name])
        accounted = c["used"] + c.get("buffered", 0) + c.get("standby", 0) + sum(
            v for k, v in c.items() if k.startswith("rejected"))
        assert accounted == c["received"], (name, c)


# ------------------------------------------------------------------ random streams, direct push/cycle
odd = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, 5e-324])
value = st.one_of(st.floats(-200, 200), odd, st.floats(allow_nan=True, allow_infinity=True))
dt = st.one_of(st.just(0.01), st.just(0.0), st.floats(-0.5, 0.5), st.sampled_from([-3600.0, -5.0, 3600.0, 7200.0]),
               st.just(math.nan), st.just(-math.inf))
samples = st.one_of(
    st.builds(lambda v, d: ("wheels", d, v), st.tuples(value, value, value, value), dt),
    st.builds(lambda v, d: ("yaw", d, v), value, dt),
    st.builds(lambda v, d: ("steer", d, v), value, dt),
    st.builds(lambda v, d: ("acc", d, v), st.tuples(value, value), dt),
    st.builds(lambda v, d: ("phi", d, v), value, dt),
    st.builds(lambda v, d: ("speed", d, v), value, dt),
    st.builds(lambda d: ("cycle", d, None), dt),
    st.builds(lambda t: ("abs_t", t, None), st.sampled_from([0.0, -1.0, 1e9, 1e12, 1e300, -1e300])),
)


def make(kind: str, t: float, v):
    if kind == "wheels":
        return WheelSpeeds(t, *v)
    if kind == "yaw":
        return YawRate(t, v)
    if kind == "steer":
        return Steering(t, v)
    if kind == "acc":
        return Acceleration(t, *v)
    if kind == "phi":
        return RoadFriction(t, v)
    return VehicleSpeed(t, v)


def sane_drive(t0: float, n: int):
    """n cycles of a plain left bend at 15 m/s (r = 0.25 rad/s), 100 Hz, all channels."""
    out = []
    for k in range(n):
        t = t0 + 0.01 * k
        w = 15.0 / 0.29
        out += [WheelSpeeds(t, w, w, w * 1.05, w * 1.05), YawRate(t, 0.25), Steering(t, 0.05),
                Acceleration(t, 0.0, 3.7)]
    return out


@PROFILE
@given(st.lists(samples, min_size=1, max_size=120), st.booleans())
def test_random_streams_never_crash_and_count_everything(ops, warm):
    m = Monitor()
    pushed: Counter = Counter()
    t = 100.0
    with bounded():
        if warm:
            for s in sane_drive(t, 50):
                m.push(s)
                pushed[CHANNEL_NAMES[s.channel]] += 1
            check_result(m.cycle(t + 0.5), t + 0.5)
            t += 0.5
        for kind, d, v in ops:
            t_s = d if kind == "abs_t" else (t + d if math.isfinite(d) else d)
            if kind == "cycle" or kind == "abs_t":
                if math.isfinite(t_s):
                    check_result(m.cycle(t_s), t_s)
                    t = t_s
                continue
            s = make(kind, t_s, v)
            m.push(s)
            pushed[CHANNEL_NAMES[s.channel]] += 1
            if math.isfinite(t_s) and abs(t_s) < 1e6:
                t = max(t, t_s)
        for _ in range(3):
            t += 0.01
            check_result(m.cycle(t), t)
        check_counts(m, pushed)


# ------------------------------------------------------------------ mutated simulator drives
@lru_cache(maxsize=1)
def sim_drive():
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer())
    return tuple(run.samples), run.params()


FIELDS = {WheelSpeeds: ("fl", "fr", "rl", "rr"), YawRate: ("r",), Steering: ("angle",),
          Acceleration: ("ax", "ay"), RoadFriction: ("phi",), VehicleSpeed: ("v",)}


@pytest.mark.slow
@PROFILE
@given(st.data())
def test_mutated_sim_drive_offline(data):
    base, params = sim_drive()
    stream = list(base)
    n_mut = data.draw(st.integers(1, 30))
    for _ in range(n_mut):
        i = data.draw(st.integers(0, len(stream) - 1))
        s = stream[i]
        op = data.draw(st.sampled_from(["value", "value", "stamp_back", "stamp_dup", "drop", "stamp_zero",
                                        "stamp_neg", "stamp_nan", "gap"]))
        if op == "value":
            f = data.draw(st.sampled_from(FIELDS[type(s)]))
            stream[i] = replace(s, **{f: data.draw(value)})
        elif op == "stamp_back":
            stream[i] = replace(s, t=s.t - data.draw(st.floats(0.0, 10.0)))
        elif op == "stamp_dup":
            stream.insert(i, s)
        elif op == "drop":
            del stream[i]
        elif op == "stamp_zero":
            stream[i] = replace(s, t=0.0)
        elif op == "stamp_neg":
            stream[i] = replace(s, t=-data.draw(st.floats(0.0, 10.0)))  # forward gaps: see LIMITS.md
        elif op == "stamp_nan":
            stream[i] = replace(s, t=data.draw(st.sampled_from([math.nan, math.inf, -math.inf])))
        else:  # a forward gap: everything after i moves later (a bag with a pause)
            gap = data.draw(st.floats(0.0, 30.0))
            stream[i:] = [replace(x, t=x.t + gap) for x in stream[i:]]
        if not stream:
            stream = [base[0]]
    m = Monitor(params)
    with bounded(20.0):
        for r in run_offline(stream, monitor=m):
            check_result(r, r.t)
    pushed = Counter(CHANNEL_NAMES[s.channel] for s in stream)
    check_counts(m, pushed)
    # the run consumed what it was given: every channel pushed is counted, each sample once, none left buffered
    counts = m.counts()
    assert {n: counts[n]["received"] for n in pushed if n in counts} == dict(pushed), (counts, pushed)
    assert all(c.get("buffered", 0) == 0 for c in counts.values())


@PROFILE
@given(st.dictionaries(st.sampled_from(["phi", "drive", "model.equations", "monitor.gate", "monitor.hysteresis",
                                        "steering_ratio", "input_timeout", "vehicle.cg_height",
                                        "vehicle.wheel_radius", "model.v_min", "model.omega_min"]),
                       st.one_of(st.floats(0.001, 50.0), st.sampled_from(["rear", "front", "all", "corrected",
                                                                         "printed", "none", "rear_sliding"])),
                       min_size=1, max_size=4),
       st.integers(0, 5))
def test_params_changed_mid_drive_never_break_the_pipeline(change, when):
    from skid_monitor.errors import ParameterError

    base, params = sim_drive()
    m = Monitor(params)
    cut = len(base) * (when + 1) // 7
    with bounded(20.0):
        for s in base[:cut]:
            m.push(s)
        t = base[cut - 1].t
        check_result(m.cycle(t), t)
        try:
            m.set_params(change)
        except ParameterError:
            assert m.params == Monitor(params).params  # a refused change leaves the parameters alone
        for s in base[cut:]:
            m.push(s)
        while t < base[-1].t + 0.02:
            t = round(t + 0.01, 9)
            check_result(m.cycle(t), t)
    check_counts(m, Counter(CHANNEL_NAMES[s.channel] for s in base))
