"""The gate as one ordered table of named rules, the kinematics once, and the flag's reason as an output
(CSV column, skid_state key, events); the house kept readable (function lengths)."""

from __future__ import annotations

import ast
import itertools
import math
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from skid_monitor.core import kinematics as kin
from skid_monitor.core.monitor import MonitorConfig, run_offline
from skid_monitor.core.monitor.gate import (
    GATE_KEEP,
    LOOK_ONSET,
    ROTATE_OUT,
    RULES,
    SLIP_PERSIST,
    GateDecision,
    GateView,
    decide,
)
from skid_monitor.core.monitor.hysteresis import FlagState, block_reason, flag_reason
from skid_monitor.core.monitor.rates import RateFilter, look_ahead
from skid_monitor.io.events import EventTracker, format_events
from skid_monitor.io.outputs import STATE_KEYS, state_values
from skid_monitor.io.table import read_csv, write_csv
from skid_monitor.sim import simulator as sim

REPO = Path(__file__).resolve().parents[2]
CORE = REPO / "skid_monitor" / "core"
CFG = MonitorConfig.from_params({})
THR, RATIO, LEAD = 0.05, CFG.gate_slip_ratio, CFG.gate_lead_time


# ---------------------------------------------------------------- readable: function lengths


def _functions(root: Path):
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path.relative_to(REPO), node.name, node.end_lineno - node.lineno + 1


def test_no_function_under_core_is_longer_than_60_lines_and_evaluate_at_most_40():
    lengths = list(_functions(CORE))
    assert len(lengths) > 100  # the walk found the core's functions
    too_long = [f"{p}:{name} {n} lines" for p, name, n in lengths if n > 60]
    assert not too_long, too_long
    (evaluate,) = [n for p, name, n in lengths if name == "_evaluate" and p.name == "pipeline.py"]
    assert evaluate <= 40


# ---------------------------------------------------------------- the table


def view(**kw) -> GateView:
    """A cycle's view with the default thresholds, everything quiet unless given."""
    base = {"threshold": THR, "ratio": RATIO, "lead": LEAD, "slip_held": math.inf}
    return GateView(**{**base, **kw})


def test_the_table_is_ordered_raise_then_veto_then_hold_and_each_rule_says_its_physics():
    kinds = [r.kind for r in RULES]
    assert kinds == sorted(kinds, key=["raise", "veto", "hold"].index)
    assert [r.name for r in RULES] == ["slip_angle", "slip_angle_ahead", "rear_slip", "rear_slip_ahead", "forecast",
                                       "understeer", "front_at_peak", "keep_slip_angle", "keep_rear_slip"]
    assert all(r.test.__doc__ and len(r.test.__doc__) > 40 for r in RULES)


def test_model_md_describes_the_rules_in_the_tables_order():
    text = (REPO / "docs" / "MODEL.md").read_text(encoding="utf-8")
    section = text.split("## The gate", 1)[1].split("\n## ", 1)[0]
    named = re.findall(r"^\d+\. \*\*`(\w+)`\*\* \((raise|veto|hold)\)", section, flags=re.M)
    assert named == [(r.name, r.kind) for r in RULES]


@pytest.mark.parametrize(("kw", "reason"), [
    ({"angle": THR + 1e-3}, "slip_angle"),
    ({"angle": 0.5 * THR, "rate": 0.6 * THR / LEAD}, "slip_angle_ahead"),
    ({"slip": RATIO + 0.01}, "rear_slip"),
    ({"slip": 0.6 * RATIO, "slip_rate": 0.5 * RATIO / LEAD}, "rear_slip_ahead"),
    ({"angle": 0.1 * THR, "can_forecast": True, "forecast": lambda: 2 * THR}, "forecast"),
])
def test_each_raise_rule_alone_says_sliding_and_names_itself(kw, reason):
    assert decide(view(**kw)) == GateDecision(True, True, reason)


def test_the_first_raise_rule_in_the_table_names_the_decision():
    assert decide(view(angle=THR + 1e-3, slip=RATIO + 0.01)).reason == "slip_angle"
    asked = []
    # the forecast is asked only where no rule before it raised (it integrates the tyre model)
    decide(view(angle=THR + 1e-3, can_forecast=True, forecast=lambda: asked.append(1) or 0.0))
    assert not asked


@pytest.mark.parametrize("kw", [
    {"angle": 0.9 * LOOK_ONSET * THR, "rate": 10.0},  # near zero a jump is noise: no look-ahead
    {"angle": 0.5 * THR, "rate": -1.0},  # a falling angle is not looked back
    {"slip": 0.4 * RATIO, "slip_rate": 10.0},  # below GATE_KEEP of the ratio
    {"slip": 0.6 * RATIO, "slip_rate": 10.0, "slip_held": 0.9 * SLIP_PERSIST},  # a bump's spike
    {"slip": 0.6 * RATIO, "slip_rate": 10.0, "kinematic": True},  # creeping: the wheels' geometry
    {"angle": 0.1 * THR, "can_forecast": True, "forecast": lambda: 2 * THR, "kinematic": True},
    {"angle": 0.0, "can_forecast": True, "forecast": lambda: 2 * THR},  # the rear sliding inwards
])
def test_the_raise_rules_conditions(kw):
    assert not decide(view(**kw)).sliding


def test_a_veto_clears_a_look_ahead_rise_but_never_a_hold():
    ahead = {"angle": 0.5 * THR, "rate": 0.6 * THR / LEAD}
    plow = decide(view(**ahead, plowing=True))
    assert plow == GateDecision(False, True, "slip_angle_ahead", "understeer")  # a raised flag still holds
    assert decide(view(**ahead, plowing=True, yaw_excess=ROTATE_OUT + 0.1)).sliding  # rotating out: no veto
    at_peak = {"front_slip": 0.1, "front_threshold": 0.1, "steer_rate": 1.0}
    assert decide(view(**ahead, **at_peak)) == GateDecision(False, True, "slip_angle_ahead", "front_at_peak")
    # the front at its peak does not veto the rear's own slip angle past its threshold
    assert decide(view(angle=THR + 1e-3, **at_peak)) == GateDecision(True, True, "slip_angle")
    fc = decide(view(angle=0.1 * THR, can_forecast=True, forecast=lambda: 2 * THR, plowing=True))
    assert fc == GateDecision(False, True, "forecast", "understeer")


def test_the_hold_rules_keep_a_raised_flag_at_gate_keep_of_the_thresholds():
    assert decide(view(angle=(GATE_KEEP + 0.05) * THR)) == GateDecision(False, True, "keep_slip_angle")
    assert decide(view(slip=(GATE_KEEP + 0.05) * RATIO, slip_rate=-1.0)) == GateDecision(False, True,
                                                                                          "keep_rear_slip")
    assert decide(view(angle=(GATE_KEEP - 0.05) * THR)) == GateDecision(False, False, "")


# ---------------------------------------------------------------- the flag's reason


def test_block_reasons_in_their_order():
    assert block_reason(True, False, False, False, math.nan) == "stale"
    assert block_reason(False, False, False, False, math.nan) == "not_moving"
    assert block_reason(False, True, False, False, math.nan) == "not_rotating"
    assert block_reason(False, True, True, False, math.nan) == "outside_model"
    assert block_reason(False, True, True, True, math.nan) == "singular"
    assert block_reason(False, True, True, True, 0.3) == ""


def test_flag_reason_names_what_raised_held_or_kept_the_flag_down():
    down, up = FlagState(False, -math.inf), FlagState(True, 1.0)
    sliding = GateDecision(True, True, "rear_slip")
    assert flag_reason(down, up, 1.0, "", True, sliding, CFG) == "rear_slip"  # the rise
    timed = MonitorConfig.from_params({"monitor.min_on_time": 0.5})
    assert flag_reason(up, up, 1.2, "", False, GateDecision(False, False, ""), timed) == "min_on_time"
    held = GateDecision(False, True, "keep_slip_angle")
    assert flag_reason(up, up, 1.6, "", False, held, timed) == "keep_slip_angle"
    assert flag_reason(up, up, 1.2, "", False, held, CFG) == "keep_slip_angle"  # min_on_time 0 (default)
    assert flag_reason(up, down, 2.0, "stale", True, sliding, CFG) == "stale"
    vetoed = GateDecision(False, True, "forecast", "understeer")
    assert flag_reason(down, down, 2.0, "", True, vetoed, CFG) == "understeer"
    assert flag_reason(down, down, 2.0, "", True, GateDecision(False, False, ""), CFG) == "rear_gripping"
    assert flag_reason(down, down, 2.0, "", False, vetoed, CFG) == ""
    ungated = MonitorConfig.from_params({"monitor.gate": "none"})
    assert flag_reason(down, up, 1.0, "", True, GateDecision(False, False, ""), ungated) == "ungated"


@lru_cache(maxsize=1)
def _power_oversteer():
    run = sim.simulate(sim.standard_power_oversteer(), seed=0)
    return run, list(run_offline(run.samples, run.params()))


def test_a_simulated_skid_says_which_rule_raised_the_flag_in_the_csv_the_state_and_the_events(tmp_path):
    run, res = _power_oversteer()
    rises = [r for prev, r in itertools.pairwise(res) if r.skid_risk and not prev.skid_risk]
    assert rises and run.t_skid is not None and rises[0].t < run.t_skid  # caught before the rear slides
    raise_rules = {r.name for r in RULES if r.kind == "raise"}
    assert all(r.reason in raise_rules for r in rises)
    assert all(r.reason for r in res if r.skid_risk)  # every flagged cycle names its rule
    assert all(r.reason in ("", "no_data", "stale", "not_moving", "not_rotating", "rear_gripping", "understeer",
                            "front_at_peak")
               for r in res if not r.skid_risk and r.t < 2.5)  # before the throttle nothing holds a flag
    down = {r.reason for r in res if not r.skid_risk}
    assert {"not_rotating", "rear_gripping"} <= down  # a straight start forces it down; a raw risk, the rear gripping
    assert not down & {r.name for r in RULES if r.kind != "veto"}  # raise and hold rules name a raised flag only
    path = tmp_path / "r.csv"
    write_csv(path, res)
    rows = read_csv(path)
    assert [row["reason"] for row in rows] == [r.reason for r in res]
    state = dict(state_values(rises[0]))
    assert "reason" in STATE_KEYS and state["reason"] == rises[0].reason
    tracker = EventTracker()
    for r in res:
        tracker.add(r)
    assert tracker.events[0].reason == rises[0].reason
    lines = list(format_events(tracker.events))
    assert f"raised by {rises[0].reason}" in lines[1]


# ---------------------------------------------------------------- rates and look-ahead


def test_the_rate_filter_is_low_passed_and_needs_a_previous_sight():
    f = RateFilter(0.05)
    assert f.update(1.0, 0.05) == 0.0  # first sight: no rate yet
    assert f.update(1.0, 0.08) == 0.0  # same time: unchanged
    dt = 0.01
    assert f.update(1.0 + dt, 0.09) == pytest.approx(dt / (dt + 0.05) * 0.01 / dt)
    ramp = RateFilter(0.2)  # a steady ramp of 0.2 unit/s: the rate converges to it, over its own time constant
    ramp.update(0.0, 0.0)
    assert ramp.update(dt, 0.2 * dt) == pytest.approx(dt / (dt + 0.2) * 0.2)
    for k in range(2, 400):
        ramp.update(k * dt, 0.2 * k * dt)
    assert ramp.rate == pytest.approx(0.2, rel=1e-6)


def test_look_ahead_goes_along_a_rising_rate_only():
    assert look_ahead(0.02, 0.1, 0.3) == pytest.approx(0.05)
    assert look_ahead(0.02, -0.1, 0.3) == 0.02 and look_ahead(0.02, 0.1, 0.0) == 0.02


# ---------------------------------------------------------------- kinematics


def test_slip_angles_are_the_axles_velocity_directions():
    vx, vy, r, a, b = 12.0, 0.4, 0.35, 1.2, 1.5
    rear = math.atan2(vy - b * r, vx)  # the rear axle's velocity (v_x, v_y − b·r), drawn
    front = math.atan2(vy + a * r, vx)
    assert kin.axle_angle(vx, vy, r, -b) == pytest.approx(rear, abs=1e-15)
    assert kin.rear_slip_angle(vx, vy, r, b, 1.0) == pytest.approx(-rear, abs=1e-15)  # left turn: outward > 0
    assert kin.front_slip_angle(vx, vy, r, a, -1.0) == pytest.approx(front, abs=1e-15)
    assert kin.front_tyre_slip(vx, vy, r, 0.1, a) == pytest.approx(abs(0.1 - front), abs=1e-15)
    assert kin.sideslip(vx, vy) == pytest.approx(math.atan2(vy, vx), abs=1e-15)
    arr = kin.rear_slip_angle(np.array([vx, vx]), np.array([vy, -vy]), np.array([r, -r]), b,
                              np.array([1.0, -1.0]), np.arctan)  # the trajectory form (the simulators' truth)
    assert arr == pytest.approx([-rear, -rear], abs=1e-15)  # mirrored: the same oriented angle


def test_slips_and_axle_loads():
    assert kin.drive_slip(10.0, 12.5) == pytest.approx(0.2) and kin.brake_slip(10.0, 6.0) == pytest.approx(0.4)
    g, a, b, h = 9.81, 1.2, 1.5, 0.55
    front, rear = kin.axle_loads(0.0, h, a, b, g)
    assert (front, rear) == pytest.approx((g * b, g * a))  # static: the CG's lever on each axle
    front, rear = kin.axle_loads(-4.0, h, a, b, g)  # braking at 4 m/s²
    assert front + rear == pytest.approx(g * (a + b))  # load moves, its sum stays
    assert rear == pytest.approx(g * a - 4.0 * h) and front > g * b  # the pitch moment m·a_x·h over L
