"""config/skid_monitor.yaml is complete and generated from ``PARAMS`` (the one home of every
parameter): every parameter at its default, each with its unit and meaning in a comment, and the
committed file equal to what ``python tools/param_yaml.py --write`` writes."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
import yaml

from skid_monitor.core.params import PARAMS, defaults
from skid_monitor.io.param_files import load_params_file, read_params_text

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "skid_monitor.yaml"
TOOL = REPO / "tools" / "param_yaml.py"


def _tool():
    spec = importlib.util.spec_from_file_location("param_yaml", TOOL)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_committed_file_is_the_generator_s_output():
    tool = _tool()
    assert tool.main(["--check"]) == 0, "config/skid_monitor.yaml is stale: python tools/param_yaml.py --write"
    assert CONFIG.read_text(encoding="utf-8") == tool.render()


def test_check_fails_on_a_stale_file(tmp_path, monkeypatch):
    tool = _tool()
    stale = tmp_path / "skid_monitor.yaml"
    stale.write_text(CONFIG.read_text(encoding="utf-8").replace("mass: 1500.0", "mass: 1400.0"), encoding="utf-8")
    monkeypatch.setattr(tool, "OUT", stale)
    assert tool.main(["--check"]) == 1
    assert tool.main(["--write"]) == 0 and tool.main(["--check"]) == 0
    assert stale.read_text(encoding="utf-8") == CONFIG.read_text(encoding="utf-8")


def test_every_parameter_is_in_the_file_at_its_default_with_its_type():
    found = read_params_text(CONFIG.read_text(encoding="utf-8"), str(CONFIG))
    assert set(found.values) == {p.name for p in PARAMS}
    assert found.foreign == ()
    values = load_params_file(CONFIG)
    for p in PARAMS:
        assert values[p.name] == p.default and type(values[p.name]) is type(p.default), p.name
    assert values == defaults()


def test_every_parameter_has_a_meaning_and_every_number_a_unit():
    for p in PARAMS:
        assert p.description.strip(), p.name
        if p.kind in (int, float):
            assert p.unit, f"{p.name}: a number needs a unit ('1' when dimensionless)"


def test_each_key_has_its_meaning_and_unit_in_the_comment_above_it():
    lines = CONFIG.read_text(encoding="utf-8").splitlines()
    by_leaf: dict[str, list[str]] = {}
    for i, line in enumerate(lines):
        m = re.fullmatch(r"( *)([A-Za-z_]\w*): \S.*", line)
        if not m:
            continue
        comment, j = [], i - 1
        while j >= 0 and lines[j].strip().startswith("#") and lines[j].startswith(m.group(1) + "#"):
            comment.insert(0, lines[j].strip().lstrip("#").strip())
            j -= 1
        by_leaf.setdefault(m.group(2), []).append(" ".join(comment))
    for p in PARAMS:
        leaf = p.name.rsplit(".", 1)[-1]
        text = " ".join(by_leaf.get(leaf, []))
        words = p.description.split()[:4]
        assert " ".join(words) in text, f"{p.name}: no meaning above its key"
        if p.unit and p.unit != "1":
            assert p.unit in text, f"{p.name}: unit {p.unit} not above its key"


def test_the_file_is_yaml_for_rcl():
    doc = yaml.safe_load(CONFIG.read_text(encoding="utf-8"))
    assert list(doc) == ["/**/skid_monitor"] and list(doc["/**/skid_monitor"]) == ["ros__parameters"]


@pytest.mark.parametrize("value", [1.0, 1e-05, 100000.0, 0.0873, -0.3])
def test_floats_keep_a_dot_or_exponent_for_rcl(value):
    text = _tool().scalar(value)
    assert re.search(r"[.e]", text) and float(text) == value
