"""Fuzz: random parameter values and parameter files are refused with a reason, never a crash.

Properties: ``params.validate`` returns values inside every declared range or raises ParameterError;
``parse_params_yaml`` / ``load_params_file`` raise nothing but UserError. SKID_LONG=1 runs longer.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import pytest
import yaml
from bounded import bounded
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from interface_doc import param_table

from skid_monitor.core import params as pm
from skid_monitor.errors import ParameterError, UserError
from skid_monitor.io import param_files as pf

settings.register_profile("skid_fuzz", max_examples=150, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("skid_long", max_examples=3000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = settings.get_profile("skid_long" if os.environ.get("SKID_LONG") else "skid_fuzz")




odd_floats = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-12])
values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), odd_floats, st.integers(-(2**70), 2**70), st.booleans(),
    st.text(max_size=12), st.none(), st.lists(st.integers(), max_size=3),
    st.sampled_from(["rear", "front", "all", "corrected", "printed", "none", "rear_sliding", "sensor_data", ""]),
)
names = st.one_of(st.sampled_from(sorted(pm.SPECS)), st.text(max_size=20))


def assert_in_range(values_out: dict) -> None:
    for name, spec in pm.SPECS.items():
        v = values_out[name]
        assert type(v) is spec.kind, (name, v)
        if spec.kind in (int, float):
            assert not (isinstance(v, float) and math.isnan(v)), name
            if spec.lo is not None:
                assert v >= spec.lo and not (spec.lo_open and v == spec.lo), (name, v)
            if spec.hi is not None:
                assert v <= spec.hi, (name, v)
        if spec.choices:
            assert v in spec.choices, (name, v)
    assert values_out["vehicle.a"] < values_out["vehicle.wheelbase"]
    assert values_out["model.v_lo"] < values_out["model.v_hi"]
    joints = [values_out[f"joints.{w}"] for w in ("fl", "fr", "rl", "rr")]
    assert all(j.strip() for j in joints) and len(set(joints)) == 4, joints


@PROFILE
@given(st.dictionaries(names, values, max_size=6))
def test_validate_accepts_only_values_in_range(overrides):
    with bounded(5.0):
        try:
            out = pm.validate(overrides)
        except ParameterError as exc:
            assert str(exc) and "\n" not in str(exc), str(exc)  # a reason in one line, never empty
            return
    assert_in_range(out)


# the checks that involve several parameters (INTERFACE.md, "Parameters": "Besides the ranges below")
CROSS_CHECKS = ("vehicle.a must be < vehicle.wheelbase", "model.v_lo must be < model.v_hi", "joints.")


def _short_drive(n: int = 30) -> list:
    """n cycles of a plain left bend at 15 m/s, 100 Hz, every required input."""
    from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

    w = 15.0 / 0.29
    return [s for k in range(n) for s in (WheelSpeeds(0.01 * k, w, w, w * 1.05, w * 1.05), YawRate(0.01 * k, 0.25),
                                          Steering(0.01 * k, 0.05), Acceleration(0.01 * k, 0.0, 3.7))]


def documented(doc) -> st.SearchStrategy:
    """Values of the documented type, mostly inside the documented range or choices."""
    if doc.choices:
        return st.sampled_from(doc.choices)
    if doc.type == "bool":
        return st.booleans()
    if doc.type == "string":
        return st.text(max_size=12)
    lo = -1e6 if doc.lo is None else doc.lo
    hi = 1e6 if doc.hi is None else doc.hi
    if doc.type == "integer":
        return st.integers(int(lo) - 2, int(hi) + 2)
    return st.floats(lo - 0.01 * (hi - lo), hi + 0.01 * (hi - lo))


@PROFILE
@given(st.sampled_from(sorted(pm.SPECS)), st.data())
def test_every_parameter_refuses_with_its_name_or_takes_the_value(name, data):
    """A value is refused with the parameter's name exactly when INTERFACE.md's table says its type or
    range does not admit it; an accepted one is stored as given and the monitor runs with it."""
    from skid_monitor.core.monitor import Monitor

    doc = param_table()[name]
    value = data.draw(documented(doc) if data.draw(st.booleans()) else values)
    with bounded(5.0):
        try:
            got = pm.SPECS[name].check(value)
        except ParameterError as exc:
            assert str(exc).startswith(f"{name}: ") and "\n" not in str(exc), str(exc)
            assert doc.near_a_bound(value) or not doc.accepts(value), (name, value, str(exc))
            return
        assert doc.near_a_bound(value) or doc.accepts(value), (name, value)
        assert type(got) is doc.python_type() and got == value, (name, value, got)
        try:
            params = pm.validate({name: value})
        except ParameterError as exc:  # in range, but not beside the other parameters' defaults
            assert str(exc).startswith(CROSS_CHECKS), str(exc)
            return
        assert params[name] == value
        m = Monitor(params)
        assert m.params[name] == value
        for s in _short_drive():
            m.push(s)
        results = [m.cycle(0.01 * k) for k in range(1, 31)]
    assert [r.t for r in results] == [0.01 * k for k in range(1, 31)]
    counts = m.counts()
    assert sum(c["received"] for c in counts.values()) == 120


def test_extreme_values_in_the_documented_ranges_run_the_monitor():
    """Each double at the edges of its documented range (just above an open lower end, 1e-300, the upper
    end) is accepted and the monitor cycles with it: a value the table admits never breaks a cycle."""
    from skid_monitor.core.monitor import Monitor

    ran = 0
    for name, doc in param_table().items():
        if doc.type != "double":
            continue
        for v in {x for x in (doc.lo, doc.hi, 1e-300, 5e-324) if x is not None}:
            if doc.near_a_bound(v) and not doc.accepts(v):
                v = math.nextafter(v, math.inf)  # just inside an open lower end
            if not doc.accepts(v):
                continue
            try:
                params = pm.validate({name: v})
            except ParameterError as exc:
                assert str(exc).startswith(CROSS_CHECKS), str(exc)
                continue
            m = Monitor(params)
            for s in _short_drive(20):
                m.push(s)
            for k in range(1, 21):
                m.cycle(0.01 * k)
            ran += 1
    assert ran > 150


def _tree(draw_leaf):
    return st.recursive(draw_leaf, lambda ch: st.dictionaries(st.text(max_size=8), ch, max_size=4), max_leaves=12)


yaml_docs = st.one_of(
    _tree(values),
    st.dictionaries(st.sampled_from(["/**", "skid_monitor", "/ns/skid_monitor", "other", "1"]),
                    st.one_of(values, st.fixed_dictionaries({"ros__parameters": _tree(values)})), max_size=3),
)


@PROFILE
@given(yaml_docs)
def test_parameter_file_documents_only_user_errors(doc):
    text = yaml.safe_dump(doc, allow_unicode=True)
    with bounded(5.0):
        try:
            pm.validate({k: v for k, v in pf.parse_params_yaml(text).items() if k != "use_sim_time"})
        except UserError as exc:
            assert str(exc) and "\n" not in str(exc), str(exc)  # one line, never empty


VALID = Path(__file__).resolve().parents[2] / "config" / "skid_monitor.yaml"
yaml_noise = st.sampled_from([
    "", ":", "- ", "&a ", "*a", "!!binary zzz", "!!int 0x", "!!float x", "2001-13-45", "2001-02-29", "{", "[",
    "\t", "ros__parameters:", "/**:", "\x00", "\ufeff", "? ", "|", ">", "!!python/object:os.system", "%YAML 1.1\n",
    "&a {x: *a}", "!!timestamp x", "'", '"',
])


@PROFILE
@given(st.data())
def test_mutated_parameter_file_only_user_errors(data):
    text = VALID.read_text(encoding="utf-8")
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["insert", "delete", "truncate", "replace_line"]))
        pos = data.draw(st.integers(0, len(text)))
        if op == "insert":
            text = text[:pos] + data.draw(st.one_of(yaml_noise, st.text(max_size=6))) + text[pos:]
        elif op == "delete":
            text = text[:pos] + text[pos + data.draw(st.integers(1, 40)):]
        elif op == "truncate":
            text = text[:pos]
        else:
            lines = text.splitlines()
            if lines:
                i = data.draw(st.integers(0, len(lines) - 1))
                lines[i] = lines[i].split(":")[0] + ": " + data.draw(yaml_noise)
            text = "\n".join(lines)
    with bounded(5.0):
        try:
            pm.validate({k: v for k, v in pf.parse_params_yaml(text).items() if k != "use_sim_time"})
        except UserError as exc:
            assert str(exc) and "\n" not in str(exc), str(exc)  # one line, never empty


@pytest.mark.parametrize("text", [
    "/**: {ros__parameters: &a {x: *a}}",  # a mapping that contains itself
    "/**: {ros__parameters: {phi: 2001-13-45}}",  # YAML timestamp that is no date (ValueError in PyYAML)
    "/**: {ros__parameters: {phi: !!int 0x}}",
    "/**: {ros__parameters: {phi: !!float x}}",
    "/**: {ros__parameters: {phi: !!binary zzz}}",
    "/**: {ros__parameters: {phi: !!timestamp x}}",  # AttributeError inside PyYAML
    "/**: {ros__parameters: {phi: " + "[" * 5000 + "]" * 5000 + "}}",  # deep nesting
])
def test_yaml_oddities_are_one_user_error(text):
    with bounded(), pytest.raises(UserError):
        pf.parse_params_yaml(text)


def test_params_file_missing_or_binary_is_one_user_error(tmp_path):
    with pytest.raises(UserError, match="not found"):
        pf.load_params_file(tmp_path / "nope.yaml")
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00garbage\x80")
    with pytest.raises(UserError):
        pf.load_params_file(tmp_path / "bin.yaml")
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(UserError):
        pf.load_params_file(tmp_path / "dir.yaml")


@pytest.mark.parametrize(("joints", "says"), [
    ({"joints.rl": ""}, "joints.rl: must be a JointState joint name, got ''"),
    ({"joints.fr": "  "}, "joints.fr: must be a JointState joint name"),
    ({"joints.rr": "wheel_rl"}, "joints.fl/fr/rl/rr must be four different joint names"),
])
def test_wheel_joint_names_must_be_four_different_names(joints, says):
    """An empty or repeated joint name would leave a wheel unread (its input goes stale, silently)."""
    with pytest.raises(ParameterError, match=f"^{re.escape(says)}"):
        pm.validate(joints)
    assert pm.validate({"joints.fl": "fl", "joints.fr": "fr", "joints.rl": "rl", "joints.rr": "rr"})


def test_can_source_mistakes_name_the_parameters_for_the_node():
    """The node's CAN setup names its parameters (can.*), the command line its options (--dbc ...)."""
    from skid_monitor.can.config import setup_from_params

    with pytest.raises(UserError, match=r"^no CAN signal source: give can\.profile NAME or can\.dbc FILE"):
        setup_from_params(pm.validate({"can.interface": "virtual"}))
    with pytest.raises(UserError, match=r"^can\.dbc and can\.signals go together"):
        setup_from_params(pm.validate({"can.interface": "virtual", "can.dbc": "x.dbc"}))
